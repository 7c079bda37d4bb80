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


@njit(cache=True, inline="always")
def _bspline_at(coefficients, x, y):
    nx, ny = coefficients.shape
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
    return total


@njit(cache=True)
def bspline2d(coefficients, i, j):
    """Cubic B-spline interpolation at fractional grid indices (i, j), vectorised.

    ``coefficients`` come from :func:`scipy.ndimage.spline_filter` (order 3, mode
    'mirror'); the result equals :func:`scipy.ndimage.map_coordinates` with
    ``prefilter=False`` (tested), at a fraction of its cost.
    """
    out = np.empty(i.size)
    for k in range(i.size):
        out[k] = _bspline_at(coefficients, i[k], j[k])
    return out


@njit(cache=True, inline="always")
def _grid_index(v, lo, hi, step):
    """Fractional index of v on a regular axis, v clipped to [lo, hi] (NaN -> lo)."""
    if not v >= lo:  # also NaN
        v = lo
    elif v > hi:
        v = hi
    return (v - lo) / step


@njit(cache=True)
def emulator_lookup(coefficients, cell_error, axes, tau, s, trusted):
    """The V_c(up) emulator's (h, inside) at dimensionless tau~ and Hopf coordinate s
    (:meth:`calib.analysis.emulator.VcUpEmulator.relative_width`), in one pass.

    ``axes`` = (x0, x1, dx, y0, y1, dy) of the grid in x = log10 tau~, y = log10(s - 1);
    h = the spline at the clipped point, max(h, 0), NaN where s <= 1 (no Hopf point);
    inside = x within its axis, y at most its top (below the grid in s the edge value
    stands) and, if ``cell_error`` has cells, the cell's measured error <= ``trusted``.
    """
    x0, x1, dx, y0, y1, dy = axes
    n = tau.size
    h = np.empty(n)
    inside = np.empty(n, dtype=np.bool_)
    check = cell_error.size > 0
    for k in range(n):
        x = math.log10(tau[k]) if tau[k] > 0.0 else math.nan
        d = s[k] - 1.0
        y = math.log10(d) if d > 0.0 else (-math.inf if d == 0.0 else math.nan)
        inside[k] = x >= x0 and x <= x1 and y <= y1
        i = _grid_index(x, x0, x1, dx)
        j = _grid_index(y, y0, y1, dy)
        h[k] = max(_bspline_at(coefficients, i, j), 0.0) if s[k] > 1.0 else math.nan
        if check:
            ci = min(max(math.floor(i), 0), cell_error.shape[0] - 1)
            cj = min(max(math.floor(j), 0), cell_error.shape[1] - 1)
            inside[k] = inside[k] and cell_error[ci, cj] <= trusted
    return h, inside


