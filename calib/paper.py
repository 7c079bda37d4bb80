"""Reproduction of Batista & Carlson, Phys. Rev. E 58, 4985 (1998) by calib's simulation.

``calib run pipelines/batista_carlson_1998.toml`` computes, with the paper's
parameters and no fitting:

* Fig. 3 -- force traces of both models at k = 3.5 kN/m at two drive velocities;
* Fig. 4 -- phase diagrams V_c against k: the closed-form Hopf point (17)/(25)
  against the numerical up and down boundaries (fast return-map method) and a
  few points of the paper's ramp protocol;
* Fig. 5 -- model I bifurcation diagram at 3.5 kN/m for several dwells: the
  apparent hysteresis is a finite-dwell transient;
* Fig. 6 -- model II bifurcation diagrams at 35 and 3.5 kN/m with the hysteresis
  loop and the unstable cycle between V_H and V_c(up);
* Fig. 7 -- phase portrait (theta, F) at 35 kN/m: stick-slip cycles, unstable
  cycles and the fixed point;
* the hysteresis width of model II, V_c(up) - V_H, from ~10 N/m to k_max, and a
  verdict on the paper's expectation that the loop widens as k -> 0;
* a table of every number the paper states beside calib's (SPEC section 6, 7).

Numbers are computed once (:func:`compute`), then drawn and rendered
(:func:`write_outputs`): numbers.json, report.html (self-contained), report.md
and figures/*.png, all written atomically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from calib.errors import InputError
from calib.laws import PAPER_PARAMETERS, FrictionParameters, get_law

__all__ = [
    "PaperSettings",
    "compute",
    "read_paper_settings",
    "run_paper",
    "unstable_cycle",
    "write_outputs",
]


# ----------------------------------------------------------------------------------------
# settings


@dataclass(frozen=True)
class TraceSettings:
    """Fig. 3: traces at ``stiffness`` (N/m), drives at fractions of each model's V_c(up),
    run from a frozen film at rest for ``duration[model]`` (s)."""

    stiffness: float = 3.5e3
    drive_fractions: tuple[float, ...] = (0.6, 0.95)
    duration: dict[str, float] = field(default_factory=lambda: {"I": 2000.0, "II": 300.0})


@dataclass(frozen=True)
class PhaseDiagramSettings:
    """Fig. 4: ``count`` log-spaced stiffnesses from ``k_min`` to ``k_max_fraction`` k_max
    (N/m), the fast method; ramp-protocol points at ``ramp_stiffnesses`` (dimensionless
    step ``ramp_dv`` and dwell ``ramp_dwell``)."""

    k_min: float = 100.0
    count: int = 30
    k_max_fraction: float = 0.97
    ramp_stiffnesses: tuple[float, ...] = (700.0, 3.5e3, 35e3)
    ramp_dv: float = 1e-3
    ramp_dwell: float = 400.0


@dataclass(frozen=True)
class BifurcationISettings:
    """Fig. 5: model I ramps up and down over ``v_range`` (V~) in steps ``dv`` for each dwell."""

    stiffness: float = 3.5e3
    dwells: tuple[float, ...] = (5.0, 10.0, 25.0, 100.0, 400.0)
    v_range: tuple[float, float] = (0.275, 0.292)
    dv: float = 1e-4


@dataclass(frozen=True)
class BifurcationIISettings:
    """Fig. 6: model II ramps over ``v_range_fraction`` of V~_H at each stiffness, and the
    unstable cycle at ``unstable_cycles`` velocities strictly between V_H and V_c(up)."""

    stiffnesses: tuple[float, ...] = (35e3, 3.5e3)
    v_range_fraction: tuple[float, float] = (0.9, 1.12)
    dv: float = 1e-3
    dwell: float = 400.0
    unstable_cycles: int = 5


@dataclass(frozen=True)
class PortraitSettings:
    """Fig. 7: (theta, F) at ``stiffness``; velocities at ``positions`` in (V_H, V_c(up))."""

    stiffness: float = 35e3
    positions: tuple[float, ...] = (0.2, 0.5, 0.8)


@dataclass(frozen=True)
class HysteresisSettings:
    """Hysteresis width of model II at ``count`` log-spaced k from ``k_min`` to
    ``k_max_fraction`` k_max; V_c(up) to ``tolerance`` in V~."""

    k_min: float = 10.0
    count: int = 40
    k_max_fraction: float = 0.97
    tolerance: float = 1e-7


@dataclass(frozen=True)
class PaperSettings:
    """Everything the paper reproduction needs (SI unless a field says dimensionless)."""

    path: Path | None = None
    params: FrictionParameters = PAPER_PARAMETERS
    traces: TraceSettings = TraceSettings()
    phase_diagram: PhaseDiagramSettings = PhaseDiagramSettings()
    bifurcation_I: BifurcationISettings = BifurcationISettings()
    bifurcation_II: BifurcationIISettings = BifurcationIISettings()
    phase_portrait: PortraitSettings = PortraitSettings()
    hysteresis: HysteresisSettings = HysteresisSettings()
    out_dir: Path = Path("reports/batista_carlson_1998")
    dpi: int = 100

    kind: str = "paper"


_TABLE_KEYS = {
    "parameters": ("tau", "alpha", "load", "beta", "theta_m", "theta_M"),
    "traces": ("stiffness", "drive_fractions", "duration_I", "duration_II"),
    "phase_diagram": (
        "k_min",
        "count",
        "k_max_fraction",
        "ramp_stiffnesses",
        "ramp_dv",
        "ramp_dwell",
    ),
    "bifurcation_I": ("stiffness", "dwells", "v_range", "dv"),
    "bifurcation_II": ("stiffnesses", "v_range_fraction", "dv", "dwell", "unstable_cycles"),
    "phase_portrait": ("stiffness", "positions"),
    "hysteresis": ("k_min", "count", "k_max_fraction", "tolerance"),
    "output": ("dir", "dpi"),
}
_PARAMETER_KINDS = {
    "tau": "time",
    "alpha": "inverse_length",
    "load": "force",
    "beta": "viscous",
    "theta_m": "dimensionless",
    "theta_M": "dimensionless",
}


def read_paper_settings(r, doc: dict, path: Path) -> PaperSettings | None:
    """PaperSettings from a parsed ``kind = "paper"`` pipeline (problems go to ``r``)."""
    r.unknown(doc, ("kind", "description", *_TABLE_KEYS), "")
    t = {name: r.table(doc, name) for name in _TABLE_KEYS}
    for name, keys in _TABLE_KEYS.items():
        r.unknown(t[name], keys, f"[{name}]")

    values = {}
    for key, kind in _PARAMETER_KINDS.items():
        values[key] = r.quantity(
            t["parameters"], key, "[parameters]", kind, getattr(PAPER_PARAMETERS, key)
        )
    try:
        params = FrictionParameters(**values) if None not in values.values() else None
    except InputError as exc:
        r.problem("[parameters]", str(exc))
        params = None

    d = TraceSettings()
    w = "[traces]"
    fractions = r.numbers(t["traces"], "drive_fractions", w, positive=True)
    traces = TraceSettings(
        stiffness=r.quantity(t["traces"], "stiffness", w, "stiffness", d.stiffness, positive=True),
        drive_fractions=tuple(fractions) if fractions else d.drive_fractions,
        duration={
            m: r.quantity(t["traces"], f"duration_{m}", w, "time", d.duration[m], positive=True)
            for m in ("I", "II")
        },
    )

    d = PhaseDiagramSettings()
    w = "[phase_diagram]"
    ramp_ks = r.quantities(t["phase_diagram"], "ramp_stiffnesses", w, "stiffness", positive=True)
    phase = PhaseDiagramSettings(
        k_min=r.quantity(t["phase_diagram"], "k_min", w, "stiffness", d.k_min, positive=True),
        count=r.integer(t["phase_diagram"], "count", w, d.count, minimum=2),
        k_max_fraction=_fraction(r, t["phase_diagram"], "k_max_fraction", w, d.k_max_fraction),
        ramp_stiffnesses=tuple(ramp_ks) if ramp_ks is not None else d.ramp_stiffnesses,
        ramp_dv=r.number(t["phase_diagram"], "ramp_dv", w, d.ramp_dv, positive=True),
        ramp_dwell=r.number(t["phase_diagram"], "ramp_dwell", w, d.ramp_dwell, positive=True),
    )

    d = BifurcationISettings()
    w = "[bifurcation_I]"
    dwells = r.numbers(t["bifurcation_I"], "dwells", w, positive=True)
    v_range = r.numbers(t["bifurcation_I"], "v_range", w, positive=True, length=2)
    if v_range and not v_range[1] > v_range[0]:
        r.problem(f"{w} v_range", f"expected [low, high] with high > low, got {v_range!r}")
    bif1 = BifurcationISettings(
        stiffness=r.quantity(
            t["bifurcation_I"], "stiffness", w, "stiffness", d.stiffness, positive=True
        ),
        dwells=tuple(dwells) if dwells else d.dwells,
        v_range=tuple(v_range) if v_range else d.v_range,
        dv=r.number(t["bifurcation_I"], "dv", w, d.dv, positive=True),
    )

    d = BifurcationIISettings()
    w = "[bifurcation_II]"
    ks = r.quantities(t["bifurcation_II"], "stiffnesses", w, "stiffness", positive=True)
    v_frac = r.numbers(t["bifurcation_II"], "v_range_fraction", w, positive=True, length=2)
    if v_frac and not v_frac[1] > v_frac[0]:
        r.problem(f"{w} v_range_fraction", f"expected [low, high] with high > low, got {v_frac!r}")
    bif2 = BifurcationIISettings(
        stiffnesses=tuple(ks) if ks else d.stiffnesses,
        v_range_fraction=tuple(v_frac) if v_frac else d.v_range_fraction,
        dv=r.number(t["bifurcation_II"], "dv", w, d.dv, positive=True),
        dwell=r.number(t["bifurcation_II"], "dwell", w, d.dwell, positive=True),
        unstable_cycles=r.integer(
            t["bifurcation_II"], "unstable_cycles", w, d.unstable_cycles, minimum=0
        ),
    )

    d = PortraitSettings()
    w = "[phase_portrait]"
    positions = r.numbers(t["phase_portrait"], "positions", w, positive=True)
    if positions and not all(0 < p < 1 for p in positions):
        r.problem(f"{w} positions", f"expected numbers strictly between 0 and 1, got {positions!r}")
    portrait = PortraitSettings(
        stiffness=r.quantity(
            t["phase_portrait"], "stiffness", w, "stiffness", d.stiffness, positive=True
        ),
        positions=tuple(positions) if positions else d.positions,
    )

    d = HysteresisSettings()
    w = "[hysteresis]"
    hyst = HysteresisSettings(
        k_min=r.quantity(t["hysteresis"], "k_min", w, "stiffness", d.k_min, positive=True),
        count=r.integer(t["hysteresis"], "count", w, d.count, minimum=2),
        k_max_fraction=_fraction(r, t["hysteresis"], "k_max_fraction", w, d.k_max_fraction),
        tolerance=r.number(t["hysteresis"], "tolerance", w, d.tolerance, positive=True),
    )

    out_dir = PaperSettings.out_dir
    if "dir" in t["output"]:
        out_dir = r.path(t["output"]["dir"], "[output] dir", must_exist=False) or out_dir
    else:
        out_dir = (path.resolve().parent.parent / "reports" / path.stem).resolve()
    dpi = r.integer(t["output"], "dpi", "[output]", 100, minimum=30)
    if r.problems or params is None:
        return None
    return PaperSettings(
        path=path,
        params=params,
        traces=traces,
        phase_diagram=phase,
        bifurcation_I=bif1,
        bifurcation_II=bif2,
        phase_portrait=portrait,
        hysteresis=hyst,
        out_dir=out_dir,
        dpi=dpi,
    )


def _fraction(r, table, key, where, default):
    value = r.number(table, key, where, default, positive=True)
    if value is not None and not 0 < value < 1:
        r.problem(f"{where} {key}", f"expected a number in (0, 1), got {value!r}")
        return default
    return value


# ----------------------------------------------------------------------------------------
# the unstable cycle (Poincare map on the line of force maxima)


@dataclass(frozen=True)
class Cycle:
    """One closed orbit in the (theta~, f~) plane (dimensionless).

    ``peak_force`` is the orbit's force maximum, ``radius_wz`` its mean radius in
    the normal-form coordinates (w, z) of eqs. (A4)-(A8) (NaN for stick-slip
    cycles), ``period`` in t~.
    """

    V: float
    peak_force: float
    radius_wz: float
    period: float
    f: np.ndarray
    theta: np.ndarray


def unstable_cycle(law, nd, V: float, *, rtol: float = 1e-11) -> Cycle | None:
    """Model II's unstable cycle at V~ (:func:`calib.analysis.cycles.unstable_cycle`)."""
    from calib.analysis.cycles import unstable_cycle as _unstable_cycle

    c = _unstable_cycle(law, nd, V, rtol=rtol)
    if c is None:
        return None
    return Cycle(
        V=c.V, peak_force=c.peak_force, radius_wz=c.radius_wz, period=c.period, f=c.f, theta=c.theta
    )


