"""The constant integrals of the Galerkin projection (Eq. 28-29), in closed form.

With phi_i(z) = sqrt(2) sin(i pi z) on z in [0, 1], every integral of the projection is a sum of
moments int z^p cos(k pi z) dz and int z^p sin(k pi z) dz, p <= 2, written here exactly
(docs/model.md; the tests check them against adaptive quadrature).
"""

from __future__ import annotations

from collections.abc import Callable
import functools
import math

import numpy as np
from numpy.typing import NDArray

__all__ = ['modal_integrals']

FloatArray = NDArray[np.float64]


def _cos_moment(power: int, k: NDArray[np.int64]) -> FloatArray:
    """Integral over [0, 1] of z^power cos(k pi z) for integer k (closed form)."""
    kk = np.asarray(k)
    big_k = np.where(kk == 0, 1.0, np.pi * kk)
    sign = np.where(kk % 2 == 0, 1.0, -1.0)
    if power == 0:
        general = np.zeros(kk.shape)
    elif power == 1:
        general = (sign - 1.0) / big_k**2
    else:
        general = 2.0 * sign / big_k**2
    return np.where(kk == 0, 1.0 / (power + 1), general)


def _sin_moment(power: int, k: NDArray[np.int64]) -> FloatArray:
    """Integral over [0, 1] of z^power sin(k pi z) for integer k (closed form, odd in k)."""
    kk = np.asarray(k)
    big_k = np.where(kk == 0, 1.0, np.pi * np.abs(kk))
    sign = np.where(kk % 2 == 0, 1.0, -1.0)
    if power == 0:
        general = (1.0 - sign) / big_k
    elif power == 1:
        general = -sign / big_k
    else:
        general = -sign / big_k + 2.0 * (sign - 1.0) / big_k**3
    return np.where(kk == 0, 0.0, np.sign(kk) * general)


def _weighted(
    moment: Callable[[int, NDArray[np.int64]], FloatArray],
    weight: tuple[float, ...],
    k: NDArray[np.int64],
) -> FloatArray:
    return sum((w * moment(p, k) for p, w in enumerate(weight) if w), np.zeros(np.shape(k)))


@functools.lru_cache(maxsize=128)
def modal_integrals(modes: int) -> dict[str, FloatArray]:
    """The constant integrals of the projection, in closed form.

    Args:
        modes: number n of trial functions.

    Returns:
        'A' [j, i] = int (1-z) phi_i' phi_j, 'Bq' [j, i] = int (1-z)^2 phi_i' phi_j',
        'Kp' [j, i] = int (1-z) phi_i' phi_j', 'b' [j] = int (1-z) phi_j, 'c' [j] = int phi_j,
        'd' [i] = int (1-z)^2 phi_i', over z in [0, 1], phi_i = sqrt(2) sin(i pi z).
        Computed once per mode count (a study builds a model per case): read-only arrays.
    """
    index = np.arange(1, modes + 1)
    i = index[np.newaxis, :]  # column: trial function i
    j = index[:, np.newaxis]  # row: test function j
    one_minus = (1.0, -1.0)
    one_minus_sq = (1.0, -2.0, 1.0)
    # 2 cos(i) sin(j) = sin(j + i) + sin(j - i); 2 cos(i) cos(j) = cos(i - j) + cos(i + j)
    a_mat = (
        np.pi
        * i
        * (_weighted(_sin_moment, one_minus, j + i) + _weighted(_sin_moment, one_minus, j - i))
    )
    cos_sum = {
        'Bq': _weighted(_cos_moment, one_minus_sq, i - j)
        + _weighted(_cos_moment, one_minus_sq, i + j),
        'Kp': _weighted(_cos_moment, one_minus, i - j) + _weighted(_cos_moment, one_minus, i + j),
    }
    scale = np.pi**2 * i * j
    root2 = math.sqrt(2.0)
    integrals = {
        'A': a_mat,
        'Bq': scale * cos_sum['Bq'],
        'Kp': scale * cos_sum['Kp'],
        'b': root2 * _weighted(_sin_moment, one_minus, index),
        'c': root2 * _sin_moment(0, index),
        'd': root2 * np.pi * index * _weighted(_cos_moment, one_minus_sq, index),
    }
    for array in integrals.values():
        array.setflags(write=False)
    return integrals
