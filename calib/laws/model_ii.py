"""Model II (Batista & Carlson 1998; eq. 4).

    theta' = (theta - theta_m) [ (theta_M - theta)/tau - alpha (theta - theta_m) U' ]

Melting grows with the state (p = 1). Closed forms: the steady state (eq. 21), the
Hopf point (eq. 24; dimensional eq. 25 corrected for theta_M != 1), the period at
the Hopf point, k_max and the first Lyapunov coefficient, corrected: the printed
(alpha/8)(3/tau - 1) of eqs. (26)/(A11) used formula (A9) with the rotation of (A8)
the wrong way round; the bifurcation is subcritical for every parameter set.
"""

from __future__ import annotations

import math

import numpy as np

from calib.laws.healing_melting import FrictionParameters, HealingMeltingLaw
from calib.laws.registry import get_law


class ModelII(HealingMeltingLaw):
    """Model II: theta' = theta [(1 - theta)/tau - alpha theta U'] (dimensionless, eq. 4)."""

    name = "II"
    aliases = ("2", "model II", "model 2")
    title = "model II (Batista & Carlson 1998)"
    exponent = 1.0
    equation = "theta' = (theta - theta_m)[(theta_M - theta)/tau - alpha (theta - theta_m) U']"

    def steady_state_product(self, c):
        """theta~_ss = 1/(1 + alpha tau V) (eq. 21)."""
        out = 1.0 / (1.0 + np.asarray(c, float))
        return out[()] if out.ndim == 0 else out

    def hopf_velocity(self, tau, alpha):
        """V~_H = [sqrt(alpha tau/(tau + 1)) - 1]/(alpha tau) (eq. 24), vectorised; NaN if
        not > 0."""
        tau = np.asarray(tau, float)
        alpha = np.asarray(alpha, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = alpha * tau / (tau + 1.0)
            v = (np.sqrt(s) - 1.0) / (alpha * tau)
            v = np.where(v > 0, v, np.nan)
        return v[()] if v.ndim == 0 else v

    def hopf_period(self, tau, alpha):
        """2 pi sqrt(tau) (from eq. 23 at gamma = 0)."""
        if not self.hopf_velocity(tau, alpha) > 0:
            return math.nan
        return 2.0 * math.pi * math.sqrt(tau)

    def lyapunov_coefficient(self, tau, alpha):
        """a1 = (3 alpha/8)(1 + 1/tau), the corrected eq. (26)/(A11).

        With omega = -Omega the second term of (A9) changes sign, giving this value,
        positive for all parameters: model II's Hopf bifurcation is always
        subcritical. (The linear part of (A8) is [[0, Omega], [-Omega, 0]]: the
        standard formula's omega is -Omega, which the paper's (A11) misses.) The
        numerical evaluation of the general formula is tested against it.
        """
        return 3.0 * alpha / 8.0 * (1.0 + 1.0 / tau)

    def hopf_coordinate(self, tau, alpha):
        """s = alpha~ tau~/(tau~ + 1) (V~_H = (sqrt(s) - 1)/(alpha~ tau~), eq. 24)."""
        tau = np.asarray(tau, float)
        return np.asarray(alpha, float) * tau / (tau + 1.0)

    def alpha_from_coordinate(self, tau, s):
        return s * (tau + 1.0) / tau

    def k_max(self, params: FrictionParameters) -> float:
        """Delta (sigma Delta alpha - beta/tau), N/m (0 when steady sliding is stable at every
        k)."""
        delta = params.delta_theta
        return max(delta * (params.load * delta * params.alpha - params.beta / params.tau), 0.0)

    @staticmethod
    def printed_hopf_velocity(tau, alpha, k, *, load=0.1, beta=6e4, theta_M=1.0):
        """Eq. (25) exactly as printed (theta_m = 0); right only for theta_M = 1 (m/s)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return (
                theta_M
                / (alpha * tau)
                * (np.sqrt(alpha * tau * load * theta_M / (k * tau + beta)) - 1.0)
            )


#: the registered instance
MODEL_II = get_law(ModelII.name)
