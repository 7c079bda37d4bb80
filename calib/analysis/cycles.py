"""Cycles of the sliding block: the unstable cycle of a subcritical Hopf bifurcation
(model II, Fig. 7 of Batista & Carlson 1998), found by a Poincare map."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.laws import Dimensionless, get_law
from calib.laws.healing_melting import normal_form_basis
from calib.simulation import kernel as _k
from calib.simulation.integrate import Orbit


@dataclass(frozen=True)
class UnstableCycle:
    """The unstable limit cycle of model II near V_H (dimensionless).

    ``peak_force`` is the cycle's force maximum (on the Poincare section v = V,
    the force maxima), ``radius_wz`` its mean radius in the normal-form
    coordinates (w, z) of eqs. (A4)-(A8), and (f, theta) one period of the orbit.
    """

    V: float
    peak_force: float
    radius_wz: float
    period: float
    f: np.ndarray
    theta: np.ndarray


def unstable_cycle(
    law, nd: Dimensionless, V: float, *, rtol: float = 1e-11
) -> UnstableCycle | None:
    """Locate the unstable cycle at V~ by bisection on the peak-to-peak Poincare map.

    The section is the line of force maxima v = V through the fixed point. Starting
    on it at amplitude s above the steady force, the orbit's next maximum is lower
    inside the unstable cycle (it spirals in) and higher outside (it spirals out to
    stick slip); the cycle is where the two meet. Returns None if there is none.
    """
    law = get_law(law)
    th_ss = law.steady_state(nd.tau, nd.alpha, V)
    f_ss = th_ss + V
    try:
        S, _, _ = normal_form_basis(law, nd.tau, nd.alpha, V)
    except ValueError:
        return None  # the steady state is not a focus: no small cycle around it

    period_guess = law.hopf_period(nd.tau, nd.alpha)
    if not period_guess > 0:
        period_guess = 2.0 * math.pi

    def first_peak(s):
        """(time, force) of the first genuine force maximum after starting on the section.

        The start lies on the section itself, so rounding can make the kernel report a
        maximum at the very first step; maxima closer than 1e-3 periods are skipped.
        """
        orbit = Orbit(nd, f_ss + s, th_ss + s, stuck=False, rtol=rtol, atol=rtol * 1e-3)
        res = orbit.run(V, 1e3 * (1 + nd.tau), stop_after_peaks=2, stop_after_sticks=1)
        if res.events.n_sticks:
            return math.inf, math.inf
        peaks = res.events.of(_k.PEAK_EVENT)
        real = [i for i in peaks if res.events.t[i] > 1e-3 * period_guess]
        if not real:
            return math.nan, math.nan
        return float(res.events.t[real[0]]), float(res.events.f[real[0]])

    def next_peak(s):
        # on the section v = f - theta = V: f = f_ss + s, theta = theta_ss + s
        if th_ss + s > 1.0 or th_ss + s <= 0:
            return math.nan
        _, f_peak = first_peak(s)
        return f_peak - f_ss

    lo, hi = 0.0, None
    s = 1e-4
    while s < 1.0:
        r = next_peak(s)
        if math.isnan(r):
            return None
        if r > s:
            hi = s
            break
        lo = s
        s *= 1.5
    if hi is None:
        return None
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        r = next_peak(mid)
        if r > mid:
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-13:
            break
    s = 0.5 * (lo + hi)
    period, _ = first_peak(s)
    first = Orbit(nd, f_ss + s, th_ss + s, stuck=False, rtol=rtol, atol=rtol * 1e-3)
    times = np.linspace(0.0, period, 400)
    samp = first.run(V, period, sample_times=times).samples
    f, th = samp[:, 0], samp[:, 2]
    xy = np.vstack([-(f - f_ss), th - th_ss])  # x = U - U_ss = -(f - f_ss)
    wz = np.linalg.solve(S, xy)
    radius = float(np.mean(np.hypot(wz[0], wz[1])))
    return UnstableCycle(
        V=float(V),
        peak_force=float(f_ss + s),
        radius_wz=radius,
        period=float(period),
        f=f,
        theta=th,
    )
