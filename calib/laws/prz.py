"""The PRZ law of Perrin, Rice & Zheng (1995).

    d theta/dt = 1 - (v theta/(2 Dc))^2,   friction term b ln(v0 theta/(2 Dc))

A quadratic variant of the aging law that heals at rest and is symmetric in velocity
steps up and down. Its steady state is theta_ss = 2 Dc/v, and its friction term is
normalised by 2 Dc (``theta_scale = 2``) so that mu_ss = mu0 + (a - b) ln(v/v0), as in
rsfmodel. Closed forms: at a constant imposed velocity v, w = v theta/(2 Dc) follows
w(t) = (w0 + tanh(T))/(1 + w0 tanh(T)), T = v t/(2 Dc) (theta0 + t at v = 0);
linearisation p = q = 1, r = 0, so k_c = (b - a)/Dc for one state variable.
"""

from __future__ import annotations

import numpy as np

from calib.laws.rate_state import RateStateLaw, state_rate


@state_rate
def prz_rate(v, theta, Dc, extra, dmu_dt):
    """d ln(theta)/dt = 1/theta - v^2 theta/(4 Dc^2)."""
    w = v / (2.0 * Dc)
    return 1.0 / theta - w * w * theta


@prz_rate.derivative
def prz_partials(v, theta, Dc, extra, dmu_dt, which):
    """d/d(v, theta, Dc, extra, dmu_dt) of 1/theta - (v/(2 Dc))^2 theta."""
    w = v / (2.0 * Dc)
    if which == 0:
        return -w * theta / Dc
    if which == 1:
        return -1.0 / (theta * theta) - w * w
    if which == 2:
        return 2.0 * w * w * theta / Dc
    return 0.0


class PRZ(RateStateLaw):
    """The PRZ law: d theta/dt = 1 - (v theta/(2 Dc))^2."""

    name = "prz"
    aliases = ("perrin-rice-zheng", "perrin")
    title = "PRZ law (Perrin, Rice & Zheng 1995)"
    equation = "d theta/dt = 1 - (v theta/(2 Dc))^2; mu term b ln(v0 theta/(2 Dc))"
    reference = "Perrin, Rice & Zheng, J. Mech. Phys. Solids 43, 1461 (1995)"
    state_rate = prz_rate
    theta_scale = 2.0
    fit_by_default = False

    def linearisation(self, values, V, i=0):
        """(p, q, r) = (1, 1, 0) at theta_ss = 2 Dc/V."""
        return 1.0, 1.0, 0.0

    def healing_theta(self, values, theta0, v, t, i=0):
        """theta(t) from w = (w0 + tanh(v t/(2 Dc)))/(1 + w0 tanh(v t/(2 Dc))) (s)."""
        t = np.asarray(t, float)
        if v == 0:
            return theta0 + t
        dc = float(values[self.state_name("Dc", i)])
        w0 = v * theta0 / (2.0 * dc)
        th = np.tanh(v * t / (2.0 * dc))
        return 2.0 * dc / v * (w0 + th) / (1.0 + w0 * th)
