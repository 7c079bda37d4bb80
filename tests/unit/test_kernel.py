"""The compiled integrator: stick phases, slip phases, events, invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from calib.laws import MODEL_I, MODEL_II, PAPER_PARAMETERS, Dimensionless
from calib.simulation import kernel
from calib.simulation.integrate import Orbit
from calib.simulation.protocols import DriveHistory, simulate

ND_II = MODEL_II.dimensionless(PAPER_PARAMETERS, 3500.0)
ND_I = MODEL_I.dimensionless(PAPER_PARAMETERS, 3500.0)


@pytest.mark.parametrize(
    ("f0", "theta0", "V", "tau"),
    [
        (0.3, 0.3, 0.2, 0.1167),
        (0.8, 0.8, 0.05, 0.5),
        (0.0, 1.0, 0.3, 0.1),
        (0.04, 0.05, 1e-3, 2.0),
    ],
)
def test_stick_duration_is_first_crossing(f0, theta0, V, tau):
    s = kernel.stick_duration(f0, theta0, V, tau)
    assert s > 0
    gap = lambda x: f0 + V * x - kernel.logistic_theta(theta0, x, tau)  # noqa: E731
    assert gap(s) == pytest.approx(0.0, abs=1e-12)
    inside = np.linspace(0, s, 2000)[1:-1]
    assert np.all([gap(x) < 0 for x in inside])


def test_stick_duration_edge_cases():
    assert kernel.stick_duration(0.5, 0.5, 0.0, 1.0) == math.inf  # no drive: stuck forever
    # healed to exactly theta = 1 at the threshold with no drive: stays stuck (no chatter)
    assert kernel.stick_duration(1.0, 1.0, 0.0, 1e-3) == math.inf
    assert kernel.stick_duration(0.6, 0.5, 0.1, 1.0) == 0.0  # spring already beyond threshold
    # at f = theta with the drive outrunning healing the block slips at once
    assert kernel.stick_duration(0.5, 0.5, 1.0, 1.0) == 0.0


def test_logistic_healing_matches_ode():
    sol = solve_ivp(
        lambda t, y: y * (1 - y) / 0.3, (0, 2), [0.05], rtol=1e-12, atol=1e-14, dense_output=True
    )
    for t in (0.1, 0.7, 2.0):
        assert kernel.logistic_theta(0.05, t, 0.3) == pytest.approx(sol.sol(t)[0], rel=1e-9)


def _reference_stick_times(nd: Dimensionless, V: float, t_end: float) -> np.ndarray:
    """An independent implementation with scipy's solve_ivp and events (both phases)."""
    p = nd.exponent

    def slip(t, y):
        f, th = y
        v = f - th
        return [V - v, th * ((1 - th) / nd.tau - nd.alpha * th**p * v)]

    def stick(t, y):
        return [V, y[1] * (1 - y[1]) / nd.tau]

    def to_stick(t, y):
        return y[0] - y[1]

    to_stick.terminal, to_stick.direction = True, -1

    def to_slip(t, y):
        return y[0] - y[1]

    to_slip.terminal, to_slip.direction = True, 1
    t, y, stuck = 0.0, [0.0, 1.0], True
    times = []
    while t < t_end:
        rhs, ev = (stick, to_slip) if stuck else (slip, to_stick)
        sol = solve_ivp(rhs, (t, t_end), y, events=ev, rtol=1e-12, atol=1e-14, method="DOP853")
        if sol.t_events[0].size == 0:
            break
        t = float(sol.t_events[0][0])
        y = list(sol.y_events[0][0])
        y[0] = y[1]
        if not stuck:
            times.append(t)
        stuck = not stuck
        if stuck:
            # nudge past the event so the stick solver starts strictly inside
            t += 1e-12
    return np.array(times)


@pytest.mark.parametrize(("law", "nd", "V"), [(MODEL_II, ND_II, 0.2), (MODEL_I, ND_I, 0.2)])
def test_adaptive_integrator_matches_independent_solve_ivp(law, nd, V):
    reference = _reference_stick_times(nd, V, 80.0)
    orbit = Orbit(nd, 0.0, 1.0, rtol=1e-11, atol=1e-14)
    res = orbit.run(V, 80.0)
    ours = res.events.t[res.events.kind == kernel.STICK_EVENT]
    n = min(ours.size, reference.size)
    assert n >= 5
    assert np.allclose(ours[:n], reference[:n], rtol=0, atol=1e-7)


