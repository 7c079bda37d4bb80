"""The fit of a measured friction record: calib fit data/velstep4_BRAVA_expb819_basalt.txt
--model aging,slip --free k, against its 60 s target, and the forward model's cost.

Two figures, each measured in this run:

* the whole fit (:func:`calib.fitting.fit` with ``FitSettings(models=("aging", "slip"),
  free=("k",))``: least squares of each law, the step, the noise model, posteriors and
  evidence) against the target of 60 s, with the time of each stage from the job's
  progress log (:class:`benchmarks.common.StageClock`) in the note. ``--quick`` fits the
  aging law alone with a short posterior (16 walkers, step cap 300): its time is for
  the stages, not the answer, and is not the target's job (no verdict then);
* the forward model of one parameter set of the aging law over the window the
  posterior fits (the record's samples and its load-point drive): calib's compiled
  :class:`calib.simulation.rate_state.ForwardModel` (a batch of sets, what a likelihood
  calls) against scipy's ``solve_ivp`` Radau on an independent right-hand side in
  (ln v, ln theta) for the quasi-static spring-slider, at the same tolerances
  (rtol 1e-9, atol 1e-12), segment by segment of the drive. The parameter sets are
  around the least-squares estimate of the fit above; the largest difference in mu
  between the two and the data's noise are in the note.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from benchmarks.common import FIT_STAGES, Ratio, StageClock, load_note

ROOT = Path(__file__).resolve().parent.parent
RECORD = ROOT / "data" / "velstep4_BRAVA_expb819_basalt.txt"
TARGET = 60.0
RTOL, ATOL = 1e-9, 1e-12


def _fit(quick: bool):
    from calib.fitting import FitSettings, fit

    if quick:
        settings = FitSettings(models=("aging",), free=("k",), walkers=16, max_steps=300)
    else:
        settings = FitSettings(models=("aging", "slip"), free=("k",))
    load = load_note()
    with StageClock(FIT_STAGES, first="loading, observables") as clock:
        result = fit([RECORD], settings)
    what = (
        "quick: aging law only, 16 walkers, step cap 300 -- not the target's job"
        if quick
        else "models aging and slip, k free, posterior and evidence"
    )
    evidence = ", ".join(
        f"{key}: ln Z = {m.log_evidence:.2f} ({m.evidence.method}"
        f"{'' if m.converged else ', NOT converged'})"
        for key, m in result.models.items()
    )
    ratio = Ratio(
        name="calib fit data/velstep4_BRAVA_expb819_basalt.txt --model aging,slip --free k",
        baseline=f"target {TARGET:g} s",
        baseline_seconds=TARGET,
        candidate=f"measured ({what})",
        candidate_seconds=clock.total,
        target=None if quick else 1.0,
        note=f"where the time goes: {clock.breakdown()}\n      {evidence}; {load} at the start",
    )
    return ratio, result


def _posterior_window():
    """The window the posterior fits (the whole record when it has several steps)."""
    from calib.io import load_experiment
    from calib.observables.friction_record import record_windows

    (record,) = load_experiment([RECORD]).friction_records
    windows = record_windows(record)
    return record_windows(record, joint=True)[0] if len(windows) > 1 else windows[0]


def radau_aging(params, drive, t, v_init):
    """mu at ``t`` of the quasi-static spring-slider with the aging law, by scipy Radau on
    (ln v, ln theta), steady sliding at ``v_init`` before t = 0.

    mu = mu0 + a ln(v/v0) + b ln(v0 theta/Dc), d theta/dt = 1 - v theta/Dc, and the
    spring: d mu/dt = k (V_lp - v), so d ln v/dt = (k (V_lp - v) - b d ln theta/dt)/a.
    """
    mu0, a, b, dc, k, v0 = (params[n] for n in ("mu0", "a", "b", "Dc", "k", "v0"))

    def rhs(_, y, vlp):
        v, theta = math.exp(y[0]), math.exp(y[1])
        dlnth = 1.0 / theta - v / dc
        return [(k * (vlp - v) - b * dlnth) / a, dlnth]

    y = np.array([math.log(v_init), math.log(dc / v_init)])
    lnv, lnth = np.empty(t.size), np.empty(t.size)
    edges = np.concatenate(([0.0], np.cumsum(drive.durations)))
    for i, vlp in enumerate(drive.velocities):
        last = i == len(drive.velocities) - 1
        sel = np.nonzero((t >= edges[i]) & ((t < edges[i + 1]) | last))[0]
        sol = solve_ivp(
            rhs,
            (edges[i], edges[i + 1]),
            y,
            method="Radau",
            args=(vlp,),
            t_eval=t[sel],
            rtol=RTOL,
            atol=ATOL,
            dense_output=True,
        )
        if not sol.success:
            raise RuntimeError(f"Radau failed: {sol.message}")
        lnv[sel], lnth[sel] = sol.y
        y = sol.sol(edges[i + 1])
    return mu0 + a * (lnv - math.log(v0)) + b * (lnth + math.log(v0 / dc))


def _forward_ratio(quick: bool, estimate) -> Ratio:
    from calib.simulation.rate_state import ForwardModel

    window = _posterior_window()
    best = {name: float(p.value) for name, p in estimate.parameters.items()}
    best = {n: best[n] for n in ("mu0", "a", "b", "Dc", "k")} | {"v0": window.v_init}
    model = ForwardModel("aging", window.drive, window.t, rtol=RTOL, atol=ATOL)
    n_sets = 32
    rng = np.random.default_rng(3)
    sets = {n: np.full(n_sets, v) for n, v in best.items()}
    for n in ("a", "b", "Dc", "k"):  # 1 % spread, as a posterior's walkers
        sets[n] = best[n] * np.exp(0.01 * rng.standard_normal(n_sets))
    model.run(sets, v_init=window.v_init)  # compile / load the kernel
    rounds = 2 if quick else 3
    t_calib = math.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        batch = model.run(sets, v_init=window.v_init)
        t_calib = min(t_calib, (time.perf_counter() - t0) / n_sets)
    n_scipy = 2 if quick else 6
    worst, t_scipy = 0.0, math.inf
    for i in range(n_scipy):
        p = {n: float(v[i]) for n, v in sets.items()}
        t0 = time.perf_counter()
        mu = radau_aging(p, window.drive, window.t, window.v_init)
        t_scipy = min(t_scipy, time.perf_counter() - t0)
        worst = max(worst, float(np.max(np.abs(batch.spring[i] - mu))))
    at_best = model.run({n: np.array([v]) for n, v in best.items()}, v_init=window.v_init)
    rms = float(np.sqrt(np.mean((window.mu - at_best.spring[0]) ** 2)))
    return Ratio(
        name=f"aging-law forward model of one parameter set over {window.window!r} "
        f"({window.n} samples, {len(window.drive.durations)} drive segments)",
        baseline=f"scipy solve_ivp Radau, (ln v, ln theta), rtol {RTOL:g} atol {ATOL:g}",
        baseline_seconds=t_scipy,
        candidate=f"calib ForwardModel.run, per set in a batch of {n_sets}",
        candidate_seconds=t_calib,
        note=f"max |mu calib - mu Radau| over {n_scipy} sets: {worst:.2e} (rms residual of "
        f"the least-squares fit {rms:.2e}); calib {int(batch.steps.mean())} steps per set; "
        f"{load_note()}",
    )


def run(quick: bool = False) -> list[Ratio]:
    ratio, result = _fit(quick)
    estimate = result.estimates["aging"]["simulation"]
    return [ratio, _forward_ratio(quick, estimate)]
