"""Exception hierarchy of the snake model. Messages carry the offending value."""

__all__ = ["SnakeModelError", "ParameterError", "StateError"]


class SnakeModelError(Exception):
    """Base class of every error raised by :mod:`snake_model`."""


class ParameterError(SnakeModelError, ValueError):
    """A model or algorithm parameter breaks its rule."""


class StateError(SnakeModelError, ValueError):
    """A state or input array has the wrong shape or holds NaN/inf."""
