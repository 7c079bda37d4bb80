"""Phase points over the default prior box: time per (tau, alpha) against a 50 ms budget.

The box (issue 14): tau in {0.01, 0.1, 1, 10, 100} s and alpha in {1e4, ..., 1e8} 1/m,
the fit's default prior by decades, plus the paper's (tau, alpha) = (2 s, 1e6 1/m);
models I and II; stiffness k = 3 kN/m; once with load 80 mN and beta 5e4 N s/m (the
user's case) and once with the paper's 100 mN and 6e4 N s/m. Each point is
``phase_point(model, params, k)``, what ``calib phase`` computes, timed as the best of
a few calls after one warm-up call of the same point.

Figures, all measured in this run:

* per setting, the budget (50 ms per point, the issue's target) over the slowest
  point: >= 1 meets it. The note gives the median and worst per model, the slowest
  points with their return-map evaluations and integration steps, and checks each
  answer: without a Hopf point, ``stable_at_all_velocities`` and no V_c; with one,
  V_c(down) = V_H of eqs. (17)/(25) as printed and V_c(up) >= V_H.
* the slowest box point against the paper's own point (tau = 2 s, 1/alpha = 1 um,
  100 mN, 6e4 N s/m, k = 3.5 kN/m) timed the same way: a machine-independent ratio.
* the stiff step: relaxation to steady sliding at the box corner tau = 0.01 s,
  alpha = 1e4 1/m (tau~ = 6e-4), the kernel with the explicit pair only against the
  kernel as shipped (RODAS4 where the slip is stiff), with their step counts.
"""

from __future__ import annotations

import math

import numpy as np

from benchmarks.common import Ratio, best_time, load_note
from calib.analysis.phase import phase_point
from calib.analysis.transitions import critical_velocities
from calib.laws import PAPER_PARAMETERS, Dimensionless, get_law
from calib.simulation.integrate import Orbit

K = 3000.0  # N/m
K_PAPER = 3500.0  # N/m
TAUS = (0.01, 0.1, 1.0, 10.0, 100.0)  # s
ALPHAS = (1e4, 1e5, 1e6, 1e7, 1e8)  # 1/m
PAPER_POINT = (PAPER_PARAMETERS.tau, PAPER_PARAMETERS.alpha)
SETTINGS = {
    "load 80 mN, beta 5e4 N s/m": (0.08, 5e4),
    "paper's load 100 mN, beta 6e4 N s/m": (PAPER_PARAMETERS.load, PAPER_PARAMETERS.beta),
}
BUDGET = 0.050  # s per point and stiffness
MODELS = ("I", "II")


def box_points() -> list[tuple[float, float]]:
    """(tau [s], alpha [1/m]) of the box, then the paper's point."""
    return [(tau, alpha) for tau in TAUS for alpha in ALPHAS] + [PAPER_POINT]


def _check(model: str, params, point) -> str:
    """'' if the answer at one point is consistent with the closed forms, else why not."""
    law = get_law(model)
    nd = law.dimensionless(params, K)
    vh = law.hopf_velocity(nd.tau, nd.alpha)
    if not vh > 0:
        ok = point.stable_at_all_velocities and all(
            math.isnan(x) for x in (point.V_H, point.Vc_up, point.Vc_down)
        )
        return "" if ok and point.k_max <= K else "no Hopf point but not reported stable"
    if point.stable_at_all_velocities or not point.k_max > K:
        return "Hopf point but reported stable"
    # eqs. (17) and (25) as printed (theta_M = 1 here)
    p = params
    v_h = float(get_law(model).printed_hopf_velocity(p.tau, p.alpha, K, load=p.load, beta=p.beta))
    if point.Vc_down != point.V_H or not math.isclose(point.V_H, v_h, rel_tol=1e-9):
        return f"V_c(down) = {point.Vc_down:.6g}, V_H = {point.V_H:.6g}, eq. (17/25) {v_h:.6g}"
    if not point.Vc_up >= point.V_H:
        return f"V_c(up) = {point.Vc_up:.4g} < V_H = {point.V_H:.4g}"
    return ""


def _sweep(load: float, beta: float, repeat: int):
    """Per model: seconds per point, the points, and the problems found."""
    out = {}
    for model in MODELS:
        law = get_law(model)
        rows = []
        for tau, alpha in box_points():
            params = PAPER_PARAMETERS.replace(tau=tau, alpha=alpha, load=load, beta=beta)
            point = phase_point(model, params, K)  # warm-up (and the answer checked)
            seconds = best_time(lambda p=params, m=model: phase_point(m, p, K), repeat)
            cv = critical_velocities(law, law.dimensionless(params, K))  # untimed: counts
            rows.append((seconds, tau, alpha, point, cv, _check(model, params, point)))
        out[model] = rows
    return out


