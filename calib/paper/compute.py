"""The numbers and curves of the reproduction, computed once; no plotting, no files.

:func:`compute` runs one stage per figure of the paper (and the hysteresis sweep),
each a function below, and returns a :class:`PaperResults`. Velocities are in m/s,
forces in N and stiffnesses in N/m unless a key starts with ``nd_``
(dimensionless, eqs. 6 and 18).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from calib.errors import InputError
from calib.laws import FrictionParameters, get_law
from calib.paper.laws import II, LAWS, MODEL_I, MODEL_II, I
from calib.paper.settings import (
    BifurcationIISettings,
    BifurcationISettings,
    HysteresisSettings,
    PaperSettings,
    PhaseDiagramSettings,
    PortraitSettings,
    TraceSettings,
)

if TYPE_CHECKING:
    from calib.analysis.cycles import UnstableCycle

__all__ = [
    "PaperResults",
    "ReferenceNumbers",
    "StickSlipCycle",
    "compute",
    "stick_slip_cycle",
    "unstable_cycle",
]

#: the paper's reference stiffness (Figs. 3 and 5), N/m
REFERENCE_STIFFNESS = 3.5e3
#: the offset above V~_H at which the normal form is checked (just above V~_H, where
#: the normal form's radius sqrt(-gamma/a1), eqs. A12-A14, holds), V~
NORMAL_FORM_DV = 2e-5
#: stiffness at which the paper's smallest Hopf period of model II, 0.96, is found, N/m
PERIOD_STIFFNESS_II = 700.0
#: stiffness of the paper's "V_H ~ 10 um/s" point used to set alpha (Sec. III), N/m
ALPHA_POINT_STIFFNESS = 440.0
#: stiffnesses at which the hysteresis sweep reports the relative loop width, N/m
WIDTH_SPOTS = (100.0, 700.0, 3.5e3, 35e3)


def unstable_cycle(law, nd, V: float, *, rtol: float = 1e-11) -> UnstableCycle | None:
    """Model II's unstable cycle at V~ (:func:`calib.analysis.cycles.unstable_cycle`)."""
    from calib.analysis import cycles

    return cycles.unstable_cycle(law, nd, V, rtol=rtol)


@dataclass(frozen=True)
class StickSlipCycle:
    """The stable stick-slip cycle at V~ (dimensionless): force maximum, period in t~
    and one period of the orbit (f, theta)."""

    V: float
    peak_force: float
    period: float
    f: np.ndarray
    theta: np.ndarray


@dataclass(frozen=True)
class ReferenceNumbers:
    """The single numbers the paper states, computed at its stiffnesses.

    ``fast`` and ``ramp`` are the phase points of both models at
    ``stiffness`` = 3.5 kN/m by the return map and by the paper's ramps;
    ``a1_*`` the first Lyapunov coefficient of model II there (printed formula,
    eq. 26, and the numerical normal form); ``unstable_radius_*`` the unstable
    cycle's radius in (w, z) at V~_H + ``normal_form_dv``, measured and from
    sqrt(-gamma/a1); ``model_II_at_700`` the phase point at 700 N/m; ``V_H_at_440``
    the Hopf velocities (m/s) at 440 N/m.
    """

    stiffness: float
    nd_tau: float
    nd_alpha: float
    fast: dict[str, Any]
    ramp: dict[str, Any]
    a1_numeric: float
    a1_printed: float
    normal_form_dv: float
    unstable_radius_wz: float | None
    unstable_radius_normal_form_corrected: float
    unstable_radius_normal_form_printed: float
    model_II_at_700: Any
    V_H_at_440: dict[str, float]

    def as_dict(self) -> dict:
        """The JSON form (SI; phase points as ``calib phase --json`` writes them)."""
        return {
            "stiffness": self.stiffness,
            "nd_tau": self.nd_tau,
            "nd_alpha": self.nd_alpha,
            "nd_alpha_tau": self.nd_tau * self.nd_alpha,
            "fast": {m: p.as_dict() for m, p in self.fast.items()},
            "ramp": {m: p.as_dict() for m, p in self.ramp.items()},
            "a1_numeric": self.a1_numeric,
            "a1_printed": self.a1_printed,
            "normal_form_dv": self.normal_form_dv,
            "unstable_radius_wz": self.unstable_radius_wz,
            "unstable_radius_normal_form_corrected": self.unstable_radius_normal_form_corrected,
            "unstable_radius_normal_form_printed": self.unstable_radius_normal_form_printed,
            "model_II_at_700": self.model_II_at_700.as_dict(),
            "V_H_at_440": self.V_H_at_440,
        }


