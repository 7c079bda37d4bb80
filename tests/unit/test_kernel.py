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


# ---- stiff slip (RODAS4) and slip in ln theta ---------------------------------------------
# The box corner tau = 0.01 s, alpha = 1e4 1/m at k = 3 kN/m, 80 mN, 5e4 N s/m (issue 14)
ND_STIFF = Dimensionless(6e-4, 0.08 * 1e4 / 3000.0, 0.0, 1.0)


def _slip_rhs_theta(t, y, V, tau, alpha, p):
    """Sliding overdamped block in (f, theta), for scipy references."""
    f, th = y
    v = f - th
    return [V - v, th * ((1.0 - th) / tau - alpha * th**p * v)]


@pytest.mark.parametrize("lv", [True, False], ids=["ln theta", "theta"])
def test_slip_jacobian_matches_finite_differences(lv):
    """The analytic Jacobian in either slip variable y (ln theta or theta)."""
    for f, theta, p in [(0.9, 0.8, 1.0), (0.5, 0.3, 0.0), (1.2, 1e-3, 1.0)]:
        y = math.log(theta) if lv else theta
        jac = np.array(kernel._slip_jacobian(f, theta, 0.1167, 28.57, p, lv)).reshape(2, 2)
        numeric = np.empty((2, 2))
        d = 1e-6 if lv else 1e-6 * theta
        for j, (df, dy) in enumerate([(1e-6, 0.0), (0.0, d)]):
            hi = kernel._rates(f + df, y + dy, 0.0, 0.2, 0.1167, 28.57, p, 0.0, lv)[:2]
            lo = kernel._rates(f - df, y - dy, 0.0, 0.2, 0.1167, 28.57, p, 0.0, lv)[:2]
            numeric[:, j] = (np.array(hi) - np.array(lo)) / (2.0 * (df + dy))
        assert np.allclose(jac, numeric, rtol=1e-6, atol=1e-8)


def _fixed_step_rodas(f, theta, V, nd, duration, n, lv):
    y = math.log(theta) if lv else theta
    h = duration / n
    p = nd.exponent
    for _ in range(n):
        k1f, k1t, _ = kernel._rates(f, y, 0.0, V, nd.tau, nd.alpha, p, 0.0, lv)
        th = math.exp(y) if lv else y
        jac = kernel._slip_jacobian(f, th, nd.tau, nd.alpha, p, lv)
        f, y, _, _, _, _, ok = kernel._ros_step(f, y, k1f, k1t, *jac, h, V, nd.tau, nd.alpha, p, lv)
        assert ok
    return f, (math.exp(y) if lv else y)


@pytest.mark.parametrize("lv", [True, False], ids=["ln theta", "theta"])
def test_rodas4_step_has_order_four_and_an_order_three_error_estimate(lv):
    """The coefficients as transcribed: global error ~ h^4, local error estimate ~ h^4."""
    f0, th0, V, T = 0.95, 0.8, 0.2, 0.4  # sliding throughout (v > 0)
    ref = solve_ivp(
        _slip_rhs_theta,
        (0, T),
        [f0, th0],
        args=(V, ND_II.tau, ND_II.alpha, 1.0),
        method="DOP853",
        rtol=1e-13,
        atol=1e-15,
    ).y[:, -1]
    errors = []
    for n in (20, 40, 80):
        f, th = _fixed_step_rodas(f0, th0, V, ND_II, T, n, lv)
        errors.append(math.hypot(f - ref[0], th - ref[1]))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.6) & (orders < 4.5)), orders
    # local error estimate K_6 of one step: O(h^4)
    y = math.log(th0) if lv else th0
    k1f, k1t, _ = kernel._rates(f0, y, 0.0, V, ND_II.tau, ND_II.alpha, 1.0, 0.0, lv)
    jac = kernel._slip_jacobian(f0, th0, ND_II.tau, ND_II.alpha, 1.0, lv)
    est = []
    for h in (0.02, 0.01, 0.005):
        _, _, ef, ey, _, _, _ = kernel._ros_step(
            f0, y, k1f, k1t, *jac, h, V, ND_II.tau, ND_II.alpha, 1.0, lv
        )
        est.append(math.hypot(ef, ey))
    est_orders = np.log2(np.array(est[:-1]) / np.array(est[1:]))
    assert np.all((est_orders > 3.5) & (est_orders < 4.5)), est_orders


