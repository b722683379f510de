"""Exceptions of the controller core. Messages name the offending field and value.

State arrays with a wrong shape or NaN/inf raise :class:`snake_model.StateError`
(the model's own error), so a caller handles one error class for bad states
across the suite.
"""

__all__ = ["ControllerError", "ControllerConfigError", "PathError"]


class ControllerError(ValueError):
    """Base class of the errors raised by :mod:`snake_controller`."""


class ControllerConfigError(ControllerError):
    """A controller configuration field breaks its rule (names the field and the value)."""


class PathError(ControllerError):
    """A desired path is malformed (too few points, zero length, bad radius, ...)."""