@dataclass(frozen=True)
class PaperResults:
    """Everything :func:`compute` found; the figures, the claims table and the files
    are made from this alone. Each figure's part is a dict of floats and arrays
    (keys as in ``numbers.json``)."""

    settings: PaperSettings
    k_max: dict[str, float]
    reference: ReferenceNumbers
    traces: dict
    phase_diagram: dict[str, dict]
    bifurcation_I: dict
    bifurcation_II: list[dict]
    phase_portrait: dict
    hysteresis: dict


def compute(
    settings: PaperSettings, *, progress: Callable[[str], None] | None = None
) -> PaperResults:
    """Every number and curve of the reproduction.

    Parameters
    ----------
    settings : PaperSettings
    progress : callable, optional
        Called with one line of text as each stage starts.
    """

    def say(message: str) -> None:
        if progress is not None:
            progress(message)

    P = settings.params
    k_max = {m: float(get_law(m).k_max(P)) for m in LAWS}
    say("1/7 the paper's single numbers (3.5 kN/m, 700 N/m, 440 N/m)")
    reference = _reference(P)
    say(f"2/7 Fig. 3: force traces ({2 * len(settings.traces.drive_fractions)} runs)")
    traces = _traces(P, settings.traces)
    pd = settings.phase_diagram
    say(
        f"3/7 Fig. 4: phase diagrams ({2 * pd.count} return-map points, "
        f"{2 * len(pd.ramp_stiffnesses)} ramp points)"
    )
    phase = _phase_diagram(P, pd, k_max)
    say(f"4/7 Fig. 5: model I bifurcation diagram ({len(settings.bifurcation_I.dwells)} dwells)")
    bif1 = _bifurcation_I(P, settings.bifurcation_I)
    say(f"5/7 Fig. 6: model II bifurcation diagrams ({len(settings.bifurcation_II.stiffnesses)} k)")
    bif2 = _bifurcation_II(P, settings.bifurcation_II)
    say(f"6/7 Fig. 7: phase portrait ({len(settings.phase_portrait.positions)} velocities)")
    portrait = _phase_portrait(P, settings.phase_portrait)
    say(f"7/7 hysteresis width of model II ({settings.hysteresis.count} stiffnesses)")
    hysteresis = _hysteresis(P, settings.hysteresis, k_max[II])
    return PaperResults(
        settings=settings,
        k_max=k_max,
        reference=reference,
        traces=traces,
        phase_diagram=phase,
        bifurcation_I=bif1,
        bifurcation_II=bif2,
        phase_portrait=portrait,
        hysteresis=hysteresis,
    )


# ----------------------------------------------------------------------------------------
# the stages