def test_stiff_relaxation_to_steady_sliding_is_cheap_and_exact():
    """tau~ = 6e-4: the explicit pair alone needs ~500 steps per unit time at its stability
    limit; the shipped kernel switches to RODAS4 and lands on the closed-form steady state."""
    V, f0, th0 = 41.7, 1.5, 0.5  # sliding (v = 1) and staying so
    times = np.array([1e-3, 1e-2, 0.1, 1.0, 5.0])
    ref = solve_ivp(
        _slip_rhs_theta,
        (0, 5.0),
        [f0, th0],
        args=(V, ND_STIFF.tau, ND_STIFF.alpha, 1.0),
        method="Radau",
        rtol=1e-11,
        atol=1e-13,
        t_eval=times,
    ).y
    orbit = Orbit(ND_STIFF, f0, th0, rtol=1e-9, atol=1e-12)
    res = orbit.run(V, 5.0, sample_times=times)
    assert np.all(res.samples[:, 3] == 0.0)  # sliding at every sample
    assert np.allclose(res.samples[:, 0], ref[0], rtol=1e-8, atol=0)
    assert np.allclose(res.samples[:, 2], ref[1], rtol=1e-8, atol=0)
    assert res.stiff_steps > 0
    long = Orbit(ND_STIFF, f0, th0, rtol=1e-9, atol=1e-12)
    long_steps = long.run(V, 1e4).steps
    explicit = Orbit(ND_STIFF, f0, th0, rtol=1e-9, atol=1e-12, allow_stiff=False)
    explicit_steps = explicit.run(V, 100.0).steps  # 1 % of the span
    assert long_steps < 1000 < 100 * long_steps < explicit_steps
    theta_ss = MODEL_II.steady_state(ND_STIFF.tau, ND_STIFF.alpha, V)  # eq. (21)
    assert long.theta == pytest.approx(theta_ss, rel=1e-9)
    assert long.f == pytest.approx(theta_ss + V, rel=1e-9)


def test_stick_slip_stop_restart_with_stiff_healing_agrees_with_the_explicit_pair():
    """tau~ = 6e-4 from rest: stick, slip, stiff relaxation to steady sliding, stop, restart.
    The shipped kernel (RODAS4 where stiff) and the explicit pair alone agree."""
    V = 0.5
    out, stiff = {}, {}
    for allow_stiff in (True, False):
        orbit = Orbit(ND_STIFF, 0.0, 1.0, rtol=1e-10, atol=1e-13, allow_stiff=allow_stiff)
        samples = []
        n_stiff = 0
        for drive, duration in ((V, 20.0), (0.0, 3.0), (V, 20.0)):
            times = orbit.t + np.array([0.01, 0.1, 1.0, 2.0, 3.0])
            res = orbit.run(drive, duration, sample_times=times)
            samples.append(res.samples)
            n_stiff += res.stiff_steps
            if drive == V and orbit.t < 21.0:
                assert res.events.n_slips == 1  # loaded from rest, then slipped
        out[allow_stiff] = np.concatenate(samples)
        stiff[allow_stiff] = n_stiff
    assert stiff[True] > 0 and stiff[False] == 0
    assert np.allclose(out[True], out[False], rtol=1e-8, atol=1e-12)


def _model_I_melt_reference(nd, V, t_end):
    """First stick from rest by scipy in (f, ln theta): (t, theta, min ln theta)."""

    def rhs(t, y):
        th = math.exp(min(y[1], 0.0))
        v = y[0] - th
        return [V - v, (1.0 - th) / nd.tau - nd.alpha * v]

    def stick(t, y):
        return y[0] - math.exp(min(y[1], 0.0))

    stick.terminal, stick.direction = True, -1
    t_slip = 1.0 / V  # from rest (f = 0, theta = 1) the spring reaches theta = 1 at t = 1/V
    sol = solve_ivp(
        rhs, (t_slip, t_end), [1.0, 0.0], method="LSODA", rtol=1e-12, atol=1e-14, events=stick
    )
    return sol.t_events[0][0], math.exp(sol.y_events[0][0][1]), sol.y[1].min()


