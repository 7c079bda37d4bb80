"""Dry rate-and-state forward model: calib's compiled engine vs scipy odeint on rsfmodel's
formulation, at the same accuracy, and the cost of one forward run.

Baseline: what a user of rsfmodel runs today -- ``scipy.integrate.odeint`` (LSODA) over
the sample times on rsfmodel's variables (mu, theta), v from the friction law, the
load-point velocity of the latest drive change at or before t (rsfmodel looks it up
with a boolean mask over the whole time grid; a bisection on the drive's edges is used
here, which only makes the baseline faster). One state variable, the aging law.

Workloads:
* one velocity step: rsfmodel's own test case (1 -> 10 um/s at t = 10 s, a = 0.005,
  b = 0.01, Dc = 10 um, k = 1e-3 1/um), 41 samples to 40 s;
* slide-hold-slide: 100 s at 10 um/s, a 10^4 s hold, 100 s at 10 um/s, 1000 samples
  (400 in each slide, 200 in the hold).

Accuracy: the largest error in mu over the samples against an independent reference
(scipy DOP853 at rtol 1e-13, segment by segment). For each odeint tolerance (rsfmodel's
own rtol = atol = 1e-12, and 1e-8), calib runs at the loosest of its tolerances whose
error is no larger than odeint's, and the ratio compares those times, measured in
alternating rounds in one run. The cost of one forward run is given for calib's
single call (``simulate``) and per parameter set in a batch (``ForwardModel.run``,
what a likelihood calls), with what 10^5 runs would take.
"""

from __future__ import annotations

import bisect
import math
import time

import numpy as np
from scipy.integrate import odeint, solve_ivp

from benchmarks.common import Ratio, best_time, load_note
from calib.simulation.protocols import DriveHistory
from calib.simulation.rate_state import ForwardModel, simulate

PARAMS = {"mu0": 0.6, "a": 0.005, "b": 0.01, "Dc": 1e-5, "k": 1e3, "v0": 1e-6}
TARGET = 20.0
ODEINT_TOLERANCES = (1e-12, 1e-8)
CALIB_TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13)


def workloads(quick: bool):
    step = DriveHistory((10.0, 30.0), (1e-6, 1e-5))
    hold = 1e3 if quick else 1e4
    shs = DriveHistory((100.0, hold, 100.0), (1e-5, 0.0, 1e-5))
    t_shs = np.unique(
        np.concatenate(
            (
                np.linspace(0.0, 100.0, 400, endpoint=False),
                np.linspace(100.0, 100.0 + hold, 200, endpoint=False),
                np.linspace(100.0 + hold, 200.0 + hold, 400),
            )
        )
    )
    return {
        "one velocity step (41 samples)": (step, np.arange(41.0), 1e-6),
        f"slide-hold-slide, {hold:g} s hold ({t_shs.size} samples)": (shs, t_shs, 1e-5),
    }


# ----------------------------------------------------------------------------------------
# rsfmodel's formulation


def _rsf_rhs(w, t, edges, velocities):
    mu0, a, b, dc, k, v0 = (PARAMS[n] for n in ("mu0", "a", "b", "Dc", "k", "v0"))
    mu, th = w
    # rsfmodel's math.exp raises OverflowError on LSODA's trial steps of the 10^4 s hold;
    # clipping the exponent lets LSODA reject those steps instead
    v = v0 * math.exp(min((mu - mu0 - b * math.log(v0 * th / dc)) / a, 700.0))
    i = bisect.bisect_right(edges, t) - 1  # LSODA steps a little past the last sample
    vlp = velocities[min(max(i, 0), len(velocities) - 1)]
    return [k * (vlp - v), 1.0 - v * th / dc]


def odeint_run(drive, t, v_init, tol):
    edges = np.concatenate(([0.0], np.cumsum(drive.durations))).tolist()
    dc, v0 = PARAMS["Dc"], PARAMS["v0"]
    mu_init = PARAMS["mu0"] + (PARAMS["a"] - PARAMS["b"]) * math.log(v_init / v0)
    w = odeint(
        _rsf_rhs,
        [mu_init, dc / v_init],
        t,
        args=(edges, list(drive.velocities)),
        rtol=tol,
        atol=tol,
        mxstep=1_000_000,
    )
    return w[:, 0]


