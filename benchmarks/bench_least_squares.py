"""Least squares of friction records: one 1,000-row velocity step per law against scipy's
``least_squares`` over ``solve_ivp`` (LSODA), and the 4-step, 4,600-row record with the
aging and slip laws, stage by stage.

Three figures, each measured in this run:

* per law (aging, slip): calib's least squares on one velocity step of 1,000 rows
  (:func:`calib.estimators.fit_least_squares`, the job's step fit: starts, local fit,
  checks, profile intervals), its median over repeats, against the target of 0.3 s;
* the aging law's local fit alone, from one start, against scipy's ``least_squares``
  (trust-region reflective, 2-point differences) over an independent ``solve_ivp``
  LSODA model of the quasi-static spring-slider (rtol 1e-9, atol 1e-12, in (ln v,
  ln theta)), from the same start: both must reach the same optimum (the note gives
  the largest relative difference of the parameters and of the sums of squares);
  target 30x;
* the whole least-squares part of ``calib fit`` on a 4-step, 4,600-row synthetic
  record (aging law, white noise 2e-4; the models aging and slip, no posterior), with
  the time of each stage from the job's progress log.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from benchmarks.common import FIT_STAGES, Ratio, StageClock, load_note

TRUTH = {"mu0": 0.6, "a": 0.010, "b": 0.013, "Dc": 8e-6}
K = 2e4  # 1/m
STEP_TARGET = 0.3
RATIO_TARGET = 30.0


def _record(path: Path, drive, dt: float, seed: int) -> Path:
    """A synthetic aging-law record (calib's engine, rtol 1e-11) with white noise."""
    from calib.io.writers import write_friction_record
    from calib.simulation.protocols import DriveHistory
    from calib.simulation.rate_state import simulate

    history = DriveHistory(tuple(d for _, d in drive), tuple(v for v, _ in drive))
    t = np.arange(0.0, history.total_time + 1e-9, dt)
    tr = simulate("aging", TRUTH | {"k": K, "v0": 1e-6}, history, t, v_init=drive[0][0], rtol=1e-11)
    mu = tr.mu + np.random.default_rng(seed).normal(0.0, 2e-4, t.size)
    header = {
        "kind": "friction_record",
        "source": "synthetic (benchmark)",
        "k": f"{K * 1e-6:.12g} 1/um",
    }
    write_friction_record(path, t, tr.load_point, mu, header=header)
    return path


def _step_problem(path: Path, key: str):
    from calib.fitting import header_values
    from calib.io import load_experiment
    from calib.laws import get_law
    from calib.observables.friction_record import record_windows
    from calib.problem import Problem

    experiment = load_experiment([path])
    (window,) = record_windows(experiment.friction_records[0])
    law = get_law(key)
    return Problem(law, (window,), header_values(law, experiment, [])), window


def lsoda_aging(x, window, k):
    """The spring force of the aging spring-slider at the window's samples by LSODA, for
    x = (mu0, log10 a, log10 b, log10 Dc); steady sliding at v_init before t = 0."""
    mu0, a, b, dc = x[0], 10 ** x[1], 10 ** x[2], 10 ** x[3]
    v0 = window.v_init

    def rhs(_, y, vlp):
        v, theta = math.exp(y[0]), math.exp(y[1])
        g = 1.0 / theta - v / dc
        return [(k * (vlp - v) - b * g) / a, g]

    t = window.t
    y = np.array([math.log(v0), math.log(dc / v0)])
    lnv, lnth = np.empty(t.size), np.empty(t.size)
    edges = np.concatenate(([0.0], np.cumsum(window.drive.durations)))
    for i, vlp in enumerate(window.drive.velocities):
        last = i == len(window.drive.velocities) - 1
        sel = np.nonzero((t >= edges[i]) & ((t < edges[i + 1]) | last))[0]
        sol = solve_ivp(
            rhs, (edges[i], edges[i + 1]), y, method="LSODA", args=(vlp,), rtol=1e-9,
            atol=1e-12, dense_output=True,
        )  # fmt: skip
        if not sol.success:
            return np.full(t.size, np.nan)
        lnv[sel], lnth[sel] = sol.sol(t[sel])
        y = sol.sol(edges[i + 1])
    return mu0 + a * (lnv - math.log(v0)) + b * (lnth + math.log(v0 / dc))


def _step_fits(path: Path, quick: bool) -> list[Ratio]:
    from calib.estimators import fit_least_squares

    out = []
    for key in ("aging", "slip"):
        problem, window = _step_problem(path, key)
        fit_least_squares(problem)  # compile / load the kernels
        times = []
        for _ in range(3 if quick else 7):
            t0 = time.perf_counter()
            fit = fit_least_squares(problem)
            times.append(time.perf_counter() - t0)
        med = statistics.median(times)
        est = ", ".join(f"{n} {fit[n].value:.4g}" for n in ("a", "b", "Dc"))
        out.append(
            Ratio(
                name=f"{key}: least squares on one velocity step ({window.n} rows), median "
                f"of {len(times)}",
                baseline=f"target {STEP_TARGET:g} s",
                baseline_seconds=STEP_TARGET,
                candidate="calib fit_least_squares (starts, local fit, checks, profiles)",
                candidate_seconds=med,
                target=1.0,
                note=f"{est}; chi2 {fit.chi2:.1f}; notes: {'; '.join(fit.notes) or 'none'}; "
                f"{load_note()}",
            )
        )
    return out


def _against_scipy(path: Path, quick: bool) -> Ratio:
    from calib.estimators import _LeastSquares, local_fit

    problem, window = _step_problem(path, "aging")
    ls = _LeastSquares(problem)
    k = problem.value_of("k")
    x0 = np.array([0.6, math.log10(0.02), math.log10(0.02), math.log10(3e-5)])
    # calib's local fit from x0 (compiled already by the step fits)
    t_calib = math.inf
    for _ in range(2 if quick else 5):
        t0 = time.perf_counter()
        res = local_fit(ls, x0, rel=True)
        t_calib = min(t_calib, time.perf_counter() - t0)
    x_calib = np.array([res.params[n].value for n in ls.names])

    def residual(x):
        r = window.mu - lsoda_aging(x, window, k)
        return np.where(np.isfinite(r), r, 1e3)

    t0 = time.perf_counter()
    ref = least_squares(residual, x0, method="trf", x_scale="jac")
    t_scipy = time.perf_counter() - t0
    diff = float(np.max(np.abs(10 ** x_calib[1:] / 10 ** ref.x[1:] - 1)))
    chi_calib, chi_scipy = float(res.chisqr), float(2 * ref.cost)
    same = diff < 1e-3 and abs(chi_calib / chi_scipy - 1) < 1e-6
    return Ratio(
        name=f"aging: one local least-squares fit of a velocity step ({window.n} rows) from "
        "the same start",
        baseline=f"scipy least_squares (trf, 2-point) over solve_ivp LSODA ({ref.nfev} "
        "evaluations)",
        baseline_seconds=t_scipy,
        candidate="calib local fit (Levenberg-Marquardt, exact Jacobian from the engine)",
        candidate_seconds=t_calib,
        target=RATIO_TARGET,
        note=f"same optimum: {same} (a, b, Dc differ by at most {diff:.1e} relative; sums of "
        f"squares {chi_calib:.6e} and {chi_scipy:.6e}); {load_note()}",
    )


def _record_fit(path: Path) -> Ratio:
    from calib.fitting import FitSettings, fit

    settings = FitSettings(models=("aging", "slip"), posterior=False)
    with StageClock(FIT_STAGES, first="loading, observables") as clock:
        result = fit([path], settings)
    aging = result.estimates["aging"]["simulation"]
    est = ", ".join(f"{n} {aging[n].value:.4g}" for n in ("a", "b", "Dc"))
    return Ratio(
        name="calib fit on the 4-step, 4,600-row record, models aging and slip, no posterior",
        baseline="the same job before exact derivatives: 49 s + 40 s (issue 21)",
        baseline_seconds=89.0,
        candidate="measured",
        candidate_seconds=clock.total,
        note=f"where the time goes: {clock.breakdown()}\n      aging on the whole record: {est}; "
        f"{load_note()}",
    )


def run(quick: bool = False) -> list[Ratio]:
    with tempfile.TemporaryDirectory() as tmp:
        # the step's window starts halfway through the first slide: 1,001 rows
        step = _record(Path(tmp) / "step.csv", [(1e-6, 40.0), (3e-6, 80.0)], 0.1, seed=1)
        record = _record(
            Path(tmp) / "four.csv",
            [(1e-6, 92.0), (3e-6, 92.0), (1e-6, 92.0), (1e-5, 92.0), (1e-6, 92.0)],
            0.1,
            seed=2,
        )
        out = _step_fits(step, quick)
        out.append(_against_scipy(step, quick))
        out.append(_record_fit(record))
    return out