def _reference(P: FrictionParameters) -> ReferenceNumbers:
    """The numbers the paper states at 3.5 kN/m, 700 N/m and 440 N/m (Figs. 3, 4; Sec. III, IV)."""
    from calib.analysis.phase import phase_point
    from calib.laws.healing_melting import lyapunov_coefficient_numeric

    law1, law2 = MODEL_I, MODEL_II
    k_ref = REFERENCE_STIFFNESS
    fast = {m: phase_point(m, P, k_ref, method="fast") for m in LAWS}
    ramp = {m: phase_point(m, P, k_ref, method="ramp") for m in LAWS}
    nd2 = law2.dimensionless(P, k_ref)
    a1_printed = nd2.alpha / 8.0 * (3.0 / nd2.tau - 1.0)  # eq. (26) as printed
    a1_numeric = lyapunov_coefficient_numeric(law2, nd2.tau, nd2.alpha)
    # the normal form's prediction r = sqrt(-gamma/a1) (eq. A12) against the measured cycle
    v_nf = fast[II].nd_V_H + NORMAL_FORM_DV
    cycle = unstable_cycle(law2, nd2, v_nf)
    (a, _), (_, d) = law2.jacobian(nd2.tau, nd2.alpha, v_nf)
    gamma = 0.5 * (a + d)
    k440 = ALPHA_POINT_STIFFNESS
    nd1 = law1.dimensionless(P, k_ref)
    return ReferenceNumbers(
        stiffness=k_ref,
        nd_tau=nd1.tau,
        nd_alpha=nd1.alpha,
        fast=fast,
        ramp=ramp,
        a1_numeric=a1_numeric,
        a1_printed=a1_printed,
        normal_form_dv=NORMAL_FORM_DV,
        unstable_radius_wz=cycle.radius_wz if cycle else None,
        unstable_radius_normal_form_corrected=math.sqrt(-gamma / fast[II].a1),
        unstable_radius_normal_form_printed=(
            math.sqrt(-gamma / a1_printed) if a1_printed > 0 else math.nan
        ),
        model_II_at_700=phase_point(II, P, PERIOD_STIFFNESS_II),
        V_H_at_440={m: float(get_law(m).hopf_velocity_si(P, k440)) for m in LAWS},
    )


def _traces(P: FrictionParameters, ts: TraceSettings) -> dict:
    """Fig. 3: constant drives below V_c(up) from a frozen film at rest."""
    from calib.analysis.phase import phase_point
    from calib.simulation import protocols

    runs = {}
    for m in LAWS:
        pp = phase_point(m, P, ts.stiffness)
        runs[m] = []
        for frac in ts.drive_fractions:
            V = frac * pp.Vc_up
            drive = protocols.DriveHistory.constant(V, ts.duration[m])
            tr = protocols.simulate(m, P, ts.stiffness, drive)
            runs[m].append({"V": V, "fraction": frac, "t": tr.t, "F": tr.F})
    return {"stiffness": ts.stiffness, "runs": runs}


def _k_grid(k_min: float, k_top: float, count: int) -> np.ndarray:
    if not k_top > k_min:
        raise InputError(f"stiffness range is empty: k_min = {k_min:g} N/m >= {k_top:g} N/m")
    return np.geomspace(k_min, k_top, count)


def _phase_diagram(P: FrictionParameters, pd: PhaseDiagramSettings, k_max: dict) -> dict:
    """Fig. 4: the closed-form Hopf line, the return-map boundaries and ramp points."""
    from calib.analysis.phase import phase_point

    phase = {}
    for m in LAWS:
        ks = _k_grid(pd.k_min, pd.k_max_fraction * k_max[m], pd.count)
        pts = [phase_point(m, P, float(k)) for k in ks]
        ramps = [
            phase_point(m, P, float(k), method="ramp", dv=pd.ramp_dv, dwell=pd.ramp_dwell)
            for k in pd.ramp_stiffnesses
        ]
        dense = np.geomspace(pd.k_min, k_max[m], 300)
        down = np.array([p.Vc_down for p in pts])
        phase[m] = {
            "k": ks,
            "V_H": np.array([p.V_H for p in pts]),
            "Vc_up": np.array([p.Vc_up for p in pts]),
            "Vc_down": down,
            "tolerance": pts[0].tolerance,
            "closed_form_k": dense,
            "closed_form_V_H": np.asarray(get_law(m).hopf_velocity_si(P, dense)),
            "ramp_k": np.array(pd.ramp_stiffnesses),
            "ramp_up": np.array([p.Vc_up for p in ramps]),
            "ramp_down": np.array([p.Vc_down for p in ramps]),
            "max_deviation_down_vs_closed_form": float(
                np.nanmax(np.abs(down - get_law(m).hopf_velocity_si(P, ks)))
            ),
        }
    phase[I]["max_up_minus_down_relative"] = float(
        np.nanmax((phase[I]["Vc_up"] - phase[I]["Vc_down"]) / phase[I]["Vc_down"])
    )
    return phase