def stick_slip_cycle(law, nd, V: float, *, settle_sticks: int = 40) -> Cycle | None:
    """The stable stick-slip cycle at V~, reached from a frozen film at rest (dimensionless)."""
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
    return Cycle(
        V=float(V),
        peak_force=float(np.nanmax(samples[:, 0])),
        radius_wz=math.nan,
        period=float(period),
        f=samples[:, 0],
        theta=samples[:, 2],
    )


# ----------------------------------------------------------------------------------------
# computation


def _k_grid(k_min: float, k_top: float, count: int) -> np.ndarray:
    if not k_top > k_min:
        raise InputError(f"stiffness range is empty: k_min = {k_min:g} N/m >= {k_top:g} N/m")
    return np.geomspace(k_min, k_top, count)


def _claim(name, paper, calib_value, unit, rel_tol, *, note="", source=""):
    """One row of the paper-vs-calib table; ``agrees`` within ``rel_tol`` (None: no test)."""
    if rel_tol is None or paper is None or calib_value is None:
        agrees = None
    else:
        agrees = bool(abs(calib_value - paper) <= rel_tol * abs(paper))
    return {
        "quantity": name,
        "paper": paper,
        "calib": calib_value,
        "unit": unit,
        "relative_tolerance": rel_tol,
        "agrees": agrees,
        "source": source,
        "note": note,
    }


