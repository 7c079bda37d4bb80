"""The slip law of Ruina (1983).

    d theta/dt = -(v theta/Dc) ln(v theta/Dc)

State evolves only with slip: at rest (v = 0) it does not heal. Closed forms:
theta_ss = Dc/v; at a constant imposed velocity v, ln(v theta/Dc) decays as
exp(-v t/Dc), i.e. theta(t) = (Dc/v) (v theta0/Dc)^exp(-v t/Dc); linearisation
p = q = 1, r = 0, so k_c = (b - a)/Dc for one state variable (Ruina 1983).
"""

from __future__ import annotations

import math

import numpy as np

from calib.laws.rate_state import RateStateLaw, state_rate


@state_rate
def slip_rate(v, theta, Dc, extra, dmu_dt):
    """d ln(theta)/dt = -(v/Dc) ln(v theta/Dc); 0 at v = 0 (no healing at rest)."""
    if v <= 0.0:
        return 0.0
    return -(v / Dc) * math.log(v * theta / Dc)


@slip_rate.derivative
def slip_partials(v, theta, Dc, extra, dmu_dt, which):
    """d/d(v, theta, Dc, extra, dmu_dt) of -(v/Dc) ln(v theta/Dc) (0 at v = 0)."""
    if v <= 0.0:
        return 0.0
    log_term = math.log(v * theta / Dc)
    if which == 0:
        return -(log_term + 1.0) / Dc
    if which == 1:
        return -v / (Dc * theta)
    if which == 2:
        return v * (log_term + 1.0) / (Dc * Dc)
    return 0.0


class Slip(RateStateLaw):
    """The slip law: d theta/dt = -(v theta/Dc) ln(v theta/Dc)."""

    name = "slip"
    aliases = ("ruina",)
    title = "slip law (Ruina 1983)"
    equation = "d theta/dt = -(v theta/Dc) ln(v theta/Dc)"
    reference = "Ruina, J. Geophys. Res. 88, 10359 (1983)"
    state_rate = slip_rate
    fit_by_default = True

    def linearisation(self, values, V, i=0):
        """(p, q, r) = (1, 1, 0): d ln theta/dt ~ -(V/Dc)(dln theta + dln v)."""
        return 1.0, 1.0, 0.0

    def healing_theta(self, values, theta0, v, t, i=0):
        """theta(t) = (Dc/v) (v theta0/Dc)^exp(-v t/Dc); theta0 at v = 0 (s)."""
        t = np.asarray(t, float)
        if v == 0:
            return np.full_like(t, float(theta0))
        dc = float(values[self.state_name("Dc", i)])
        return dc / v * np.exp(math.log(v * theta0 / dc) * np.exp(-v * t / dc))