def _ramp_branches(bd) -> dict:
    """The up and down ramps of a bifurcation diagram: velocities, force maxima, transitions."""
    return {
        "up_V": bd.up.velocities,
        "up_max_force": bd.up.max_force,
        "up_transition": bd.up.transition,
        "down_V": bd.down.velocities,
        "down_max_force": bd.down.max_force,
        "down_transition": bd.down.transition,
    }


def _steady_force(law, nd, velocities) -> np.ndarray:
    """f~_ss = theta~_ss + V~ of steady sliding (eqs. 10, 21)."""
    return np.array([law.steady_state(nd.tau, nd.alpha, v) + v for v in velocities])


def _bifurcation_I(P: FrictionParameters, b1: BifurcationISettings) -> dict:
    """Fig. 5: model I ramps at each dwell; the apparent loop is a finite-dwell transient."""
    from calib.simulation import protocols

    law = MODEL_I
    nd = law.dimensionless(P, b1.stiffness)
    runs = []
    for dwell in b1.dwells:
        bd = protocols.bifurcation_diagram(law, nd, *b1.v_range, dv=b1.dv, dwell=dwell)
        branches = _ramp_branches(bd)
        width = branches["up_transition"] - branches["down_transition"]
        runs.append({"dwell": dwell, **branches, "apparent_width": width})
    grid = protocols.ramp_grid(*b1.v_range, b1.dv)
    return {
        "stiffness": b1.stiffness,
        "nd_V_H": law.hopf_velocity(nd.tau, nd.alpha),
        "dv": b1.dv,
        "runs": runs,
        "steady_V": grid,
        "steady_force": _steady_force(law, nd, grid),
    }


def _bifurcation_II(P: FrictionParameters, b2: BifurcationIISettings) -> list[dict]:
    """Fig. 6: model II ramps with the unstable cycle between V_H and V_c(up)."""
    from calib.analysis.phase import phase_point
    from calib.simulation import protocols

    law = MODEL_II
    out = []
    for k in b2.stiffnesses:
        nd = law.dimensionless(P, k)
        pp = phase_point(II, P, k)
        lo, hi = (f * pp.nd_V_H for f in b2.v_range_fraction)
        bd = protocols.bifurcation_diagram(law, nd, lo, hi, dv=b2.dv, dwell=b2.dwell)
        vs = np.linspace(pp.nd_V_H, pp.nd_Vc_up, b2.unstable_cycles + 2)[1:-1]
        cycles = [c for c in (unstable_cycle(law, nd, float(v)) for v in vs) if c is not None]
        fine = np.linspace(lo, hi, 200)
        out.append(
            {
                "stiffness": k,
                "nd_V_H": pp.nd_V_H,
                "nd_Vc_up": pp.nd_Vc_up,
                **_ramp_branches(bd),
                "steady_V": fine,
                "steady_force": _steady_force(law, nd, fine),
                "unstable_V": np.array([c.V for c in cycles]),
                "unstable_peak_force": np.array([c.peak_force for c in cycles]),
                "unstable_radius_wz": np.array([c.radius_wz for c in cycles]),
                "loop_width": pp.Vc_up - pp.V_H,
                "loop_width_relative": (pp.Vc_up - pp.V_H) / pp.V_H,
                "nd_loop_width": pp.nd_Vc_up - pp.nd_V_H,
            }
        )
    return out