def compute(settings: PaperSettings, *, progress=None) -> dict[str, Any]:
    """Every number and curve of the reproduction (plain dicts of floats and arrays).

    Velocities are in m/s and forces in N unless a key says ``nd_`` (dimensionless).
    """
    from calib import analysis
    from calib.analysis.phase import phase_point
    from calib.simulation import protocols

    def say(msg):
        if progress:
            progress(msg)

    P = settings.params
    law1, law2 = get_law("I"), get_law("II")
    pkw = {"load": P.load, "beta": P.beta, "theta_m": P.theta_m, "theta_M": P.theta_M}
    k_max = {m: float(analysis.k_max(m, P.tau, P.alpha, **pkw)) for m in ("I", "II")}
    out: dict[str, Any] = {"k_max": k_max}

    # --- the paper's reference stiffness, 3.5 kN/m ------------------------------------------
    k_ref = 3.5e3
    ref = {m: phase_point(m, P, k_ref, method="fast") for m in ("I", "II")}
    ramp_ref = {m: phase_point(m, P, k_ref, method="ramp") for m in ("I", "II")}
    nd2 = law2.dimensionless(P, k_ref)
    a1_printed = nd2.alpha / 8.0 * (3.0 / nd2.tau - 1.0)
    a1_numeric = analysis.lyapunov_coefficient_numeric(law2, nd2.tau, nd2.alpha)
    # normal form check: the unstable cycle just above V_H (SPEC section 4)
    dv_nf = 2e-5
    v_nf = ref["II"].nd_V_H + dv_nf
    cyc_nf = unstable_cycle(law2, nd2, v_nf)
    (a, _), (_, dd) = law2.jacobian(nd2.tau, nd2.alpha, v_nf)
    gamma = 0.5 * (a + dd)
    r_corrected = math.sqrt(-gamma / ref["II"].a1)
    r_printed = math.sqrt(-gamma / a1_printed) if a1_printed > 0 else math.nan
    p700 = phase_point("II", P, 700.0)
    p440 = {m: float(analysis.hopf_velocity(m, P.tau, P.alpha, 440.0, **pkw)) for m in ("I", "II")}
    say("reference numbers done")

    # --- Fig. 3: traces ----------------------------------------------------------------------
    ts = settings.traces
    traces = {}
    for m in ("I", "II"):
        pp = phase_point(m, P, ts.stiffness)
        traces[m] = []
        for frac in ts.drive_fractions:
            V = frac * pp.Vc_up
            tr = protocols.simulate(
                m, P, ts.stiffness, protocols.DriveHistory.constant(V, ts.duration[m])
            )
            traces[m].append({"V": V, "fraction": frac, "t": tr.t, "F": tr.F})
    out["traces"] = {"stiffness": ts.stiffness, "runs": traces}
    say("Fig. 3 done")

    # --- Fig. 4: phase diagrams --------------------------------------------------------------
    pd = settings.phase_diagram
    phase = {}
    for m in ("I", "II"):
        ks = _k_grid(pd.k_min, pd.k_max_fraction * k_max[m], pd.count)
        pts = [phase_point(m, P, float(k)) for k in ks]
        ramps = [
            phase_point(m, P, float(k), method="ramp", dv=pd.ramp_dv, dwell=pd.ramp_dwell)
            for k in pd.ramp_stiffnesses
        ]
        dense = np.geomspace(pd.k_min, k_max[m], 300)
        phase[m] = {
            "k": ks,
            "V_H": np.array([p.V_H for p in pts]),
            "Vc_up": np.array([p.Vc_up for p in pts]),
            "Vc_down": np.array([p.Vc_down for p in pts]),
            "tolerance": pts[0].tolerance,
            "closed_form_k": dense,
            "closed_form_V_H": np.asarray(analysis.hopf_velocity(m, P.tau, P.alpha, dense, **pkw)),
            "ramp_k": np.array(pd.ramp_stiffnesses),
            "ramp_up": np.array([p.Vc_up for p in ramps]),
            "ramp_down": np.array([p.Vc_down for p in ramps]),
            "max_deviation_down_vs_closed_form": float(
                np.nanmax(
                    np.abs(
                        np.array([p.Vc_down for p in pts])
                        - analysis.hopf_velocity(m, P.tau, P.alpha, ks, **pkw)
                    )
                )
            ),
        }
    phase["I"]["max_up_minus_down_relative"] = float(
        np.nanmax((phase["I"]["Vc_up"] - phase["I"]["Vc_down"]) / phase["I"]["Vc_down"])
    )
    out["phase_diagram"] = phase
    say("Fig. 4 done")

    # --- Fig. 5: model I bifurcation diagram -------------------------------------------------
    b1 = settings.bifurcation_I
    nd1 = law1.dimensionless(P, b1.stiffness)
    bif1 = []
    for dwell in b1.dwells:
        bd = protocols.bifurcation_diagram(law1, nd1, *b1.v_range, dv=b1.dv, dwell=dwell)
        bif1.append(
            {
                "dwell": dwell,
                "up_V": bd.up.velocities,
                "up_max_force": bd.up.max_force,
                "up_transition": bd.up.transition,
                "down_V": bd.down.velocities,
                "down_max_force": bd.down.max_force,
                "down_transition": bd.down.transition,
                "apparent_width": bd.up.transition - bd.down.transition,
            }
        )
    grid = protocols.ramp_grid(*b1.v_range, b1.dv)
    out["bifurcation_I"] = {
        "stiffness": b1.stiffness,
        "nd_V_H": law1.hopf_velocity(nd1.tau, nd1.alpha),
        "dv": b1.dv,
        "runs": bif1,
        "steady_V": grid,
        "steady_force": np.array([law1.steady_state(nd1.tau, nd1.alpha, v) + v for v in grid]),
    }
    say("Fig. 5 done")

    # --- Fig. 6: model II bifurcation diagrams with the unstable cycle ------------------------
    b2 = settings.bifurcation_II
    bif2 = []
    for k in b2.stiffnesses:
        nd = law2.dimensionless(P, k)
        pp = phase_point("II", P, k)
        lo, hi = (f * pp.nd_V_H for f in b2.v_range_fraction)
        bd = protocols.bifurcation_diagram(law2, nd, lo, hi, dv=b2.dv, dwell=b2.dwell)
        vs = np.linspace(pp.nd_V_H, pp.nd_Vc_up, b2.unstable_cycles + 2)[1:-1]
        cycles = [unstable_cycle(law2, nd, float(v)) for v in vs]
        fine = np.linspace(lo, hi, 200)
        bif2.append(
            {
                "stiffness": k,
                "nd_V_H": pp.nd_V_H,
                "nd_Vc_up": pp.nd_Vc_up,
                "up_V": bd.up.velocities,
                "up_max_force": bd.up.max_force,
                "up_transition": bd.up.transition,
                "down_V": bd.down.velocities,
                "down_max_force": bd.down.max_force,
                "down_transition": bd.down.transition,
                "steady_V": fine,
                "steady_force": np.array(
                    [law2.steady_state(nd.tau, nd.alpha, v) + v for v in fine]
                ),
                "unstable_V": np.array([c.V for c in cycles if c is not None]),
                "unstable_peak_force": np.array([c.peak_force for c in cycles if c is not None]),
                "unstable_radius_wz": np.array([c.radius_wz for c in cycles if c is not None]),
                "loop_width": pp.Vc_up - pp.V_H,
                "loop_width_relative": (pp.Vc_up - pp.V_H) / pp.V_H,
                "nd_loop_width": pp.nd_Vc_up - pp.nd_V_H,
            }
        )
    out["bifurcation_II"] = bif2
    say("Fig. 6 done")

    # --- Fig. 7: phase portrait ----------------------------------------------------------------
    pt = settings.phase_portrait
    nd = law2.dimensionless(P, pt.stiffness)
    pp = phase_point("II", P, pt.stiffness)
    portrait = []
    for pos in pt.positions:
        V = pp.nd_V_H + pos * (pp.nd_Vc_up - pp.nd_V_H)
        th_ss = law2.steady_state(nd.tau, nd.alpha, V)
        portrait.append(
            {
                "V": V,
                "position": pos,
                "fixed_point": (th_ss, th_ss + V),
                "unstable": unstable_cycle(law2, nd, V),
                "stable": stick_slip_cycle(law2, nd, V),
            }
        )
    out["phase_portrait"] = {
        "stiffness": pt.stiffness,
        "nd_V_H": pp.nd_V_H,
        "nd_Vc_up": pp.nd_Vc_up,
        "cycles": portrait,
    }
    say("Fig. 7 done")

    # --- hysteresis width of model II across k -------------------------------------------------
    hs = settings.hysteresis
    ks = _k_grid(hs.k_min, hs.k_max_fraction * k_max["II"], hs.count)
    pts = [phase_point("II", P, float(k), tol=hs.tolerance) for k in ks]
    width = np.array([p.Vc_up - p.V_H for p in pts])
    vh = np.array([p.V_H for p in pts])
    rel = width / vh
    i_peak = int(np.nanargmax(rel))
    spot = {
        f"{k:g}": (lambda p: (p.Vc_up - p.V_H) / p.V_H)(phase_point("II", P, k, tol=hs.tolerance))
        for k in (100.0, 700.0, 3.5e3, 35e3)
    }
    widens = bool(rel[0] > rel[i_peak] * 0.999)
    out["hysteresis"] = {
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
        "relative_width_at": spot,
        "widens_as_k_to_0": widens,
        "monotonic_decrease_below_peak": bool(np.all(np.diff(rel[: i_peak + 1]) > 0)),
    }
    say("hysteresis sweep done")

    # --- the table of the paper's numbers ------------------------------------------------------
    um = 1e6
    nd1_ref = law1.dimensionless(P, k_ref)
    h = out["hysteresis"]
    b2_by_k = {round(b["stiffness"]): b for b in bif2}
    claims = [
        _claim(
            "V_H(I) at 3.5 kN/m (eq. 17)",
            0.475,
            ref["I"].V_H * um,
            "um/s",
            2e-3,
            source="Fig. 3, text",
        ),
        _claim(
            "V_c(I) up at 3.5 kN/m, fast return map",
            0.475,
            ref["I"].Vc_up * um,
            "um/s",
            2e-3,
            note=f"tolerance {ref['I'].tolerance * um:.2g} um/s; equals V_H: no hysteresis",
        ),
        _claim(
            "V_c(I) up at 3.5 kN/m, paper's ramp (dV~ 0.001, dwell 400)",
            0.475,
            ramp_ref["I"].Vc_up * um,
            "um/s",
            3e-3,
            note=f"V~ = {ramp_ref['I'].nd_Vc_up:.4g}; down ramp: "
            f"{ramp_ref['I'].Vc_down * um:.4g} um/s (first grid step below V_H)",
        ),
        _claim("V~_H(I) at 3.5 kN/m", 0.285, ref["I"].nd_V_H, "", 2e-3),
        _claim(
            "V_H(II) = V_c(II) down at 3.5 kN/m (eq. 25)",
            0.3639,
            ref["II"].V_H * um,
            "um/s",
            1e-3,
            source="SPEC 6",
        ),
        _claim(
            "V_c(II) up at 3.5 kN/m, paper's ramp",
            0.397,
            ramp_ref["II"].Vc_up * um,
            "um/s",
            2e-3,
            note=f"first V~ on the grid: {ramp_ref['II'].nd_Vc_up:.4g} (paper: 0.238)",
            source="Fig. 3",
        ),
        _claim("V~_c(II) up on the ramp grid", 0.238, ramp_ref["II"].nd_Vc_up, "", 1e-6),
        _claim(
            "V_c(II) up at 3.5 kN/m, converged (fast return map)",
            0.3955,
            ref["II"].Vc_up * um,
            "um/s",
            1e-3,
            note=f"V~ = {ref['II'].nd_Vc_up:.5g}; tolerance {ref['II'].tolerance * um:.2g} um/s",
            source="SPEC 6",
        ),
        _claim("k_max, model I", 7.0e4, k_max["I"], "N/m", 1e-9, source="text"),
        _claim("k_max, model II", 7.0e4, k_max["II"], "N/m", 1e-9, source="text"),
        _claim(
            "period at Hopf, model I (any k)",
            9.6,
            ref["I"].nd_hopf_period,
            "t~",
            5e-3,
            note=f"2 pi sqrt(alpha~ tau~ - 1) = {ref['I'].nd_hopf_period:.5g}; "
            f"{ref['I'].hopf_period:.4g} s at 3.5 kN/m",
        ),
        _claim(
            "period at Hopf, model II at 700 N/m",
            0.96,
            p700.nd_hopf_period,
            "t~",
            5e-3,
            note=f"2 pi sqrt(tau~) = {p700.nd_hopf_period:.5g}; {p700.hopf_period:.4g} s",
        ),
        _claim(
            "a1(II) at 3.5 kN/m, corrected (3 alpha~/8)(1 + 1/tau~)",
            102.55,
            ref["II"].a1,
            "",
            1e-4,
            note=f"numerical normal form: {a1_numeric:.5g}; > 0: subcritical at every k",
        ),
        _claim(
            "a1(II) at 3.5 kN/m, printed (alpha~/8)(3/tau~ - 1) (eq. 26)",
            88.27,
            a1_printed,
            "",
            1e-4,
            note="formula as printed; wrong sign of the second term of (A9)",
        ),
        _claim(
            "unstable-cycle radius in (w, z) at V~_H + 2e-5, 3.5 kN/m",
            0.001898,
            cyc_nf.radius_wz if cyc_nf else None,
            "",
            0.01,
            note=f"sqrt(-gamma/a1): {r_corrected:.5g} with the corrected a1, "
            f"{r_printed:.5g} with the printed",
            source="SPEC 4 (measured)",
        ),
        _claim(
            "V_H(I) at 440 N/m (paper: 10 um/s used to set alpha)",
            10.0,
            p440["I"] * um,
            "um/s",
            0.05,
            note="inconsistent: with 1/alpha = 1 um eq. (17) gives this (SPEC 7)",
            source="text",
        ),
        _claim(
            "V_H(II) at 440 N/m (paper: 10 um/s used to set alpha)",
            10.0,
            p440["II"] * um,
            "um/s",
            0.05,
            note="inconsistent: with 1/alpha = 1 um eq. (25) gives this (SPEC 7)",
            source="text",
        ),
    ]
    k35, k3 = b2_by_k.get(35000), b2_by_k.get(3500)
    if k35 and k3:
        claims.append(
            {
                "quantity": "Fig. 6: loop narrower at 35 kN/m than at 3.5 kN/m",
                "paper": "yes",
                "calib": (
                    f"{'yes' if k35['loop_width'] < k3['loop_width'] else 'no'}: "
                    f"{k35['loop_width'] * um:.4g} vs {k3['loop_width'] * um:.4g} um/s "
                    f"({k35['loop_width_relative']:.1%} vs {k3['loop_width_relative']:.1%} of V_H)"
                ),
                "unit": "",
                "relative_tolerance": None,
                "agrees": bool(k35["loop_width"] < k3["loop_width"]),
                "source": "Fig. 6",
                "note": "V_c(up) - V_H by the fast method",
            }
        )
    claims.append(
        {
            "quantity": "hysteresis loop widens as k -> 0 (text after eq. A14)",
            "paper": "yes",
            "calib": (
                f"{'yes' if h['widens_as_k_to_0'] else 'no'}: relative width peaks at "
                f"{h['peak_relative_width']:.1%} near k = {h['peak_k']:.3g} N/m and falls to "
                f"{h['relative_width_at_smallest_k']:.2%} at {h['smallest_k']:.3g} N/m "
                f"(and to {h['relative_width_at_largest_k']:.2%} at {h['largest_k']:.3g} N/m)"
            ),
            "unit": "",
            "relative_tolerance": None,
            "agrees": h["widens_as_k_to_0"],
            "source": "Appendix",
            "note": "V_c(up) - V_H, fast method to 1e-7 in V~",
        }
    )
    out["claims"] = claims
    out["reference"] = {
        "stiffness": k_ref,
        "nd_tau": nd1_ref.tau,
        "nd_alpha": nd1_ref.alpha,
        "nd_alpha_tau": nd1_ref.tau * nd1_ref.alpha,
        "fast": {m: ref[m].as_dict() for m in ref},
        "ramp": {m: ramp_ref[m].as_dict() for m in ramp_ref},
        "a1_numeric": a1_numeric,
        "a1_printed": a1_printed,
        "unstable_radius_wz": cyc_nf.radius_wz if cyc_nf else None,
        "unstable_radius_normal_form_corrected": r_corrected,
        "unstable_radius_normal_form_printed": r_printed,
        "V_H_at_440": p440,
    }
    return out