@njit(cache=True, inline="always")
def _cubic_basis(knots, x):
    """(index of the first of the 4 cubic B-splines nonzero at x, their 4 values) for a
    clamped knot vector, x clipped to its span (Cox-de Boor recursion, unrolled)."""
    n = knots.size
    if x <= knots[3]:
        x = knots[3]
    if x >= knots[n - 4]:
        x = knots[n - 4]
    lo, hi = 3, n - 5  # the interval knots[i] <= x < knots[i + 1]
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if knots[mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    i = lo
    l1, l2, l3 = x - knots[i], x - knots[i - 1], x - knots[i - 2]
    r1, r2, r3 = knots[i + 1] - x, knots[i + 2] - x, knots[i + 3] - x
    temp = 1.0 / (r1 + l1)
    n0, n1 = r1 * temp, l1 * temp
    temp = n0 / (r1 + l2)
    m0, saved = r1 * temp, l2 * temp
    temp = n1 / (r2 + l1)
    m1, m2 = saved + r2 * temp, l1 * temp
    temp = m0 / (r1 + l3)
    b0, saved = r1 * temp, l3 * temp
    temp = m1 / (r2 + l2)
    b1, saved = saved + r2 * temp, l2 * temp
    temp = m2 / (r3 + l1)
    b2, b3 = saved + r3 * temp, l1 * temp
    return i - 3, b0, b1, b2, b3


@njit(cache=True)
def tensor_spline2(t0, t1, coefficients, x):
    """Cubic tensor-product B-spline (clamped knots ``t0``, ``t1``) at points ``x`` (n, 2),
    clipped to the knot span; equals :class:`scipy.interpolate.NdBSpline` (tested)."""
    out = np.empty(x.shape[0])
    for k in range(x.shape[0]):
        i0, a0, a1, a2, a3 = _cubic_basis(t0, x[k, 0])
        i1, c0, c1, c2, c3 = _cubic_basis(t1, x[k, 1])
        wa = (a0, a1, a2, a3)
        total = 0.0
        for a in range(4):
            row = coefficients[i0 + a]
            total += wa[a] * (c0 * row[i1] + c1 * row[i1 + 1] + c2 * row[i1 + 2] + c3 * row[i1 + 3])
        out[k] = total
    return out


@njit(cache=True)
def tensor_spline3(t0, t1, t2, coefficients, x):
    """As :func:`tensor_spline2` in three dimensions, points ``x`` (n, 3)."""
    out = np.empty(x.shape[0])
    for k in range(x.shape[0]):
        out[k] = _spline3_at(t0, t1, t2, coefficients, x[k, 0], x[k, 1], x[k, 2])
    return out


@njit(cache=True, inline="always")
def _spline3_at(t0, t1, t2, coefficients, x0, x1, x2):
    i0, a0, a1, a2, a3 = _cubic_basis(t0, x0)
    i1, b0, b1, b2, b3 = _cubic_basis(t1, x1)
    return _contract3(coefficients, i0, (a0, a1, a2, a3), i1, (b0, b1, b2, b3), t2, x2)


@njit(cache=True, inline="always")
def _contract3(coefficients, i0, wa, i1, wb, t2, x2):
    i2, c0, c1, c2, c3 = _cubic_basis(t2, x2)
    total = 0.0
    for a in range(4):
        for b in range(4):
            line = coefficients[i0 + a, i1 + b]
            total += (wa[a] * wb[b]) * (
                c0 * line[i2] + c1 * line[i2 + 1] + c2 * line[i2 + 2] + c3 * line[i2 + 3]
            )
    return total


@njit(cache=True)
def onset_spline(
    t0, t1, onset, t_left, left, t_right, right, x, log_time, eps, per_efold, per_unit
):
    """Values tabulated in onset coordinates (the stop-start surrogate,
    :mod:`calib.observables.stop_start`), at parameter points ``x`` (n, 2) and
    ``log_time`` (m,): shape (n, m).

    ``onset`` (knots ``t0``, ``t1``) interpolates ln t_c; with w = log_time - ln t_c
    the value comes from ``left`` (w <= 0) or ``right`` (w > 0), splines over
    (x0, x1, sigma), sigma = per_efold ln(1 + |w|/eps) + per_unit |w|, clipped to each
    table's span. The parameter bases are computed once per point.
    """
    n, m = x.shape[0], log_time.size
    out = np.empty((n, m))
    for k in range(n):
        i0, a0, a1, a2, a3 = _cubic_basis(t0, x[k, 0])
        i1, b0, b1, b2, b3 = _cubic_basis(t1, x[k, 1])
        wa = (a0, a1, a2, a3)
        wb = (b0, b1, b2, b3)
        lt = 0.0
        for a in range(4):
            row = onset[i0 + a]
            lt += wa[a] * (b0 * row[i1] + b1 * row[i1 + 1] + b2 * row[i1 + 2] + b3 * row[i1 + 3])
        # the parameter bases of the branch tables: same axes, so same knots as onset's
        for j in range(m):
            w = log_time[j] - lt
            sigma = per_efold * math.log1p(abs(w) / eps) + per_unit * abs(w)
            if w > 0.0:
                out[k, j] = _contract3(right, i0, wa, i1, wb, t_right, sigma)
            else:
                out[k, j] = _contract3(left, i0, wa, i1, wb, t_left, sigma)
    return out


@njit(cache=True, inline="always")
def _cell(x, lo, step, n):
    """(index i of the cell [i, i + 1] of a regular axis holding x, clipped; fraction)."""
    u = (x - lo) / step
    if u <= 0.0:
        return 0, 0.0
    if u >= n - 1:
        return n - 2, 1.0
    i = min(int(u), n - 2)
    return i, u - i


@njit(cache=True, inline="always")
def _linear3(table, i0, f0, i1, f1, s):
    n2 = table.shape[2]
    i2, f2 = _cell(s, 0.0, 1.0, n2)
    total = 0.0
    for a in range(2):
        wa = f0 if a else 1.0 - f0
        for b in range(2):
            wb = f1 if b else 1.0 - f1
            line = table[i0 + a, i1 + b]
            total += wa * wb * ((1.0 - f2) * line[i2] + f2 * line[i2 + 1])
    return total


@njit(cache=True)
def onset_linear(lo0, step0, lo1, step1, onset, left, right, x, log_time, eps, per_efold, per_unit):
    """As :func:`onset_spline`, but multilinear between the nodes of the tables (node
    values; regular parameter axes from ``lo`` by ``step``; sigma nodes 0, 1, ...).

    A value never leaves the range of the 8 nodes around it, so a coarse table cannot
    ring into values the simulation never gives (a cubic spline over a regime boundary
    does: measured, a spurious fit 2.4e4 nats better than the truth).
    """
    n, m = x.shape[0], log_time.size
    n0, n1 = onset.shape
    out = np.empty((n, m))
    for k in range(n):
        i0, f0 = _cell(x[k, 0], lo0, step0, n0)
        i1, f1 = _cell(x[k, 1], lo1, step1, n1)
        lt = (1.0 - f0) * ((1.0 - f1) * onset[i0, i1] + f1 * onset[i0, i1 + 1]) + f0 * (
            (1.0 - f1) * onset[i0 + 1, i1] + f1 * onset[i0 + 1, i1 + 1]
        )
        for j in range(m):
            w = log_time[j] - lt
            sigma = per_efold * math.log1p(abs(w) / eps) + per_unit * abs(w)
            if w > 0.0:
                out[k, j] = _linear3(right, i0, f0, i1, f1, sigma)
            else:
                out[k, j] = _linear3(left, i0, f0, i1, f1, sigma)
    return out
