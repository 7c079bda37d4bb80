"""The law of Nagata, Nakatani & Yoshida (2012): aging with a stress-dependent term.

    d theta/dt = 1 - v theta/Dc - (c/b) theta dmu/dt

A rise of the friction (shear stress over normal stress) weakens the state, with the
extra dimensionless parameter c (c = 0 is the aging law). With several state variables
each evolves with its own b: the term of state variable i is -(c/b_i) theta_i dmu/dt.
The state rate needs dmu/dt, the rate of the friction coefficient itself (not of the
spring's force when radiation damping or mass are on): the engine solves for it.

Closed forms: theta_ss = Dc/v; linearisation p = q = 1, r = -c/b, so that for one
state variable k_c = (b - a - eta v)/((1 + c) Dc) without mass; at a constant imposed
velocity (one state variable) dmu/dt = b theta'/theta and the law is the aging law
slowed by 1 + c: theta(t) = Dc/v + (theta0 - Dc/v) exp(-v t/((1 + c) Dc)).
"""

from __future__ import annotations

import numpy as np

from calib.laws.base import ParameterSpec, PriorSpec
from calib.laws.rate_state import PARAMETERS, RateStateLaw, state_rate

C = ParameterSpec(
    "c",
    "dimensionless",
    "stress-weakening coefficient c of the state (0: the aging law)",
    default=2.0,
    bounds=(0.0, 1e3),
    # Nagata et al. (2012) report c of a few for granite; 0-20 spans that generously
    prior=PriorSpec("uniform", 0.0, 20.0),
    search=(0.0, 10.0),
    symbol="c",
)


@state_rate
def nagata_rate(v, theta, Dc, extra, dmu_dt):
    """d ln(theta)/dt = 1/theta - v/Dc - (c/b) dmu/dt, with ``extra`` = c/b."""
    return 1.0 / theta - v / Dc - extra * dmu_dt


@nagata_rate.derivative
def nagata_partials(v, theta, Dc, extra, dmu_dt, which):
    """d/d(v, theta, Dc, extra, dmu_dt) of 1/theta - v/Dc - extra dmu/dt."""
    if which == 0:
        return -1.0 / Dc
    if which == 1:
        return -1.0 / (theta * theta)
    if which == 2:
        return v / (Dc * Dc)
    if which == 3:
        return -dmu_dt
    return -extra


class Nagata(RateStateLaw):
    """The Nagata law: d theta/dt = 1 - v theta/Dc - (c/b) theta dmu/dt."""

    name = "nagata"
    title = "Nagata law (Nagata, Nakatani & Yoshida 2012)"
    equation = "d theta/dt = 1 - v theta/Dc - (c/b) theta dmu/dt"
    reference = "Nagata, Nakatani & Yoshida, J. Geophys. Res. 117, B02314 (2012)"
    parameters = (*PARAMETERS[:4], C, *PARAMETERS[4:])
    state_rate = nagata_rate
    uses_friction_rate = True
    fit_by_default = False

    def state_extra(self, values, i):
        """c/b_i, the coefficient of dmu/dt in d ln(theta_i)/dt."""
        return np.asarray(values["c"], float) / np.asarray(values[self.state_name("b", i)], float)

    def state_extra_derivative(self, values, i, name):
        """d(c/b_i)/d name: 1/b_i for c, -c/b_i^2 for b_i, 0 otherwise."""
        b = np.asarray(values[self.state_name("b", i)], float)
        if name == "c":
            return 1.0 / b
        if name == self.state_name("b", i):
            return -np.asarray(values["c"], float) / (b * b)
        return np.zeros_like(b)

    def linearisation(self, values, V, i=0):
        """(p, q, r) = (1, 1, -c/b_i)."""
        return 1.0, 1.0, -float(values["c"]) / float(values[self.state_name("b", i)])

    def healing_theta(self, values, theta0, v, t, i=0):
        """One state variable at a constant imposed v: the aging curve slowed by 1 + c (s)."""
        if self.states != 1:
            raise NotImplementedError("the closed form holds for one state variable")
        t = np.asarray(t, float)
        c = float(values["c"])
        if v == 0:
            return theta0 + t / (1.0 + c)
        dc = float(values["Dc"])
        ss = dc / v
        return ss + (theta0 - ss) * np.exp(-v * t / ((1.0 + c) * dc))