# ----------------------------------------------------------------------------------------
# figures


def _plot_ramps(ax, steady_V, steady_force, run) -> None:
    """Steady sliding and the up/down ramps' maximum spring force (Figs. 5 and 6)."""
    from calib.reporting.style import DIRECTION_COLOURS

    ax.plot(steady_V, steady_force, color="0.6", lw=1, label="steady sliding")
    ax.plot(
        run["up_V"], run["up_max_force"], "o", ms=3, color=DIRECTION_COLOURS["up"], label="ramp up"
    )
    ax.plot(
        run["down_V"],
        run["down_max_force"],
        "s",
        mfc="none",
        ms=3,
        color=DIRECTION_COLOURS["down"],
        label="ramp down",
    )


def _figures(results: dict, settings: PaperSettings) -> dict[str, bytes]:
    from matplotlib.figure import Figure

    from calib.reporting.figures import to_png
    from calib.reporting.style import DIRECTION_COLOURS, MODEL_COLOURS, OKABE_ITO, report_style

    um = 1e6
    dpi = settings.dpi
    figs: dict[str, bytes] = {}
    with report_style():
        # Fig. 3
        runs = results["traces"]["runs"]
        n = len(settings.traces.drive_fractions)
        fig = Figure(figsize=(3.4 * n, 4.6), layout="constrained")
        axes = fig.subplots(2, n, squeeze=False)
        for row, m in enumerate(("I", "II")):
            for col, run in enumerate(runs[m]):
                ax = axes[row, col]
                ax.plot(run["t"], run["F"] * 1e3, color=MODEL_COLOURS[m], lw=1.0)
                ax.set_title(
                    f"model {m}: V = {run['V'] * um:.3g} um/s ({run['fraction']:.0%} of V_c)",
                    fontsize=9,
                )
                ax.set_xlabel("t [s]")
                ax.set_ylabel("spring force [mN]")
        fig.suptitle(f"Fig. 3: force traces at k = {results['traces']['stiffness'] / 1e3:g} kN/m")
        figs["fig3_traces"] = to_png(fig, dpi=dpi)

        # Fig. 4
        fig = Figure(figsize=(8.0, 3.6), layout="constrained")
        axes = fig.subplots(1, 2, sharey=True)
        for ax, m in zip(axes, ("I", "II"), strict=True):
            ph = results["phase_diagram"][m]
            ax.plot(
                ph["closed_form_k"],
                ph["closed_form_V_H"] * um,
                color="0.4",
                lw=1.2,
                label="V_H, closed form (17)/(25)",
            )
            ax.plot(
                ph["k"],
                ph["Vc_up"] * um,
                "o",
                mfc="none",
                color=DIRECTION_COLOURS["up"],
                label="V_c(up), return map",
            )
            ax.plot(
                ph["k"],
                ph["Vc_down"] * um,
                "x",
                ms=4,
                color=DIRECTION_COLOURS["down"],
                label="V_c(down)",
            )
            ax.plot(ph["ramp_k"], ph["ramp_up"] * um, "^", color=MODEL_COLOURS[m], label="ramp, up")
            ax.plot(
                ph["ramp_k"],
                ph["ramp_down"] * um,
                "v",
                color=OKABE_ITO["orange"],
                label="ramp, down",
            )
            ax.set_xscale("log")
            ax.set_xlabel("k [N/m]")
            ax.set_title(f"model {m}")
            ax.text(
                0.05,
                0.08,
                "steady sliding above,\nstick slip below",
                transform=ax.transAxes,
                fontsize=8,
                color="0.3",
            )
        axes[0].set_ylabel("V [um/s]")
        axes[1].legend(fontsize=7, loc="upper right")
        fig.suptitle("Fig. 4: dynamical phase diagrams")
        figs["fig4_phase_diagrams"] = to_png(fig, dpi=dpi)

        # Fig. 5: the settled diagram at the longest dwell, and the apparent loop width
        b1 = results["bifurcation_I"]
        runs = sorted(b1["runs"], key=lambda r: r["dwell"])
        longest = runs[-1]
        fig = Figure(figsize=(8.4, 3.6), layout="constrained")
        ax, ax_w = fig.subplots(1, 2, width_ratios=(1.6, 1.0))
        _plot_ramps(ax, b1["steady_V"], b1["steady_force"], longest)
        ax.axvline(b1["nd_V_H"], color="black", lw=0.8, ls=":")
        ax.set_xlabel("V~")
        ax.set_ylabel("max spring force F~")
        ax.set_title(f"dwell {longest['dwell']:g} (dotted: V_H)", fontsize=9)
        ax.legend(fontsize=7)
        dwells = np.array([r["dwell"] for r in runs])
        widths = np.array([r["apparent_width"] for r in runs])
        ax_w.plot(dwells, np.maximum(widths, 0.5 * b1["dv"]), "o-", color=MODEL_COLOURS["I"])
        ax_w.axhline(b1["dv"], color="0.5", lw=0.8, ls="--", label="grid step dV~")
        ax_w.set_xscale("log")
        ax_w.set_yscale("log")
        ax_w.set_xlabel("dwell t~")
        ax_w.set_ylabel("V~_c(up) - V~_c(down)")
        ax_w.set_title("apparent hysteresis", fontsize=9)
        ax_w.legend(fontsize=7)
        fig.suptitle(f"Fig. 5: model I at k = {b1['stiffness'] / 1e3:g} kN/m")
        figs["fig5_bifurcation_I"] = to_png(fig, dpi=dpi)

        # Fig. 6
        b2 = results["bifurcation_II"]
        fig = Figure(figsize=(4.0 * len(b2), 3.8), layout="constrained")
        axes = fig.subplots(1, len(b2), squeeze=False)[0]
        for ax, b in zip(axes, b2, strict=True):
            _plot_ramps(ax, b["steady_V"], b["steady_force"], b)
            if len(b["unstable_V"]):
                ax.plot(
                    b["unstable_V"],
                    b["unstable_peak_force"],
                    "d-",
                    ms=4,
                    color=MODEL_COLOURS["II"],
                    label="unstable cycle",
                )
            ax.axvline(b["nd_V_H"], color="black", lw=0.8, ls=":")
            ax.axvline(b["nd_Vc_up"], color="black", lw=0.8, ls="--")
            ax.set_title(
                f"k = {b['stiffness'] / 1e3:g} kN/m: loop {b['loop_width_relative']:.1%} of V_H",
                fontsize=9,
            )
            ax.set_xlabel("V~")
        axes[0].set_ylabel("max spring force F~")
        axes[0].legend(fontsize=7)
        fig.suptitle("Fig. 6: model II (dotted: V_H; dashed: V_c(up))")
        figs["fig6_bifurcation_II"] = to_png(fig, dpi=dpi)

        # Fig. 7
        pr = results["phase_portrait"]
        fig = Figure(figsize=(6.4, 4.4), layout="constrained")
        ax = fig.subplots()
        colours = [
            OKABE_ITO[c] for c in ("blue", "vermillion", "bluish_green", "orange", "reddish_purple")
        ]
        for i, c in enumerate(pr["cycles"]):
            col = colours[i % len(colours)]
            if c["stable"] is not None:
                ax.plot(
                    c["stable"].theta,
                    c["stable"].f,
                    color=col,
                    lw=1.0,
                    label=f"V~ = {c['V']:.4g}: stick slip",
                )
            if c["unstable"] is not None:
                ax.plot(
                    c["unstable"].theta,
                    c["unstable"].f,
                    color=col,
                    lw=1.4,
                    ls="--",
                    label="unstable cycle",
                )
            ax.plot(*c["fixed_point"], "o", color=col, ms=3)
        ax.set_xlabel("theta~")
        ax.set_ylabel("spring force F~")
        ax.set_title(f"Fig. 7: model II at k = {pr['stiffness'] / 1e3:g} kN/m (dots: fixed points)")
        ax.legend(fontsize=7)
        figs["fig7_phase_portrait"] = to_png(fig, dpi=dpi)

        # hysteresis width
        h = results["hysteresis"]
        fig = Figure(figsize=(8.0, 3.4), layout="constrained")
        ax1, ax2 = fig.subplots(1, 2)
        ax1.plot(h["k"], h["width"] * um, "o-", ms=3, color=MODEL_COLOURS["II"])
        ax1.set_xscale("log")
        ax1.set_yscale("log")
        ax1.set_xlabel("k [N/m]")
        ax1.set_ylabel("V_c(up) - V_H [um/s]")
        ax1.set_title("absolute width")
        ax2.plot(h["k"], 100 * h["relative_width"], "o-", ms=3, color=MODEL_COLOURS["II"])
        ax2.set_xscale("log")
        ax2.set_xlabel("k [N/m]")
        ax2.set_ylabel("(V_c(up) - V_H)/V_H [%]")
        ax2.set_title("relative width")
        fig.suptitle("Model II hysteresis loop across stiffness")
        figs["hysteresis_width"] = to_png(fig, dpi=dpi)
    return figs