def reference(drive, t, v_init):
    """scipy DOP853 at rtol 1e-13 on (mu, theta), segment by segment."""
    edges = np.concatenate(([0.0], np.cumsum(drive.durations)))
    y = [PARAMS["mu0"] + (PARAMS["a"] - PARAMS["b"]) * math.log(v_init / 1e-6), 1e-5 / v_init]
    out = np.empty(t.size)
    for i, vlp in enumerate(drive.velocities):
        last = i == len(drive.velocities) - 1
        sel = np.nonzero((t >= edges[i]) & ((t < edges[i + 1]) | last))[0]
        sol = solve_ivp(
            lambda tt, w, vlp=vlp: _rsf_rhs(w, tt, [0.0], [vlp]),
            (edges[i], edges[i + 1]),
            y,
            method="DOP853",
            rtol=1e-13,
            atol=1e-16,
            dense_output=True,
        )
        out[sel] = sol.sol(t[sel])[0]
        y = sol.y[:, -1]
    return out


def calib_run(drive, t, v_init, rtol):
    return simulate("aging", PARAMS, drive, t, v_init=v_init, rtol=rtol).mu


def run(quick: bool) -> list[Ratio]:
    load_before = load_note()
    rounds = 2 if quick else 3
    out = []
    for name, (drive, t, v_init) in workloads(quick).items():
        ref = reference(drive, t, v_init)
        calib_run(drive, t, v_init, 1e-8)  # compile / load the kernel
        calib_err = {
            tol: float(np.max(np.abs(calib_run(drive, t, v_init, tol) - ref)))
            for tol in CALIB_TOLERANCES
        }
        for otol in ODEINT_TOLERANCES:
            o_err = float(np.max(np.abs(odeint_run(drive, t, v_init, otol) - ref)))
            matched = [tol for tol in CALIB_TOLERANCES if calib_err[tol] <= o_err]
            ctol = max(matched) if matched else min(CALIB_TOLERANCES)
            t_odeint = t_calib = math.inf
            args = (drive, t, v_init)
            for _ in range(rounds):
                t_odeint = min(t_odeint, best_time(lambda a=args, o=otol: odeint_run(*a, o), 2))
                t_calib = min(t_calib, best_time(lambda a=args, c=ctol: calib_run(*a, c), 5))
            # one forward run inside a likelihood: a batch of parameter sets
            model = ForwardModel("aging", drive, t, rtol=ctol)
            n_sets = 50 if quick else 200
            batch = {k: np.full(n_sets, v) for k, v in PARAMS.items()}
            batch["a"] = np.linspace(0.0049, 0.0051, n_sets)
            model.run(batch, v_init=v_init)
            t0 = time.perf_counter()
            res = model.run(batch, v_init=v_init)
            per_set = (time.perf_counter() - t0) / n_sets
            note = (
                f"max |mu - reference|: odeint (rtol = atol = {otol:g}) {o_err:.2e}, calib "
                f"(rtol {ctol:g}) {calib_err[ctol]:.2e}"
                + ("" if matched else " (no calib tolerance reached odeint's error)")
                + f"\n      one forward run: {t_calib * 1e3:.3g} ms (simulate), "
                f"{per_set * 1e6:.4g} us per set in a batch of {n_sets} "
                f"({int(res.steps.mean())} steps, {t_odeint / per_set:.1f}x odeint); "
                f"10^5 runs: {1e5 * per_set:.3g} s"
                + f"\n      {load_before} at the start, {load_note()} now"
            )
            out.append(
                Ratio(
                    name=f"{name}, odeint at rtol {otol:g}",
                    baseline=f"scipy odeint (LSODA), rsfmodel's formulation, rtol=atol={otol:g}",
                    baseline_seconds=t_odeint,
                    candidate=f"calib simulate('aging', ...), rtol {ctol:g}",
                    candidate_seconds=t_calib,
                    target=TARGET,
                    note=note,
                )
            )
    return out
