"""The errors of hoist_rig_sim (no ROS): every error the package raises derives from these.

`HoistRigSimError` is the root: a caller that catches it catches every refusal of the
package (a parameter, a file, a bag, a study, the test kit), never a bug's TypeError.
"""

from __future__ import annotations

__all__ = [
    'DemoError',
    'HoistRigSimError',
    'ModelDivergenceError',
    'ParameterError',
    'ParameterFileError',
    'RigError',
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


class RigError(HoistRigSimError):
    """The rig or a process of a test did not do what was asked; the message says what."""


class DemoError(HoistRigSimError):
    """The demonstration did not complete; the message says what failed."""