# ----------------------------------------------------------------------------------------
# outputs


def _numbers(results: dict, settings: PaperSettings) -> dict:
    """The JSON summary: the claims table, curves of the figures (SI unless nd_)."""
    from dataclasses import asdict

    def cycle(c):
        return (
            None if c is None else {k: v for k, v in asdict(c).items() if k not in ("f", "theta")}
        )

    ph = {
        m: {k: v for k, v in d.items() if not k.startswith("closed_form")}
        for m, d in results["phase_diagram"].items()
    }
    return {
        "source": "Batista & Carlson, Phys. Rev. E 58, 4985 (1998); calib's simulation, no fitting",
        "pipeline": str(settings.path) if settings.path else None,
        "parameters": asdict(settings.params),
        "units": "SI (m/s, N/m, s, N) unless the key starts with nd_ (dimensionless, eqs. 6, 18)",
        "claims": results["claims"],
        "reference": results["reference"],
        "k_max": results["k_max"],
        "phase_diagram": ph,
        "bifurcation_I": {
            **{k: v for k, v in results["bifurcation_I"].items() if k != "runs"},
            "runs": [
                {k: r[k] for k in ("dwell", "up_transition", "down_transition", "apparent_width")}
                for r in results["bifurcation_I"]["runs"]
            ],
        },
        "bifurcation_II": [
            {k: v for k, v in b.items() if k not in ("steady_V", "steady_force")}
            for b in results["bifurcation_II"]
        ],
        "phase_portrait": [
            {
                "nd_V": c["V"],
                "position": c["position"],
                "fixed_point": c["fixed_point"],
                "unstable": cycle(c["unstable"]),
                "stable": cycle(c["stable"]),
            }
            for c in results["phase_portrait"]["cycles"]
        ],
        "hysteresis": results["hysteresis"],
        "settings": {
            k: asdict(getattr(settings, k))
            for k in (
                "traces",
                "phase_diagram",
                "bifurcation_I",
                "bifurcation_II",
                "phase_portrait",
                "hysteresis",
            )
        },
    }


