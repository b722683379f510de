"""Exceptions of the controller core. Messages name the offending field and value.

State arrays with a wrong shape or NaN/inf raise :class:`snake_model.StateError`
(the model's own error), so a caller handles one error class for bad states
across the suite.
"""

from snake_model import StateError

__all__ = [
    "ControllerError",
    "ControllerConfigError",
    "ControllerContractError",
    "ControllerPluginError",
    "PathError",
]


class ControllerError(ValueError):
    """Base class of the errors raised by :mod:`snake_controller`."""


class ControllerConfigError(ControllerError):
    """A controller configuration field breaks its rule (names the field and the value)."""


class PathError(ControllerError):
    """A desired path is malformed (too few points, zero length, bad radius, ...)."""


class ControllerPluginError(ControllerConfigError):
    """A controller plugin cannot be used: its kind is not installed, its entry point does not
    load (the import error is named) or its constructor raised (names the plugin's kind)."""


class ControllerContractError(ControllerError, StateError):
    """A controller broke the contract of :mod:`snake_controller.contract` in one ``compute``
    call (an output of the wrong type, shape or status, a NaN, or an exception): names the
    controller's kind and what was wrong.

    It is also a :class:`snake_model.StateError` (a bad array out of a controller, as a bad
    state is a bad array into one): a host that takes a failing controller's step as a zero-torque
    period (:class:`snake_sim.loop.ControlLoop` outside strict mode) does so for it too.
    """
