"""Phase diagram of model II: V_c(up), V_c(down) at 40 stiffnesses vs the paper's ramps at one.

Baseline: the paper's protocol at ONE stiffness (k = 3.5 kN/m, the paper's
parameters) -- ``ramp_critical_velocities(MODEL_II, nd, method="rk4")``: the up
ramp from V~_H/2 in steps dV~ = 0.001 with a dwell of 400 at fixed-step RK4
h~ = 5e-5, then the down ramp from V~_c(up) + 10 dV~. Candidate: calib's
return-map method ``critical_velocities(MODEL_II, nd)`` at 40 stiffnesses from
100 N/m to k_max (1 - 1e-3), geometrically spaced.

Accuracy: each candidate V~_c(up) against a converged reference computed in the
same run and not timed (``critical_velocity_up`` with tol = 1e-9, rtol = 1e-11),
and V~_c(down) against the closed-form V~_H (eq. 24).

The full run times the whole baseline once, with candidate sweeps before and
after it (their mean is used), so load on the machine affects both alike. With
``quick`` the baseline is extrapolated: single RK4 dwells (the per-dwell cost is
fixed: dwell/h steps) are timed interleaved with candidate sweeps, and scaled by
the number of dwells the full protocol needs, counted from the adaptive ramp
(which stops at the same transition grid points).
"""

from __future__ import annotations

import math
import time

import numpy as np

from benchmarks.common import Ratio, load_note
from calib.analysis.transitions import CriticalVelocities, critical_velocities, critical_velocity_up
from calib.laws import MODEL_II, PAPER_PARAMETERS, Dimensionless
from calib.simulation.protocols import PAPER_DV, ramp, ramp_critical_velocities, ramp_grid

K_PAPER = 3500.0  # N/m, the baseline's stiffness
N_STIFFNESSES = 40
K_LOW = 100.0  # N/m
TARGET = 300.0
ACCURACY = 1e-4  # in V~
REFERENCE = dict(tol=1e-9, rtol=1e-11)
QUICK_DWELLS = 5
FULL_SWEEPS = 3  # candidate sweeps before and after the baseline in the full run


def stiffnesses() -> np.ndarray:
    """The 40 stiffnesses (N/m): geometric from 100 N/m to k_max (1 - 1e-3)."""
    p = PAPER_PARAMETERS
    kmax = MODEL_II.k_max(p)
    return np.geomspace(K_LOW, kmax * (1.0 - 1e-3), N_STIFFNESSES)


def _nd(k: float) -> Dimensionless:
    return MODEL_II.dimensionless(PAPER_PARAMETERS, float(k))


def _sweep(nds: list[Dimensionless]) -> tuple[float, list[CriticalVelocities], np.ndarray]:
    """The candidate at every stiffness: total seconds, results, seconds per stiffness."""
    results, seconds = [], np.empty(len(nds))
    started = time.perf_counter()
    for i, nd in enumerate(nds):
        t0 = time.perf_counter()
        results.append(critical_velocities(MODEL_II, nd))
        seconds[i] = time.perf_counter() - t0
    return time.perf_counter() - started, results, seconds


def _dwell_count(nd: Dimensionless) -> tuple[int, float, float]:
    """Dwells the paper's protocol needs (up ramp + down ramp, each up to its transition),
    counted from the adaptive ramp, which gives the same transition grid points."""
    up, down = ramp_critical_velocities(MODEL_II, nd, method="adaptive")
    vh = MODEL_II.hopf_velocity(nd.tau, nd.alpha)
    up_grid = ramp_grid(0.5 * vh, 1.0 / (4.0 * nd.tau))
    down_grid = ramp_grid(up + 10 * PAPER_DV, PAPER_DV)
    n_up = int(np.argmin(np.abs(up_grid - up))) + 1
    n_down = int(np.argmin(np.abs(down_grid - down))) + 1
    return n_up + n_down, up, down


def _accuracy(ks, nds, results) -> tuple[float, float, float, list[str]]:
    """Max |error| of V~_c(up) and V~_c(down) and the reference V~_c(up) at K_PAPER."""
    err_up = np.empty(len(nds))
    refs = np.empty(len(nds))
    for i, (nd, cv) in enumerate(zip(nds, results, strict=True)):
        refs[i], _ = critical_velocity_up(MODEL_II, nd, **REFERENCE)
        err_up[i] = abs(cv.up - refs[i])
    vh = np.array([MODEL_II.hopf_velocity(nd.tau, nd.alpha) for nd in nds])
    err_down = np.abs(np.array([cv.down for cv in results]) - vh)
    worst = int(np.argmax(err_up))
    lines = [
        f"accuracy: max |V~c(up) - reference| = {err_up.max():.2e} (at k = {ks[worst]:.4g} N/m), "
        f"max |V~c(down) - V~_H| = {err_down.max():.2e}; "
        f"both < {ACCURACY:g}: {bool(err_up.max() < ACCURACY and err_down.max() < ACCURACY)}"
    ]
    below = [i for i in range(len(nds)) if not refs[i] > vh[i] or not results[i].up > vh[i]]
    if below:
        # model II is subcritical: V_c(up) > V_H always; a value below V_H is a miss
        lines.append(
            "warning: V~c(up) <= V~_H (impossible for model II) at k = "
            + ", ".join(
                f"{ks[i]:.4g} N/m (candidate {results[i].up:.4g}, reference {refs[i]:.4g}, "
                f"V~_H {vh[i]:.4g})"
                for i in below
            )
        )
    ref_paper = critical_velocity_up(MODEL_II, _nd(K_PAPER), **REFERENCE)[0]
    return float(err_up.max()), float(err_down.max()), ref_paper, lines