def _fmt(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.5g}" if math.isfinite(x) else "-"
    return str(x)


def _hysteresis_text(h: dict) -> str:
    spot = ", ".join(f"{v:.2%} at {float(k):g} N/m" for k, v in h["relative_width_at"].items())
    verdict = "holds" if h["widens_as_k_to_0"] else "does not hold"
    return (
        f"The paper expects the model II loop to widen as k -> 0. From calib's numbers this "
        f"{verdict}: the relative width (V_c(up) - V_H)/V_H peaks at "
        f"{h['peak_relative_width']:.2%} near k = {h['peak_k']:.3g} N/m and falls on both sides "
        f"({spot}); it is {h['relative_width_at_smallest_k']:.3%} at {h['smallest_k']:.3g} N/m and "
        f"{h['relative_width_at_largest_k']:.3%} at {h['largest_k']:.3g} N/m. The absolute width "
        f"V_c(up) - V_H peaks at {h['peak_width'] * 1e6:.3g} um/s near k = "
        f"{h['peak_width_k']:.3g} N/m and is {h['width_at_smallest_k'] * 1e6:.3g} um/s at "
        f"{h['smallest_k']:.3g} N/m. V_c(up) by the return map to {h['nd_tolerance']:g} in V~ "
        f"({h['tolerance'] * 1e6:.2g} um/s at 1 um/s scale); stiffnesses stop at 97 % of k_max "
        "because the fast method is unreliable closer to k_max (V~_H < 2e-3)."
    )


