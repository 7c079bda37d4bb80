"""Compiled cubic B-spline interpolation on a regular 2-d grid (emulator and surrogate tables)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _mirror(index, n):
    # scipy.ndimage's "mirror" boundary: ... 2 1 | 0 1 2 ... n-1 | n-2 n-3 ...
    if n == 1:
        return 0
    period = 2 * (n - 1)
    index = abs(index) % period
    return period - index if index >= n else index


@njit(cache=True)
def bspline2d(coefficients, i, j):
    """Cubic B-spline interpolation at fractional grid indices (i, j), vectorised.

    ``coefficients`` come from :func:`scipy.ndimage.spline_filter` (order 3, mode
    'mirror'); the result equals :func:`scipy.ndimage.map_coordinates` with
    ``prefilter=False`` (tested), at a fraction of its cost.
    """
    nx, ny = coefficients.shape
    out = np.empty(i.size)
    for k in range(i.size):
        x, y = i[k], j[k]
        ix, iy = math.floor(x), math.floor(y)
        tx, ty = x - ix, y - iy
        tx2, ty2 = tx * tx, ty * ty
        tx3, ty3 = tx2 * tx, ty2 * ty
        wx = (
            (1.0 - 3.0 * tx + 3.0 * tx2 - tx3) / 6.0,
            (3.0 * tx3 - 6.0 * tx2 + 4.0) / 6.0,
            (-3.0 * tx3 + 3.0 * tx2 + 3.0 * tx + 1.0) / 6.0,
            tx3 / 6.0,
        )
        wy = (
            (1.0 - 3.0 * ty + 3.0 * ty2 - ty3) / 6.0,
            (3.0 * ty3 - 6.0 * ty2 + 4.0) / 6.0,
            (-3.0 * ty3 + 3.0 * ty2 + 3.0 * ty + 1.0) / 6.0,
            ty3 / 6.0,
        )
        inner = ix >= 1 and ix + 2 < nx and iy >= 1 and iy + 2 < ny
        total = 0.0
        for a in range(4):
            row = ix - 1 + a if inner else _mirror(ix - 1 + a, nx)
            acc = 0.0
            for b in range(4):
                col = iy - 1 + b if inner else _mirror(iy - 1 + b, ny)
                acc += wy[b] * coefficients[row, col]
            total += wx[a] * acc
        out[k] = total
    return out
