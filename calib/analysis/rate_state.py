"""Stability and stick slip of the dry rate-and-state laws (SI units).

* :func:`stability_boundary` -- k_c and the period at k_c against the sliding velocity:
  the boundary in (k, v) (closed forms of :mod:`calib.laws.rate_state`; with mass or
  radiation damping it depends on v).
* :func:`growth_rate` -- the exponential growth (or decay) rate of an oscillation in a
  simulated record, to check the linearisation against simulations.
* :func:`stick_slip` -- the settled cycle at one stiffness: amplitude and period of the
  spring force, peak slip velocity (:class:`StickSlipCycle`).
* :func:`stick_slip_study` -- those against k (:class:`StickSlipStudy`). Below k_c the
  quasi-static laws without damping or mass blow up (v -> infinity in finite time); with
  radiation damping or mass the cycle is bounded.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from calib.errors import InputError
from calib.simulation.protocols import DriveHistory
from calib.simulation.rate_state import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    SimulationFailed,
    as_rate_state_law,
    simulate,
)


@dataclass(frozen=True)
class StabilityBoundary:
    """k_c(v) (1/m) and the period at the boundary (s) at each sliding velocity v (m/s).

    Steady sliding at v is stable for k > k_c(v); k_c = 0 (period NaN) where it is
    stable at every stiffness.
    """

    law: str
    velocities: np.ndarray
    critical_stiffness: np.ndarray
    period: np.ndarray


def stability_boundary(law, values: Mapping[str, float], velocities) -> StabilityBoundary:
    """k_c and the period at k_c at each velocity (m/s) of ``velocities``."""
    law = as_rate_state_law(law)
    checked = law.parameter_set({"k": 1.0} | dict(values))
    vs = np.atleast_1d(np.asarray(velocities, float))
    if not np.all(np.isfinite(vs) & (vs > 0)):
        raise InputError(f"velocities must be > 0 m/s, got {vs.tolist()}")
    kc = np.array([law.critical_stiffness(checked, float(v)) for v in vs])
    period = np.array([law.boundary_period(checked, float(v)) for v in vs])
    return StabilityBoundary(law=law.key, velocities=vs, critical_stiffness=kc, period=period)


def growth_rate(t, signal, centre: float, *, skip: int = 1) -> tuple[float, float]:
    """(rate 1/s, period s) of an oscillation ``signal(t)`` about ``centre``.

    The rate is the slope of ln |extreme| against time over the successive extremes of
    |signal - centre| between its zero crossings (after the first ``skip``); the period
    is twice their mean spacing. Positive: growing. NaN when fewer than three extremes.
    """
    t = np.asarray(t, float)
    x = np.asarray(signal, float) - float(centre)
    s = np.sign(x)
    # one extreme of |x| between successive zero crossings
    cross = np.nonzero(s[1:] * s[:-1] < 0)[0] + 1
    idx = []
    for a, b in itertools.pairwise(cross):
        if b - a >= 2:
            idx.append(a + int(np.argmax(np.abs(x[a:b]))))
    idx = idx[skip:]
    if len(idx) < 3:
        return math.nan, math.nan
    te = t[idx]
    amp = np.log(np.abs(x[idx]))
    rate = float(np.polyfit(te, amp, 1)[0])
    return rate, float(2.0 * np.mean(np.diff(te)))


@dataclass(frozen=True)
class StickSlipCycle:
    """The settled motion at stiffness k (1/m) and load-point velocity v_lp (m/s).

    Attributes
    ----------
    stick_slip : bool
        True when the spring force still oscillates after the transient, by more than
        ``tolerance`` and by at least 90 % of its range in the quarter of the run
        before the last (False: steady sliding, or an oscillation still decaying).
    amplitude : peak-to-peak spring force over normal stress in the last cycles
    period : s (NaN without stick slip)
    mu_max, mu_min : extremes of the friction coefficient in the last cycles
    v_max : largest sampled slip velocity in the last cycles, m/s
    cycles : number of cycles measured
    """

    k: float
    v_lp: float
    stick_slip: bool
    amplitude: float
    period: float
    mu_max: float
    mu_min: float
    v_max: float
    cycles: int


def stick_slip(
    law,
    values: Mapping[str, float],
    k: float,
    *,
    v_lp: float | None = None,
    duration: float | None = None,
    transient: float = 0.5,
    samples: int = 40_000,
    perturbation: float = 1e-2,
    tolerance: float = 1e-7,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> StickSlipCycle:
    """Drive at v_lp (default v0) from steady sliding perturbed by ``perturbation``
    (relative, in v_init) and measure the settled cycle after a fraction ``transient``
    of ``duration`` (default 400 Dc_max/v_lp)."""
    law = as_rate_state_law(law)
    d = {**law.defaults(), **values, "k": float(k)}
    v_lp = float(d["v0"] if v_lp is None else v_lp)
    dc = max(float(d[law.state_name("Dc", i)]) for i in range(law.states))
    duration = 400.0 * dc / v_lp if duration is None else float(duration)
    drive = DriveHistory((duration,), (v_lp,))
    t = np.linspace(0.0, duration, samples)
    try:
        traj = simulate(law, d, drive, t, v_init=v_lp * (1.0 + perturbation), rtol=rtol, atol=atol)
    except SimulationFailed as exc:
        raise SimulationFailed(
            f"k = {k:g} 1/m: {exc} (below k_c the quasi-static law needs radiation damping "
            "or mass for a bounded cycle)"
        ) from None
    late = traj.t >= transient * duration
    f = traj.spring[late]
    amplitude = float(f.max() - f.min())
    last = traj.t >= 0.75 * duration
    before = (traj.t >= 0.5 * duration) & ~last
    range_last = float(np.ptp(traj.spring[last]))
    range_before = float(np.ptp(traj.spring[before]))
    oscillating = amplitude > tolerance and range_last >= 0.9 * range_before
    period = math.nan
    cycles = 0
    if oscillating:
        tl = traj.t[late]
        mid = 0.5 * (f.max() + f.min())
        up = np.nonzero((f[:-1] < mid) & (f[1:] >= mid))[0]
        if up.size >= 2:
            # times of upward crossings of the mid level, interpolated
            tc = tl[up] + (mid - f[up]) / (f[up + 1] - f[up]) * (tl[up + 1] - tl[up])
            period = float(np.mean(np.diff(tc)))
            cycles = int(up.size - 1)
    return StickSlipCycle(
        k=float(k),
        v_lp=v_lp,
        stick_slip=bool(oscillating),
        amplitude=amplitude,
        period=period,
        mu_max=float(traj.mu[late].max()),
        mu_min=float(traj.mu[late].min()),
        v_max=float(traj.v[late].max()),
        cycles=cycles,
    )


@dataclass(frozen=True)
class StickSlipStudy:
    """Stick-slip amplitude and period against stiffness at one load-point velocity."""

    law: str
    v_lp: float
    critical_stiffness: float
    k: np.ndarray
    amplitude: np.ndarray
    period: np.ndarray
    v_max: np.ndarray
    stick_slip: np.ndarray
    cycles: tuple[StickSlipCycle, ...]


def stick_slip_study(
    law, values: Mapping[str, float], ks: Sequence[float], *, v_lp: float | None = None, **options
) -> StickSlipStudy:
    """:func:`stick_slip` at each k of ``ks`` (1/m); ``options`` go to it."""
    law = as_rate_state_law(law)
    d = {**law.defaults(), **values}
    v_lp = float(d["v0"] if v_lp is None else v_lp)
    cycles = tuple(stick_slip(law, values, k, v_lp=v_lp, **options) for k in ks)
    return StickSlipStudy(
        law=law.key,
        v_lp=v_lp,
        critical_stiffness=float(law.critical_stiffness({"k": 1.0} | d, v_lp)),
        k=np.array([c.k for c in cycles]),
        amplitude=np.array([c.amplitude for c in cycles]),
        period=np.array([c.period for c in cycles]),
        v_max=np.array([c.v_max for c in cycles]),
        stick_slip=np.array([c.stick_slip for c in cycles]),
        cycles=cycles,
    )