_HTML = """\
<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy"
 content="default-src 'none'; img-src data:; style-src 'unsafe-inline'">
<meta name="generator" content="calib {{ version }}">
<title>Batista &amp; Carlson (1998) reproduced by calib</title>
<style>
 body { font-family: system-ui, sans-serif; max-width: 72rem; margin: 0 auto; padding: 1.5rem;
        line-height: 1.45; }
 table { border-collapse: collapse; font-size: 0.88rem; }
 th, td { border-bottom: 1px solid #d0d0d0; padding: 0.2rem 0.5rem; text-align: left;
          vertical-align: top; }
 th { background: #f4f6f8; } .no { color: #D55E00; font-weight: 600; } .yes { color: #009E73; }
 figure { margin: 1rem 0 1.5rem; } img { max-width: 100%; border: 1px solid #d0d0d0; }
 figcaption { color: #555; font-size: 0.88rem; }
</style>
</head>
<body>
<h1>Batista &amp; Carlson, Phys. Rev. E 58, 4985 (1998), reproduced</h1>
<p>calib's simulation with the paper's parameters: tau = {{ p.tau }} s, 1/alpha = {{ p.melt }} um,
sigma = {{ p.load }} N, beta = {{ p.beta }} N s/m,
theta in [{{ p.theta_m }}, {{ p.theta_M }}]. No fitting.</p>
<h2>The paper's numbers beside calib's</h2>
<table>
<tr><th>quantity</th><th>paper</th><th>calib</th><th>unit</th><th>agrees</th><th>note</th></tr>
{% for c in claims %}
<tr><td>{{ c.quantity }}</td><td>{{ fmt(c.paper) }}</td><td>{{ fmt(c.calib) }}</td>
<td>{{ c.unit }}</td>
<td class="{{ 'yes' if c.agrees else 'no' }}">{{ fmt(c.agrees) }}</td><td>{{ c.note }}</td></tr>
{% endfor %}
</table>
<h2>Hysteresis width of model II</h2>
<p>{{ hysteresis }}</p>
{% for f in figures %}
<figure><img alt="{{ f.name }}" src="data:image/png;base64,{{ f.data }}">
<figcaption>{{ f.caption }}</figcaption></figure>
{% endfor %}
<footer><p>Generated by calib {{ version }} from {{ pipeline }}.</p></footer>
</body>
</html>
"""

