"""Phase diagrams: the Hopf point and the critical velocities at given stiffnesses (SI)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from calib.analysis.transitions import FAST_VC_TOL, critical_velocities
from calib.laws import FrictionParameters, HealingMeltingLaw, get_law
from calib.simulation.protocols import PAPER_DV, PAPER_DWELL, ramp_critical_velocities


@dataclass(frozen=True)
class PhasePoint:
    """Transition velocities of one law at one stiffness.

    SI attributes: ``k`` (N/m), ``V_H``, ``Vc_up``, ``Vc_down``, ``tolerance`` (m/s),
    ``k_max`` (N/m), ``hopf_period`` (s). ``a1`` is the first Lyapunov coefficient in
    the paper's dimensionless normal-form coordinates (it has no SI form without a
    choice of coordinates). ``nd_*`` are the dimensionless values; NaN where
    steady sliding is stable at every V (k >= k_max), and then
    ``stable_at_all_velocities`` is True and :attr:`message` says so in words.
    """

    model: str
    k: float
    V_H: float
    Vc_up: float
    Vc_down: float
    k_max: float
    a1: float
    hopf_period: float
    method: str
    tolerance: float
    nd_tau: float
    nd_alpha: float
    nd_V_H: float
    nd_Vc_up: float
    nd_Vc_down: float
    nd_hopf_period: float
    dwell: float | None = None
    stable_at_all_velocities: bool = False

    @property
    def hysteresis(self) -> float:
        """Vc_up - Vc_down, m/s."""
        return self.Vc_up - self.Vc_down

    @property
    def message(self) -> str:
        """One sentence on what the point means where there are no transitions ('' otherwise)."""
        if not self.stable_at_all_velocities:
            return ""
        if math.isfinite(self.k_max):
            why = f", since k >= k_max = {self.k_max:.5g} N/m"
            if self.k_max <= 0:
                why += " (k_max <= 0: no stiffness gives stick slip with these parameters)"
        else:
            why = " (the closed form has no Hopf point)"
        return (
            f"model {self.model}: steady sliding is stable at every drive velocity at "
            f"k = {self.k:.5g} N/m{why}; there is no Hopf point and no stick slip, so "
            "V_H, V_c(up) and V_c(down) do not exist"
        )

    def as_dict(self) -> dict:
        """The JSON form of ``calib phase --json`` (SI; NaN becomes None)."""

        def clean(x):
            return None if isinstance(x, float) and not math.isfinite(x) else x

        out = {
            "model": self.model,
            "k": self.k,
            "V_H": clean(self.V_H),
            "Vc_up": clean(self.Vc_up),
            "Vc_down": clean(self.Vc_down),
            "k_max": clean(self.k_max),
            "a1": clean(self.a1),
            "hopf_period": clean(self.hopf_period),
            "method": self.method,
            "tolerance": self.tolerance,
            "stable_at_all_velocities": self.stable_at_all_velocities,
            "dimensionless": {
                "tau": self.nd_tau,
                "alpha": self.nd_alpha,
                "V_H": clean(self.nd_V_H),
                "Vc_up": clean(self.nd_Vc_up),
                "Vc_down": clean(self.nd_Vc_down),
                "a1": clean(self.a1),
                "hopf_period": clean(self.nd_hopf_period),
            },
        }
        if self.dwell is not None:
            out["dwell"] = self.dwell
        if self.stable_at_all_velocities:
            out["message"] = self.message
        return out


def phase_point(
    law: str | HealingMeltingLaw,
    params: FrictionParameters,
    k: float,
    *,
    method: str = "fast",
    tol: float = FAST_VC_TOL,
    dv: float = PAPER_DV,
    dwell: float = PAPER_DWELL,
) -> PhasePoint:
    """V_H, V_c(up), V_c(down) at stiffness ``k`` by the fast method or the paper's ramps.

    ``method='fast'``: V_c(down) = V_H exactly and V_c(up) from the return map to
    ``tol`` in V~. ``method='ramp'``: the paper's protocol (steps ``dv`` in V~,
    ``dwell`` in t~); the tolerance is then one step. Where the closed form has no
    Hopf point (k >= k_max) either method answers at once that steady sliding is
    stable at every V (``stable_at_all_velocities``), with no integration.
    """
    law = get_law(law)
    if params.mass != 0.0:
        from calib.errors import InputError

        raise InputError("transition velocities are computed for the overdamped block (mass 0)")
    nd = law.dimensionless(params, k)
    sc = law.scales(params, k)
    vh = law.hopf_velocity(nd.tau, nd.alpha)
    if method == "fast":
        cv = critical_velocities(law, nd, tol=tol)
        up, down, tolerance = cv.up, cv.down, tol
    elif method == "ramp":
        up, down = ramp_critical_velocities(law, nd, dv=dv, dwell=dwell)
        tolerance = dv
    else:
        from calib.errors import InputError

        raise InputError(f"method must be 'fast' or 'ramp', got {method!r}")
    kmax = float(law.k_max(params))
    period = law.hopf_period(nd.tau, nd.alpha)
    a1 = law.lyapunov_coefficient(nd.tau, nd.alpha) if vh > 0 else math.nan
    return PhasePoint(
        model=law.name,
        k=float(k),
        V_H=vh * sc.velocity,
        Vc_up=up * sc.velocity,
        Vc_down=down * sc.velocity,
        k_max=kmax,
        a1=a1,
        hopf_period=period * sc.time,
        method=method,
        tolerance=tolerance * sc.velocity,
        nd_tau=nd.tau,
        nd_alpha=nd.alpha,
        nd_V_H=vh,
        nd_Vc_up=up,
        nd_Vc_down=down,
        nd_hopf_period=period,
        dwell=dwell * sc.time if method == "ramp" else None,
        stable_at_all_velocities=not vh > 0,
    )


def phase_diagram(law, params: FrictionParameters, ks, **kwargs) -> list[PhasePoint]:
    """:func:`phase_point` at each stiffness, in the order given."""
    return [phase_point(law, params, float(k), **kwargs) for k in ks]