def _profile(ks, results, seconds) -> list[str]:
    """Where the candidate's time goes."""
    evals = np.array([cv.evaluations for cv in results])
    total = seconds.sum()
    order = np.argsort(seconds)[::-1][:3]
    small = ks < 1e3
    edge = ks > 0.5 * ks[-1]
    lines = [
        f"candidate profile: {evals.sum()} return-map evaluations in all "
        f"({total / evals.sum() * 1e6:.1f} us each on average); per stiffness "
        f"{seconds.min() * 1e3:.2f} .. {seconds.max() * 1e3:.2f} ms, "
        f"{evals.min()} .. {evals.max()} evaluations",
        f"  k < 1 kN/m: {seconds[small].mean() * 1e3:.2f} ms, {evals[small].mean():.0f} evaluations"
        f" per stiffness; k > k_max/2: {seconds[edge].mean() * 1e3:.2f} ms, "
        f"{evals[edge].mean():.0f} evaluations; slowest: "
        + ", ".join(
            f"{ks[i]:.4g} N/m {seconds[i] * 1e3:.1f} ms ({evals[i]} ev, {seconds[i] / total:.0%})"
            for i in order
        ),
    ]
    return lines


def run(quick: bool) -> list[Ratio]:
    """Time the baseline (or QUICK_DWELLS dwells of it) and the 40-stiffness sweep."""
    ks = stiffnesses()
    nds = [_nd(k) for k in ks]
    nd0 = _nd(K_PAPER)
    load_before = load_note()
    # warm up numba (and the caches) for both: one call each
    critical_velocities(MODEL_II, nd0)
    grid = ramp_grid(0.5 * MODEL_II.hopf_velocity(nd0.tau, nd0.alpha), 1.0 / (4.0 * nd0.tau))
    ramp(MODEL_II, nd0, grid[:1], method="rk4", dwell=1.0, start=(0.0, 1.0))

    n_dwells, up_adaptive, down_adaptive = _dwell_count(nd0)
    sweeps, first = [], None
    notes = []
    if quick:
        dwell_seconds = []
        for i in range(QUICK_DWELLS):
            seconds, results, per_k = _sweep(nds)
            sweeps.append(seconds)
            first = first or (results, per_k)
            t0 = time.perf_counter()
            # one dwell of the RK4 up ramp, exactly as ramp() runs it (cost is fixed per dwell)
            ramp(MODEL_II, nd0, grid[i : i + 1], method="rk4", start=(0.0, 1.0))
            dwell_seconds.append(time.perf_counter() - t0)
        baseline_seconds = float(np.mean(dwell_seconds)) * n_dwells
        baseline = (
            f"paper's RK4 ramps at k = 3.5 kN/m, EXTRAPOLATED: {QUICK_DWELLS} dwells timed "
            f"({np.mean(dwell_seconds):.3g} s each) x {n_dwells} dwells"
        )
        notes.append(
            f"{n_dwells} dwells counted from the adaptive ramp (V~c(up) = {up_adaptive:.3f}, "
            f"V~c(down) = {down_adaptive:.3f} on the dV~ = 0.001 grid); "
            f"candidate = mean of {len(sweeps)} sweeps interleaved with the dwells"
        )
    else:
        for _ in range(FULL_SWEEPS):
            seconds, results, per_k = _sweep(nds)
            sweeps.append(seconds)
            first = first or (results, per_k)
        t0 = time.perf_counter()
        up_rk4, down_rk4 = ramp_critical_velocities(MODEL_II, nd0, method="rk4")
        baseline_seconds = time.perf_counter() - t0
        for _ in range(FULL_SWEEPS):
            sweeps.append(_sweep(nds)[0])
        baseline = "paper's RK4 ramps at k = 3.5 kN/m (timed in full)"
        notes.append(
            f"baseline found V~c(up) = {up_rk4:.3f}, V~c(down) = {down_rk4:.3f} in "
            f"{n_dwells} dwells ({baseline_seconds / n_dwells:.3g} s each; the adaptive ramp "
            f"gives {up_adaptive:.3f}, {down_adaptive:.3f}); candidate = mean of "
            f"{len(sweeps)} sweeps, {FULL_SWEEPS} before and {FULL_SWEEPS} after the baseline"
        )
    candidate_seconds = float(np.mean(sweeps))
    results, per_k = first
    err_up, _, ref_paper, accuracy_lines = _accuracy(ks, nds, results)
    notes.extend(accuracy_lines)
    notes.append(
        f"at 3.5 kN/m the reference V~c(up) is {ref_paper:.6f}: the ramp's grid answer "
        f"{up_adaptive:.3f} is off by {abs(up_adaptive - ref_paper):.1e} (dV~ = 0.001 limits it)"
    )
    notes.extend(_profile(ks, results, per_k))
    notes.append(
        f"candidate sweeps {min(sweeps):.3g} .. {max(sweeps):.3g} s; "
        f"{load_before} at the start, {load_note()} at the end"
    )
    if not math.isfinite(err_up):
        notes.append("warning: a candidate or reference V~c(up) is NaN")
    return [
        Ratio(
            name=f"V_c(up), V_c(down) of model II at {N_STIFFNESSES} stiffnesses vs 1 by ramps",
            baseline=baseline,
            baseline_seconds=baseline_seconds,
            candidate=f"critical_velocities (return map) at {N_STIFFNESSES} stiffnesses",
            candidate_seconds=candidate_seconds,
            target=TARGET,
            note="\n      ".join(notes),
        )
    ]