_CAPTIONS = {
    "fig3_traces": "Fig. 3: spring force traces of both models from a frozen film at rest, at two "
    "drive velocities below V_c(up).",
    "fig4_phase_diagrams": "Fig. 4: closed-form Hopf point against the numerical boundaries "
    "(return map, up; Hopf point, down) and the paper's ramp protocol (dV~ = 0.001, dwell 400).",
    "fig5_bifurcation_I": "Fig. 5: model I, maximum spring force of the settled solution going up "
    "and down at the longest dwell (left), and the apparent hysteresis, V_c(up) - V_c(down) on the "
    "ramp grid, against the dwell (right): it shrinks to one grid step as the dwell grows, a "
    "finite-time transient (points at half a step: no width on the grid).",
    "fig6_bifurcation_II": "Fig. 6: model II hysteresis loops with the unstable cycle "
    "(Poincare map) between V_H and V_c(up).",
    "fig7_phase_portrait": "Fig. 7: stable stick-slip cycles (solid) and unstable cycles "
    "(dashed) at a few V between V_H and V_c(up); dots mark the fixed points.",
    "hysteresis_width": "Width of model II's hysteresis loop, V_c(up) - V_H, "
    "from ~10 N/m to 97 % of k_max.",
}


def write_outputs(results: dict, settings: PaperSettings) -> list[Path]:
    """numbers.json, figures/*.png, report.html and report.md in ``settings.out_dir``."""
    import base64

    import jinja2

    from calib import __version__
    from calib.atomic import atomic_write_bytes, atomic_write_text, write_json_atomic

    out = Path(settings.out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    written = []
    figs = _figures(results, settings)
    for name, png in figs.items():
        written.append(atomic_write_bytes(out / "figures" / f"{name}.png", png))
    written.append(write_json_atomic(out / "numbers.json", _numbers(results, settings)))
    P = settings.params
    p = {
        "tau": _fmt(P.tau),
        "melt": _fmt(1e6 / P.alpha),
        "load": _fmt(P.load),
        "beta": _fmt(P.beta),
        "theta_m": _fmt(P.theta_m),
        "theta_M": _fmt(P.theta_M),
    }
    hyst = _hysteresis_text(results["hysteresis"])
    pipeline = str(settings.path) if settings.path else "calib.paper"
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    html = env.from_string(_HTML).render(
        version=__version__,
        p=p,
        claims=results["claims"],
        fmt=_fmt,
        hysteresis=hyst,
        figures=[
            {"name": n, "data": base64.b64encode(b).decode("ascii"), "caption": _CAPTIONS[n]}
            for n, b in figs.items()
        ],
        pipeline=pipeline,
    )
    written.append(atomic_write_text(out / "report.html", html))
    lines = [
        "# Batista & Carlson, Phys. Rev. E 58, 4985 (1998), reproduced by calib",
        "",
        f"Paper parameters: tau = {p['tau']} s, 1/alpha = {p['melt']} um, sigma = {p['load']} N, "
        f"beta = {p['beta']} N s/m, theta in [{p['theta_m']}, {p['theta_M']}]. No fitting.",
        "",
        "| quantity | paper | calib | unit | agrees | note |",
        "|---|---|---|---|---|---|",
    ]
    for c in results["claims"]:
        cells = [
            c["quantity"],
            _fmt(c["paper"]),
            _fmt(c["calib"]),
            c["unit"],
            _fmt(c["agrees"]),
            c["note"],
        ]
        lines.append("| " + " | ".join(str(x).replace("|", "\\|") for x in cells) + " |")
    lines += ["", "## Hysteresis width of model II", "", hyst, ""]
    for name in figs:
        lines += [f"![{_CAPTIONS[name]}](figures/{name}.png)", ""]
    lines.append(f"Generated by calib {__version__} from {pipeline}.")
    written.append(atomic_write_text(out / "report.md", "\n".join(lines) + "\n"))
    return written


def run_paper(settings: PaperSettings, *, progress=None) -> list[Path]:
    """Compute and write the paper reproduction; returns the files written."""
    return write_outputs(compute(settings, progress=progress), settings)


def quick_settings(settings: PaperSettings) -> PaperSettings:
    """A reduced-grid copy of ``settings`` (fewer stiffnesses, dwells, cycles), for tests."""
    return replace(
        settings,
        traces=replace(settings.traces, duration={"I": 600.0, "II": 120.0}),
        phase_diagram=replace(settings.phase_diagram, count=5, ramp_stiffnesses=(3.5e3,)),
        bifurcation_I=replace(
            settings.bifurcation_I, dwells=(10.0, 400.0), v_range=(0.278, 0.29), dv=1e-3
        ),
        bifurcation_II=replace(settings.bifurcation_II, unstable_cycles=2),
        phase_portrait=replace(settings.phase_portrait, positions=(0.5,)),
        hysteresis=replace(settings.hysteresis, count=8, tolerance=1e-6),
    )
