"""Integrator: simulated time per wall-clock second, calib's Orbit vs plain scipy solve_ivp.

Same model (overdamped model II, paper's parameters at k = 3.5 kN/m, drive
V~ = 0.2: stick slip from a frozen film at rest), same tolerances (rtol 1e-8,
atol 1e-11). Baseline: a plain ``scipy.integrate.solve_ivp`` implementation
written here -- stick and slip phases as separate ODEs (RK45), each ended by a
terminal event on v = f - theta (crossing down: stick; crossing up: slip) and
restarted there. Candidate: ``Orbit(nd, 0, 1, rtol=1e-8, atol=1e-11).run(0.2, T)``
(closed-form stick phases, Dormand-Prince slip phases, events located in the
kernel). The figure is the ratio of simulated time per wall-clock second; both
run in alternating rounds so load on the machine affects them alike. The stick
times of the first cycles are compared to show both solve the same problem.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from benchmarks.common import Ratio, load_note
from calib.laws import MODEL_II, PAPER_PARAMETERS
from calib.simulation import kernel as _k
from calib.simulation.integrate import Orbit

K = 3500.0  # N/m
V = 0.2  # dimensionless drive (< V~_H = 0.219: stick slip is the only attractor)
RTOL, ATOL = 1e-8, 1e-11
TARGET = 50.0
N_COMPARE = 10  # stick events compared
AGREEMENT = 1e-5


def _slip(t, y, V, tau, alpha):
    f, th = y
    v = max(f - th, 0.0)
    return [V - v, th * ((1.0 - th) / tau - alpha * th * v)]


def _stick(t, y, V, tau, alpha):
    th = y[1]
    return [V, th * (1.0 - th) / tau]


def _slip_speed(t, y, V, tau, alpha):
    return y[0] - y[1]


def _stick_event(t, y, V, tau, alpha):
    return _slip_speed(t, y, V, tau, alpha)


def _slip_event(t, y, V, tau, alpha):
    return _slip_speed(t, y, V, tau, alpha)


_stick_event.terminal, _stick_event.direction = True, -1.0
_slip_event.terminal, _slip_event.direction = True, 1.0


def scipy_stick_slip(tau: float, alpha: float, duration: float) -> np.ndarray:
    """Plain solve_ivp stick slip from rest (f = 0, theta = 1): the stick event times."""
    t, y, stuck = 0.0, np.array([0.0, 1.0]), True
    sticks = []
    while t < duration:
        rhs, event = (_stick, _slip_event) if stuck else (_slip, _stick_event)
        sol = solve_ivp(
            rhs,
            (t, duration),
            y,
            method="RK45",
            rtol=RTOL,
            atol=ATOL,
            events=event,
            args=(V, tau, alpha),
        )
        if sol.status != 1:  # reached the end (or failed)
            if sol.status < 0:
                raise RuntimeError(sol.message)
            break
        t = float(sol.t_events[0][0])
        th = float(sol.y_events[0][0][1])
        y = np.array([th, th])  # on the switching line f = theta
        if not stuck:
            sticks.append(t)
        stuck = not stuck
    return np.array(sticks)


def calib_stick_slip(nd, duration: float) -> np.ndarray:
    """calib's Orbit from rest: the stick event times."""
    res = Orbit(nd, 0.0, 1.0, rtol=RTOL, atol=ATOL).run(V, duration)
    return res.events.t[res.events.kind == _k.STICK_EVENT]


def run(quick: bool) -> list[Ratio]:
    """Alternate rounds of both, sum simulated and wall-clock time, compare stick times."""
    nd = MODEL_II.dimensionless(PAPER_PARAMETERS, K)
    rounds = 2 if quick else 3
    base_duration = 60.0 if quick else 200.0
    cand_duration = 5_000.0 if quick else 20_000.0
    load_before = load_note()
    # warm up both (numba, scipy imports)
    calib_stick_slip(nd, 50.0)
    scipy_stick_slip(nd.tau, nd.alpha, 20.0)
    wall = {"scipy": 0.0, "calib": 0.0}
    sim = {"scipy": 0.0, "calib": 0.0}
    sticks = {}
    for _ in range(rounds):
        t0 = time.perf_counter()
        sticks["scipy"] = scipy_stick_slip(nd.tau, nd.alpha, base_duration)
        wall["scipy"] += time.perf_counter() - t0
        sim["scipy"] += base_duration
        t0 = time.perf_counter()
        sticks["calib"] = calib_stick_slip(nd, cand_duration)
        wall["calib"] += time.perf_counter() - t0
        sim["calib"] += cand_duration
    # wall seconds per 1000 units of simulated (dimensionless) time
    per = {m: 1000.0 * wall[m] / sim[m] for m in wall}
    n = min(N_COMPARE, sticks["scipy"].size, sticks["calib"].size)
    diff = float(np.max(np.abs(sticks["scipy"][:n] - sticks["calib"][:n]))) if n else np.nan
    period = np.diff(sticks["calib"][-3:]).mean()
    note = "\n      ".join(
        [
            f"per 1000 t~ simulated: scipy {per['scipy']:.4g} s ({rounds} x {base_duration:g} t~, "
            f"{wall['scipy']:.3g} s), calib {per['calib']:.4g} s "
            f"({rounds} x {cand_duration:g} t~, {wall['calib']:.3g} s); "
            f"stick-slip period {period:.4g} t~",
            f"agreement: first {n} stick times (t~ up to {sticks['calib'][n - 1]:.4g}) differ by "
            f"at most {diff:.2e}; < {AGREEMENT:g}: {bool(diff < AGREEMENT)}",
            f"{load_before} at the start, {load_note()} at the end",
        ]
    )
    return [
        Ratio(
            name="simulated time per wall-clock second, stick slip at k = 3.5 kN/m, V~ = 0.2",
            baseline="scipy solve_ivp RK45 with events (seconds per 1000 t~)",
            baseline_seconds=per["scipy"],
            candidate="calib Orbit.run (seconds per 1000 t~)",
            candidate_seconds=per["calib"],
            target=TARGET,
            note=note,
        )
    ]