def test_rk4_and_adaptive_agree():
    f, th, _, _, _ = kernel.rk4_advance(
        0.0, 1.0, 0.22, ND_II.tau, ND_II.alpha, 1.0, 5e-5, 400_000, 0
    )
    orbit = Orbit(ND_II, 0.0, 1.0, rtol=1e-11, atol=1e-14)
    orbit.run(0.22, 20.0)
    assert orbit.f == pytest.approx(f, abs=1e-6)
    assert orbit.theta == pytest.approx(th, abs=1e-6)


@pytest.mark.parametrize("law", [MODEL_I, MODEL_II], ids=lambda law: law.name)
def test_trace_invariants(law):
    params = PAPER_PARAMETERS
    k = 3500.0
    drive = DriveHistory.staircase([0.2e-6, 0.35e-6, 0.5e-6], dwell=300.0)
    tr = simulate(law, params, k, drive, sample_interval=0.01)
    assert np.all((tr.theta >= params.theta_m) & (tr.theta <= params.theta_M))
    sc = law.scales(params, k)
    # force balance while sliding (overdamped): beta U' = F - sigma theta
    sliding = ~tr.stuck
    assert np.allclose(
        tr.slip_speed[sliding] * params.beta,
        tr.F[sliding] - params.load * tr.theta[sliding],
        atol=1e-9 * sc.force,
    )
    # stick phases are exact: v = 0, F rises at k V, theta follows the logistic curve
    assert np.all(tr.slip_speed[tr.stuck] == 0)
    runs = np.flatnonzero(np.diff(tr.stuck.astype(int)) == 1) + 1
    checked = 0
    for start in runs[:5]:
        end = start
        while (
            end + 1 < tr.t.size
            and tr.stuck[end + 1]
            and tr.drive_velocity[end + 1] == tr.drive_velocity[start]
        ):
            end += 1
        if end - start < 3:
            continue
        dt = tr.t[start : end + 1] - tr.t[start]
        assert np.allclose(
            tr.F[start : end + 1],
            tr.F[start] + k * tr.drive_velocity[start] * dt,
            rtol=1e-12,
            atol=1e-15,
        )
        healed = [
            kernel.logistic_theta(tr.theta[start], s / sc.time, params.tau * k / (params.beta))
            for s in dt
        ]
        assert np.allclose(tr.theta[start : end + 1], healed, rtol=1e-12)
        checked += 1
    assert checked > 0
    # displacement: the block moves at the slip speed
    mid = np.gradient(tr.displacement, tr.t)
    assert np.allclose(mid[5:-5], tr.slip_speed[5:-5], atol=0.02 * tr.slip_speed.max())


def test_small_mass_converges_to_overdamped():
    V = 0.2
    base = Orbit(ND_II, 0.0, 1.0, rtol=1e-11, atol=1e-14)
    times = np.linspace(0.0, 10.0, 501)
    ref = base.run(V, 10.0, sample_times=times).samples[:, 0]
    errors = []
    for m in (1e-2, 1e-3, 1e-4):
        nd = Dimensionless(ND_II.tau, ND_II.alpha, mass=m, exponent=1.0)
        orbit = Orbit(nd, 0.0, 1.0, rtol=1e-10, atol=1e-13)
        f = orbit.run(V, 10.0, sample_times=times).samples[:, 0]
        errors.append(np.max(np.abs(f - ref)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.2 * errors[0]
    assert errors[2] < 5e-3


def test_theta_zero_trap_of_model_I_warns():
    from calib.simulation.protocols import TrapWarning

    params = PAPER_PARAMETERS
    sc = MODEL_I.scales(params, 3500.0)
    nd = MODEL_I.dimensionless(params, 3500.0)
    v_trap = MODEL_I.trap_velocity(nd.tau, nd.alpha) * sc.velocity
    with pytest.warns(TrapWarning, match="never heals"):
        tr = simulate(
            MODEL_I, params, 3500.0, DriveHistory.constant(1.2 * v_trap, 50.0), start="steady"
        )
    assert tr.warnings
