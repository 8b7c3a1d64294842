"""What the plant models share (no ROS): a compiled step over two arrays each model owns."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ['CompiledForm']

FloatArray = NDArray[np.float64]


class CompiledForm:
    """A model stepped by a compiled kernel over its constants and its state (two arrays).

    A kernel that steps the model inside its own loop (the rig's whole sample) packs the
    constants and takes over the state: `adopt_state` makes the model a view of its slice of
    the kernel's state, so that the model object and the kernel never disagree.
    """

    _constants: FloatArray
    _state: FloatArray

    @property
    def kernel_constants(self) -> FloatArray:
        """The constants the compiled step takes (the model's own array: never write it)."""
        return self._constants

    @property
    def kernel_state(self) -> FloatArray:
        """The state the compiled step advances in place (the model's own array)."""
        return self._state

    def adopt_state(self, state: FloatArray) -> None:
        """Keep the state in `state` (a view of a larger buffer) from now on."""
        state[:] = self._state
        self._state = state