def _note(results) -> str:
    lines = []
    for model, rows in results.items():
        seconds = np.array([r[0] for r in rows])
        stable = [r for r in rows if r[3].stable_at_all_velocities]
        lines.append(
            f"model {model}: median {np.median(seconds) * 1e3:.2f} ms, worst "
            f"{seconds.max() * 1e3:.2f} ms over {len(rows)} points; {len(stable)} without a Hopf "
            f"point (stable at every V), answered in at most "
            f"{max((r[0] for r in stable), default=0.0) * 1e3:.3f} ms"
        )
        slowest = sorted(rows, key=lambda r: r[0], reverse=True)[:3]
        lines.append(
            "  slowest: "
            + "; ".join(
                f"tau = {r[1]:g} s, alpha = {r[2]:g}/m: {r[0] * 1e3:.1f} ms "
                f"({r[4].evaluations} return maps, {r[4].steps} steps)"
                for r in slowest
            )
        )
        bad = [r for r in rows if r[5]]
        lines.append(
            "  answers consistent with the closed forms at every point"
            if not bad
            else "  INCONSISTENT: "
            + "; ".join(f"tau = {r[1]:g} s, alpha = {r[2]:g}/m: {r[5]}" for r in bad)
        )
    return "\n      ".join(lines)


def _relaxation(allow_stiff: bool, duration: float) -> tuple[float, int, int]:
    """Seconds, steps and Rosenbrock steps of relaxing to steady sliding at tau~ = 6e-4."""
    law = get_law("II")
    params = PAPER_PARAMETERS.replace(tau=0.01, alpha=1e4, load=0.08, beta=5e4)
    nd: Dimensionless = law.dimensionless(params, K)
    V = 0.1 / (4.0 * nd.tau)  # a tenth of the velocity above which the block cannot stick
    result = None

    def go():
        nonlocal result
        orbit = Orbit(nd, 0.5, 0.5, stuck=False, rtol=1e-9, atol=1e-12, allow_stiff=allow_stiff)
        result = orbit.run(V, duration)

    seconds = best_time(go, 3)
    return seconds, result.steps, result.stiff_steps


def run(quick: bool) -> list[Ratio]:
    """Sweep the box in both settings, time the paper's point and the stiff relaxation."""
    repeat = 1 if quick else 3
    load_before = load_note()
    phase_point("II", PAPER_PARAMETERS, K_PAPER)  # compile / load the kernel
    paper_seconds = best_time(lambda: phase_point("II", PAPER_PARAMETERS, K_PAPER), 3)
    ratios = []
    worst_overall = (0.0, "")
    for name, (load, beta) in SETTINGS.items():
        results = _sweep(load, beta, repeat)
        rows = [(r, model) for model, rs in results.items() for r in rs]
        worst, model = max(rows, key=lambda x: x[0][0])
        where = f"model {model}, tau = {worst[1]:g} s, alpha = {worst[2]:g}/m"
        if worst[0] > worst_overall[0]:
            worst_overall = (worst[0], f"{where} ({name})")
        ratios.append(
            Ratio(
                name=f"prior box at k = 3 kN/m, {name}: budget / slowest point",
                baseline=f"budget {BUDGET * 1e3:g} ms per point",
                baseline_seconds=BUDGET,
                candidate=f"slowest of {len(rows)} phase points ({where}), best of {repeat}",
                candidate_seconds=worst[0],
                target=1.0,
                note=_note(results),
            )
        )
    ratios.append(
        Ratio(
            name="the paper's point / the slowest box point (both phase_point, this run)",
            baseline="paper's point: model II, tau = 2 s, 1/alpha = 1 um, k = 3.5 kN/m",
            baseline_seconds=paper_seconds,
            candidate=f"slowest box point: {worst_overall[1]}",
            candidate_seconds=worst_overall[0],
        )
    )
    duration = 3e2 if quick else 1e4
    _relaxation(False, 1.0)  # Orbit.run is its own compiled entry point: load it first
    dp_seconds, dp_steps, _ = _relaxation(False, duration)
    ros_seconds, ros_steps, ros_stiff = _relaxation(True, duration)
    ratios.append(
        Ratio(
            name=f"stiff relaxation to steady sliding (model II, tau~ = 6e-4, t~ = {duration:g})",
            baseline="Dormand-Prince only (allow_stiff=False)",
            baseline_seconds=dp_seconds,
            candidate="as shipped: RODAS4 where h |lambda| > 3",
            candidate_seconds=ros_seconds,
            note=(
                f"steps: {dp_steps} explicit vs {ros_steps} ({ros_stiff} of them RODAS4); "
                f"rtol 1e-9, atol 1e-12\n      {load_before} at the start, {load_note()} "
                "at the end"
            ),
        )
    )
    return ratios
