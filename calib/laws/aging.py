"""The aging (slowness) law of Dieterich (1979).

    d theta/dt = 1 - v theta/Dc

State heals at rest (theta grows linearly in time when v = 0) and evolves over a slip
Dc when sliding. Closed forms: theta_ss = Dc/v; at a constant imposed velocity v,
theta(t) = Dc/v + (theta0 - Dc/v) exp(-v t/Dc) (theta0 + t at v = 0); linearisation
p = q = 1, r = 0, so k_c = (b - a)/Dc for one state variable (Ruina 1983).
"""

from __future__ import annotations

import numpy as np

from calib.laws.rate_state import RateStateLaw, state_rate


@state_rate
def aging_rate(v, theta, Dc, extra, dmu_dt):
    """d ln(theta)/dt = 1/theta - v/Dc."""
    return 1.0 / theta - v / Dc


@aging_rate.derivative
def aging_partials(v, theta, Dc, extra, dmu_dt, which):
    """d/d(v, theta, Dc, extra, dmu_dt) of 1/theta - v/Dc."""
    if which == 0:
        return -1.0 / Dc
    if which == 1:
        return -1.0 / (theta * theta)
    if which == 2:
        return v / (Dc * Dc)
    return 0.0


class Aging(RateStateLaw):
    """The aging law: d theta/dt = 1 - v theta/Dc."""

    name = "aging"
    aliases = ("dieterich", "slowness")
    title = "aging law (Dieterich 1979)"
    equation = "d theta/dt = 1 - v theta/Dc"
    reference = (
        "Dieterich, J. Geophys. Res. 84, 2161 (1979); Ruina, J. Geophys. Res. 88, 10359 (1983)"
    )
    state_rate = aging_rate
    fit_by_default = True

    def linearisation(self, values, V, i=0):
        """(p, q, r) = (1, 1, 0): d ln theta/dt ~ -(V/Dc)(dln theta + dln v)."""
        return 1.0, 1.0, 0.0

    def healing_theta(self, values, theta0, v, t, i=0):
        """theta(t) = Dc/v + (theta0 - Dc/v) exp(-v t/Dc); theta0 + t at v = 0 (s)."""
        t = np.asarray(t, float)
        if v == 0:
            return theta0 + t
        dc = float(values[self.state_name("Dc", i)])
        ss = dc / v
        return ss + (theta0 - ss) * np.exp(-v * t / dc)