@pytest.mark.parametrize("alpha", [2666.7, 5000.0])
def test_deep_melting_of_model_I_matches_a_log_theta_reference(alpha):
    """alpha~ >> 1/tau~: the film melts to ln theta = -682 (alpha~ = 2667) or -2829 (5000,
    no double holds that theta) and heals back. Integrated in theta with an absolute
    tolerance the first stick at alpha~ = 2667 came at t~ = 4.4 (explicit) or 5.9
    (Rosenbrock) and drifted with atol; the reference integrates (f, ln theta) with scipy."""
    nd = Dimensionless(6e-4, alpha, 0.0, 0.0)
    V = 0.9 * MODEL_I.hopf_velocity(nd.tau, nd.alpha)
    t_ref, theta_ref, deepest = _model_I_melt_reference(nd, V, 60.0)
    assert deepest < -600
    for atol in (1e-12, 1e-20):
        res = Orbit(nd, 0.0, 1.0, rtol=1e-10, atol=atol).run(V, t_ref + 1.0)
        first = res.events.of(kernel.STICK_EVENT)[0]
        assert res.events.t[first] == pytest.approx(t_ref, abs=1e-6)
        assert res.events.theta[first] == pytest.approx(theta_ref, abs=1e-7)


def test_ln_theta_carries_the_state_where_theta_underflows():
    nd = Dimensionless(6e-4, 5000.0, 0.0, 0.0)
    V = 0.9 * MODEL_I.hopf_velocity(nd.tau, nd.alpha)
    whole = Orbit(nd, 0.0, 1.0).run(V, 30.0)
    t_whole = whole.events.t[whole.events.of(kernel.STICK_EVENT)[0]]
    orbit = Orbit(nd, 0.0, 1.0)
    underflowed = 0
    sticks = []
    for _ in range(30):  # 30 segments of 1
        res = orbit.run(V, 1.0)
        sticks.extend(res.events.t[res.events.of(kernel.STICK_EVENT)])
        underflowed += orbit.theta == 0.0 and not orbit.stuck
    assert underflowed > 5  # segments that ended with theta below the smallest double
    assert sticks[0] == pytest.approx(t_whole, abs=1e-8)


def test_return_map_escapes_model_I_melted_trap_at_once():
    """Above V = 1/(alpha tau) model I never heals once it slides at v >= V."""
    nd = ND_I
    v_trap = MODEL_I.trap_velocity(nd.tau, nd.alpha)
    theta, _, status, steps = kernel.return_map(
        0.5, 1.01 * v_trap, nd.tau, nd.alpha, 0.0, 1e-7, 1e-10, 1e6
    )
    assert math.isnan(theta) and status == kernel.STATUS_ESCAPED and steps < 1000


def test_a_stick_inside_one_step_is_not_stepped_over():
    """Near V_c(up) the slip speed grazes zero. Started just below the stick window's top
    (emulator node log tau~ = 0.5, log(s - 1) = -1), the orbit sticks after one force
    maximum; at the fast method's rtol 1e-7 the kernel once stepped over that stick and
    came back 1.4e-3 lower, 600 time units later. Reference: scipy with events."""
    from calib.analysis.emulator import nd_from_coordinates
    from calib.analysis.transitions import stick_window

    nd = nd_from_coordinates(MODEL_II, 0.5, -1.0)
    V = 1.004111 * MODEL_II.hopf_velocity(nd.tau, nd.alpha)
    lo, hi = stick_window(V, nd.tau)
    theta0 = hi - 1e-6 * (hi - lo)
    # scipy: the stick phase in closed form (logistic healing until f = theta), then slip
    t_slip = kernel.stick_duration(theta0, theta0, V, nd.tau)
    th_slip = kernel.logistic_theta(theta0, t_slip, nd.tau)

    def to_stick(t, y, *args):
        return y[0] - y[1]

    to_stick.terminal, to_stick.direction = True, -1
    sol = solve_ivp(
        _slip_rhs_theta,
        (0.0, 100.0),
        [th_slip + 1e-12, th_slip],
        args=(V, nd.tau, nd.alpha, 1.0),
        method="DOP853",
        rtol=1e-12,
        atol=1e-15,
        events=to_stick,
        max_step=0.01,
    )
    t_ref = t_slip + sol.t_events[0][0]
    theta_ref = sol.y_events[0][0][1]
    for rtol in (1e-7, 1e-10):
        theta, t, status, _ = kernel.return_map(
            theta0, V, nd.tau, nd.alpha, 1.0, rtol, 1e-3 * rtol, 1e4
        )
        assert status == kernel.STATUS_STOPPED
        assert t == pytest.approx(t_ref, abs=1e-3)
        assert theta == pytest.approx(theta_ref, abs=2e-5)
