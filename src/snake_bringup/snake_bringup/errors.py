"""Errors of the application layer (experiment runner, report)."""

from __future__ import annotations

from snake_controller.errors import ControllerError

__all__ = ["ExperimentError", "ReportError"]


class ExperimentError(ControllerError):
    """An experiment setting is unusable; the message names the setting and the value."""


class ReportError(ControllerError):
    """The bag cannot give a report; the message names the bag and what is missing."""