def stick_slip_cycle(law, nd, V: float, *, settle_sticks: int = 40) -> StickSlipCycle | None:
    """The stable stick-slip cycle at V~, reached from a frozen film at rest (dimensionless);
    None when the orbit does not settle into stick slip."""
    from calib.simulation.integrate import Orbit

    orbit = Orbit(nd, 0.0, 1.0, rtol=1e-9, atol=1e-12)
    horizon = 1e4 * (1.0 + nd.tau) / max(V, 1e-9)
    res = orbit.run(V, horizon, stop_after_sticks=settle_sticks)
    if res.events.n_sticks < settle_sticks:
        return None
    start = orbit.copy()
    res = orbit.run(V, horizon, stop_after_sticks=1)
    period = orbit.t - start.t
    if not res.events.n_sticks or not period > 0:
        return None
    samples = start.run(V, period, sample_times=start.t + np.linspace(0.0, period, 600)).samples
    return StickSlipCycle(
        V=float(V),
        peak_force=float(np.nanmax(samples[:, 0])),
        period=float(period),
        f=samples[:, 0],
        theta=samples[:, 2],
    )


def _phase_portrait(P: FrictionParameters, pt: PortraitSettings) -> dict:
    """Fig. 7: stable and unstable cycles and the fixed point in the (theta~, f~) plane."""
    from calib.analysis.phase import phase_point

    law = MODEL_II
    nd = law.dimensionless(P, pt.stiffness)
    pp = phase_point(II, P, pt.stiffness)
    cycles = []
    for pos in pt.positions:
        V = pp.nd_V_H + pos * (pp.nd_Vc_up - pp.nd_V_H)
        th_ss = law.steady_state(nd.tau, nd.alpha, V)
        cycles.append(
            {
                "V": V,
                "position": pos,
                "fixed_point": (th_ss, th_ss + V),
                "unstable": unstable_cycle(law, nd, V),
                "stable": stick_slip_cycle(law, nd, V),
            }
        )
    return {
        "stiffness": pt.stiffness,
        "nd_V_H": pp.nd_V_H,
        "nd_Vc_up": pp.nd_Vc_up,
        "cycles": cycles,
    }


def _hysteresis(P: FrictionParameters, hs: HysteresisSettings, k_max_II: float) -> dict:
    """Model II's loop width V_c(up) - V_H from ``hs.k_min`` to near k_max, and whether it
    widens as k -> 0 (the paper's expectation after eq. A14)."""
    from calib.analysis.phase import phase_point

    ks = _k_grid(hs.k_min, hs.k_max_fraction * k_max_II, hs.count)
    pts = [phase_point(II, P, float(k), tol=hs.tolerance) for k in ks]
    width = np.array([p.Vc_up - p.V_H for p in pts])
    rel = width / np.array([p.V_H for p in pts])
    i_peak = int(np.nanargmax(rel))
    spots = {}
    for k in WIDTH_SPOTS:
        p = phase_point(II, P, k, tol=hs.tolerance)
        spots[f"{k:g}"] = (p.Vc_up - p.V_H) / p.V_H
    return {
        "k": ks,
        "width": width,
        "relative_width": rel,
        "tolerance": pts[0].tolerance,
        "nd_tolerance": hs.tolerance,
        "peak_k": float(ks[i_peak]),
        "peak_relative_width": float(rel[i_peak]),
        "smallest_k": float(ks[0]),
        "relative_width_at_smallest_k": float(rel[0]),
        "width_at_smallest_k": float(width[0]),
        "largest_k": float(ks[-1]),
        "relative_width_at_largest_k": float(rel[-1]),
        "peak_width_k": float(ks[int(np.nanargmax(width))]),
        "peak_width": float(np.nanmax(width)),
        "relative_width_at": spots,
        "widens_as_k_to_0": bool(rel[0] > rel[i_peak] * 0.999),
        "monotonic_decrease_below_peak": bool(np.all(np.diff(rel[: i_peak + 1]) > 0)),
    }


def cycle_summary(cycle: UnstableCycle | StickSlipCycle | None) -> dict | None:
    """A cycle's scalars for JSON (the orbit arrays f, theta left out)."""
    if cycle is None:
        return None
    return {k: v for k, v in asdict(cycle).items() if k not in ("f", "theta")}
