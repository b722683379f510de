"""Errors of the offline study (experiment runner, sweeps, report)."""

from __future__ import annotations

from snake_controller.errors import ControllerError

__all__ = ["BagCutShortError", "ExperimentError", "ReportError"]


class ExperimentError(ControllerError):
    """An experiment setting is unusable; the message names the setting and the value."""


class ReportError(ControllerError):
    """The bag cannot give a report; the message names the bag and what is missing."""


class BagCutShortError(ReportError):
    """The bag's files were cut short (a killed recording: no summary, a truncated chunk);
    ``snake-bag recover`` repairs them. ``snake-report`` exits 1 for it, as ``snake-bag info``."""
