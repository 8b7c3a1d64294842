"""Errors raised by the hoist_rig_sim numerical core."""

from __future__ import annotations

__all__ = [
    'HoistRigSimError',
    'ModelDivergenceError',
    'ParameterError',
    'ParameterFileError',
]


class HoistRigSimError(Exception):
    """Base class of every error raised by hoist_rig_sim."""


class ParameterError(HoistRigSimError, ValueError):
    """A parameter or an input has an invalid value.

    Attributes:
        name: dotted name of the offending parameter (e.g. 'rope.linear_density').
    """

    def __init__(self, name: str, message: str) -> None:
        super().__init__(message)
        self.name = name


class ParameterFileError(ParameterError):
    """A ROS 2 parameter file cannot be read; `name` is the file's path."""


class ModelDivergenceError(HoistRigSimError, RuntimeError):
    """The integration produced a non-finite state or a runaway vibration energy."""
