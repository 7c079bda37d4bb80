"""Model I (Carlson & Batista 1996; eq. 3 of Batista & Carlson 1998).

    theta' = (theta - theta_m) [ (theta_M - theta)/tau - alpha U' ]

The melting term does not depend on the state (p = 0). Closed forms: the steady
state (eq. 10), the Hopf point (eq. 16; dimensional eq. 17 corrected for
theta_M != 1), the period at the Hopf point and k_max. Above V = 1/(alpha tau) the
film is melted for good: theta_ss = theta_m (eq. 10), and theta = theta_m is invariant
under eq. 3.
"""

from __future__ import annotations

import math

import numpy as np

from calib.laws.healing_melting import FrictionParameters, HealingMeltingLaw
from calib.laws.registry import get_law


class ModelI(HealingMeltingLaw):
    """Model I: theta' = theta [(1 - theta)/tau - alpha U'] (dimensionless, eq. 3)."""

    name = "I"
    aliases = ("1", "model I", "model 1")
    title = "model I (Carlson & Batista 1996)"
    exponent = 0.0
    equation = "theta' = (theta - theta_m)[(theta_M - theta)/tau - alpha U']"
    #: no hysteresis: V_c(up) = V_c(down) = V_H (Batista & Carlson 1998, Sec. IV; the
    #: paper's Fig. 5 ramps converge to it as the dwell grows, and the fast return-map method gives
    #: |V_c(up)/V_H - 1| < 1e-5 over the whole emulator table, tests/unit/test_emulator.py)
    hysteretic = False
    reference = "Carlson & Batista, Phys. Rev. E 53, 4153 (1996)"

    def steady_state_product(self, c):
        """theta~_ss = 1 - alpha tau V for V < 1/(alpha tau), else 0 (eq. 10)."""
        out = np.maximum(1.0 - np.asarray(c, float), 0.0)
        return out[()] if out.ndim == 0 else out

    def hopf_velocity(self, tau, alpha):
        """V~_H = [1 - 1/(alpha - 1/tau)]/(alpha tau) (eq. 16), vectorised; NaN if not > 0."""
        tau = np.asarray(tau, float)
        alpha = np.asarray(alpha, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            v = (1.0 - 1.0 / (alpha - 1.0 / tau)) / (alpha * tau)
            v = np.where(alpha - 1.0 / tau > 0, v, np.nan)
            v = np.where(v > 0, v, np.nan)
        return v[()] if v.ndim == 0 else v

    def hopf_period(self, tau, alpha):
        """2 pi sqrt(alpha tau - 1) (from eq. 15 at gamma = 0)."""
        if not self.hopf_velocity(tau, alpha) > 0:
            return math.nan
        return 2.0 * math.pi * math.sqrt(alpha * tau - 1.0)

    def trap_velocity(self, tau, alpha):
        """1/(alpha tau): above it theta~_ss = 0 and theta = 0 is invariant (eqs. 3, 10)."""
        return 1.0 / (alpha * tau)

    def lyapunov_coefficient(self, tau, alpha):
        """0: the leading-order coefficient vanishes for model I (checked numerically by
        :func:`calib.laws.healing_melting.lyapunov_coefficient_numeric`); normal forms are
        inconclusive."""
        return 0.0

    def hopf_coordinate(self, tau, alpha):
        """s = alpha~ - 1/tau~ (V~_H = (1 - 1/s)/(alpha~ tau~), eq. 16)."""
        return np.asarray(alpha, float) - 1.0 / np.asarray(tau, float)

    def alpha_from_coordinate(self, tau, s):
        return s + 1.0 / tau

    def k_max(self, params: FrictionParameters) -> float:
        """Delta (sigma alpha - beta/tau), N/m (0 when steady sliding is stable at every k)."""
        return max(
            params.delta_theta * (params.load * params.alpha - params.beta / params.tau), 0.0
        )

    @staticmethod
    def printed_hopf_velocity(tau, alpha, k, *, load=0.1, beta=6e4, theta_M=1.0):
        """Eq. (17) exactly as printed (theta_m = 0); right only for theta_M = 1 (m/s)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return theta_M**2 / (alpha * tau) * (1 - k / ((load * alpha - beta / tau) * theta_M))


#: the registered instance
MODEL_I = get_law(ModelI.name)
