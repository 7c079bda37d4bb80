"""The dry-law forward model against known answers and an independent solver.

* rsfmodel's own test cases (``tests/data/rsfmodel_velocity_steps.json``):
  one-state aging, slip and PRZ, two-state aging, to rsfmodel's 8 decimals;
* an independent reference written here: scipy's DOP853 (quasi-static) or Radau
  (inertia) with tight tolerances on rsfmodel's own formulation -- the friction mu (or
  the spring force) and theta itself as variables, v recovered from the friction law --
  integrated segment by segment. It checks what the published cases do not: the other
  laws with two state variables, Nagata's c, radiation damping, inertia and the numbers
  of a slide-hold-slide.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from calib.simulation.protocols import DriveHistory
from calib.simulation.rate_state import simulate
from calib.simulation.rsf_protocols import slide_hold_slide

#: rsfmodel's own cases (MIT licence; source and notice in tests/data/README.md)
PEERS = Path(__file__).parents[1] / "data" / "rsfmodel_velocity_steps.json"
STEP = DriveHistory((10.0, 30.0), (1e-6, 1e-5))  # 1 um/s, then 10 um/s from t = 10 s
SAMPLES = np.arange(41.0)


# ----------------------------------------------------------------------------------------
# the independent reference


def _state_rate(law, v, th, dc, b, c, dmu):
    """d theta/dt of each law, as the papers write them (not in log form)."""
    if law == "aging":
        return 1.0 - v * th / dc
    if law == "slip":
        x = v * th / dc
        return -x * np.log(x)
    if law == "prz":
        return 1.0 - (v * th / (2.0 * dc)) ** 2
    if law == "nagata":
        return 1.0 - v * th / dc - (c / b) * th * dmu
    raise ValueError(law)


def reference(law, p, drive, ts, *, v_init=None, rtol=1e-12, dense=False):
    """Independent reference: returns (mu, theta (n, len(ts)), v) at ts (and, with
    ``dense``, a function giving mu at any time from the continuous output).

    Quasi-static: variables (mu, theta_i), v from the friction law (rsfmodel's
    formulation). With radiation damping: variables (v, theta_i), dv/dt from
    k (v_lp - v) = d(mu + eta v)/dt. With mass: variables (spring stretch s, v,
    theta_i), mass v' = k s - mu(v, theta) - eta v (Radau).
    """
    mu0, a, k, v0 = p["mu0"], p["a"], p["k"], p.get("v0", 1e-6)
    eta, mass, c = p.get("eta", 0.0), p.get("mass", 0.0), p.get("c", 0.0)
    b = np.array(p["b"], float)
    dc = np.array(p["Dc"], float)
    scale = 2.0 if law == "prz" else 1.0

    def mu_of(v, th):
        return mu0 + a * np.log(v / v0) + np.sum(b * np.log(v0 * th / (scale * dc)))

    def v_of(f, th):
        return v0 * np.exp((f - mu_of(v0, th)) / a)

    def quasi_static(t, y, vlp):
        f, th = y[0], y[1:]
        v = v_of(f, th)
        df = k * (vlp - v)
        # with eta = 0 the friction rate is the spring's (Nagata is checked without eta)
        return np.concatenate(([df], _state_rate(law, v, th, dc, b, c, df)))

    def damped(t, y, vlp):
        # variables (v, theta): k (vlp - v) = d(mu + eta v)/dt solved for dv/dt
        v, th = y[0], y[1:]
        dth = _state_rate(law, v, th, dc, b, c, 0.0)
        dv = (k * (vlp - v) - np.sum(b * dth / th)) / (a / v + eta)
        return np.concatenate(([dv], dth))

    def inertial(t, y, vlp):
        s, v, th = y[0], y[1], y[2:]
        dv = (k * s - mu_of(v, th) - eta * v) / mass
        dth = _state_rate(law, v, th, dc, b, c, 0.0)
        return np.concatenate(([vlp - v, dv], dth))

    vi = v0 if v_init is None else v_init
    th0 = scale * dc / vi
    f0 = mu_of(vi, th0) + eta * vi
    if mass > 0:
        y = np.concatenate(([f0 / k, vi], th0))
        rhs, method = inertial, "Radau"
    elif eta > 0:
        if law == "nagata":
            raise ValueError("the reference has no Nagata law with damping")
        y = np.concatenate(([vi], th0))
        rhs, method = damped, "DOP853"
    else:
        y = np.concatenate(([f0], th0))
        rhs, method = quasi_static, "DOP853"
    edges = np.concatenate(([0.0], np.cumsum(drive.durations)))
    rows = []
    sols = []
    for i, vlp in enumerate(drive.velocities):
        last = i == len(drive.velocities) - 1
        sel = ts[(ts >= edges[i]) & ((ts < edges[i + 1]) | last)]
        sol = solve_ivp(
            rhs,
            (edges[i], edges[i + 1]),
            y,
            method=method,
            rtol=rtol,
            atol=1e-14,
            dense_output=True,
            args=(vlp,),
        )
        assert sol.status == 0, sol.message
        rows += [sol.sol(tt) for tt in sel]
        sols.append(sol.sol)
        y = sol.y[:, -1]

    def friction(Y):
        if mass > 0 or eta > 0:
            v, th = (Y[1], Y[2:]) if mass > 0 else (Y[0], Y[1:])
            return np.array([mu_of(v[j], th[:, j]) for j in range(v.size)]), th, v
        th = Y[1:]
        v = np.array([v_of(Y[0, j], th[:, j]) for j in range(Y.shape[1])])
        return Y[0] - eta * v, th, v

    out = friction(np.array(rows).T)
    if not dense:
        return out

    def mu_at(t):
        i = min(int(np.searchsorted(edges, t, side="right")) - 1, len(sols) - 1)
        return float(friction(sols[i](t)[:, None])[0][0])

    return (*out, mu_at)


def calib_values(law_params):
    """Reference-style parameters (lists b, Dc) -> calib's names (b, Dc, b2, Dc2, ...)."""
    out = {key: value for key, value in law_params.items() if key not in ("b", "Dc")}
    for i, (b, dc) in enumerate(zip(law_params["b"], law_params["Dc"], strict=True)):
        suffix = "" if i == 0 else str(i + 1)
        out["b" + suffix], out["Dc" + suffix] = b, dc
    return out


def law_key(law, params):
    n = len(params["b"])
    return law if n == 1 else f"{law}-{n}sv"


# ----------------------------------------------------------------------------------------
# rsfmodel's published cases


def _cases():
    data = json.loads(PEERS.read_text())
    return list(data["cases"].items())


@pytest.mark.parametrize(("name", "case"), _cases())
def test_rsfmodel_velocity_step_cases(name, case):
    p = case["parameters"]
    values = {"mu0": p["mu0"], "a": p["a"], "k": p["k_per_um"] * 1e6, "v0": p["v0_um_per_s"] * 1e-6}
    values |= calib_values({"b": p["b"], "Dc": [d * 1e-6 for d in p["Dc_um"]]})
    law = law_key(case["law"], p)
    tr = simulate(law, values, STEP, SAMPLES, rtol=1e-11)
    e = case["expected"]
    np.testing.assert_array_equal(tr.t, e["t_s"])
    # rsfmodel asserts 8 decimals (|x - expected| < 1.5e-8); the expected values are
    # themselves rounded to 8 decimals, so mu, theta and the load point, which calib
    # and the reference below reproduce to ~5e-9, are held to 1e-8 absolute.
    assert np.max(np.abs(tr.mu - e["mu"])) < 1e-8
    for i in range(len(p["b"])):
        assert np.max(np.abs(tr.theta[i] - e[f"theta_{i + 1}_s"])) < 1e-8
    assert np.max(np.abs(tr.load_point * 1e6 - e["load_point_um"])) < 1e-8
    # v (up to 29 um/s) is rsfmodel's friction error amplified by v/a: the independent
    # DOP853 reference at rtol 1e-13 differs from it by up to 1.06e-8 um/s as calib
    # does, so v is held to rsfmodel's own 8-decimal criterion
    np.testing.assert_almost_equal(tr.v * 1e6, e["v_um_per_s"], decimal=8)


def test_the_reference_itself_reproduces_rsfmodel():
    """The independent solver used below agrees with the published numbers too."""
    for _, case in _cases():
        p = case["parameters"]
        params = {
            "mu0": p["mu0"],
            "a": p["a"],
            "k": p["k_per_um"] * 1e6,
            "b": p["b"],
            "Dc": [d * 1e-6 for d in p["Dc_um"]],
        }
        mu, th, _ = reference(case["law"], params, STEP, SAMPLES)
        assert np.max(np.abs(mu - case["expected"]["mu"])) < 1e-8
        assert np.max(np.abs(th[0] - case["expected"]["theta_1_s"])) < 1e-8


# ----------------------------------------------------------------------------------------
# beyond the published cases


TWO_STATES = {"b": [0.0185, 0.0088], "Dc": [5e-6, 5e-5]}
BASE = {"mu0": 0.6, "a": 0.012, "k": 3e3}


@pytest.mark.parametrize("law", ["aging", "slip", "prz", "nagata"])
def test_two_state_variables_of_each_law_match_the_reference(law):
    params = BASE | TWO_STATES | ({"c": 0.7} if law == "nagata" else {})
    if law in ("slip", "prz"):
        # with a = 0.012 < b1 + b2 both blow up on this 10x step (calib and the reference
        # alike: v -> infinity in finite time); a = 0.03 keeps them bounded
        params = params | {"a": 0.03}
    ts = np.linspace(0.0, 40.0, 161)
    mu, th, v = reference(law, params, STEP, ts)
    tr = simulate(law_key(law, params), calib_values(params), STEP, ts, rtol=1e-11)
    assert np.max(np.abs(tr.mu - mu)) < 1e-9
    assert np.max(np.abs(tr.theta / th - 1)) < 1e-8
    assert np.max(np.abs(tr.v / v - 1)) < 1e-8


@pytest.mark.parametrize("c", [0.0, 0.5, 3.0])
def test_nagata_c_matches_the_reference_and_c_zero_is_aging(c):
    params = {"mu0": 0.6, "a": 0.005, "b": [0.01], "Dc": [1e-5], "k": 1e3, "c": c}
    mu, th, _ = reference("nagata", params, STEP, SAMPLES)
    tr = simulate("nagata", calib_values(params), STEP, SAMPLES, rtol=1e-11)
    assert np.max(np.abs(tr.mu - mu)) < 1e-9
    assert np.max(np.abs(tr.theta[0] / th[0] - 1)) < 1e-8
    if c == 0.0:
        aging = simulate(
            "aging",
            calib_values({k: v for k, v in params.items() if k != "c"}),
            STEP,
            SAMPLES,
            rtol=1e-11,
        )
        assert np.max(np.abs(tr.mu - aging.mu)) < 1e-12


@pytest.mark.parametrize("law", ["aging", "slip", "prz"])
@pytest.mark.parametrize("eta", [1e2, 1e4])
def test_radiation_damping_matches_the_reference(law, eta):
    # eta v comparable to a at 10 um/s for eta = 1e3 s/m: both regimes
    params = {"mu0": 0.6, "a": 0.01, "b": [0.005], "Dc": [1e-5], "k": 1e3, "eta": eta}
    ts = np.linspace(0.0, 40.0, 81)
    mu, _, v = reference(law, params, STEP, ts)
    tr = simulate(law, calib_values(params), STEP, ts, rtol=1e-11)
    assert np.max(np.abs(tr.mu - mu)) < 1e-9
    assert np.max(np.abs(tr.v / v - 1)) < 1e-8
    np.testing.assert_allclose(tr.spring, tr.mu + eta * tr.v, rtol=0, atol=1e-15)


@pytest.mark.parametrize("law", ["aging", "prz"])
def test_inertia_matches_the_reference(law):
    # mass v^2/(a Dc) ~ 1 at 10 um/s: inertia changes the transient visibly
    params = {"mu0": 0.6, "a": 0.01, "b": [0.005], "Dc": [1e-5], "k": 1e3, "mass": 500.0}
    ts = np.linspace(0.0, 40.0, 81)
    mu, _, v = reference(law, params, STEP, ts, rtol=1e-11)
    tr = simulate(law, calib_values(params), STEP, ts, rtol=1e-11)
    quasi_static = simulate(law, calib_values(params | {"mass": 0.0}), STEP, ts, rtol=1e-11)
    assert np.max(np.abs(quasi_static.mu - mu)) > 1e-4  # the mass matters here
    assert np.max(np.abs(tr.mu - mu)) < 1e-8
    assert np.max(np.abs(tr.v / v - 1)) < 1e-7


def test_slide_hold_slide_numbers_match_the_reference():
    params = {"mu0": 0.6, "a": 0.005, "b": [0.01], "Dc": [1e-5], "k": 1e3}
    hold, v_slide, after = 1e3, 1e-5, 20.0
    shs = slide_hold_slide("aging", calib_values(params), hold, v_slide=v_slide, rtol=1e-11)
    drive = DriveHistory((hold, after), (0.0, v_slide))
    # the reference: dense output, extremes by bounded minimisation around the samples
    ts = np.concatenate((np.linspace(0.0, hold, 2001), hold + np.linspace(0.0, after, 4001)[1:]))
    mu, th, _, at = reference("aging", params, drive, ts, v_init=v_slide, dense=True)
    mu_steady = 0.6 + (0.005 - 0.01) * math.log(v_slide / 1e-6)
    ip = int(np.argmax(mu))
    im = int(np.argmin(mu[: ip + 1]))  # relaxation: the lowest friction before the peak
    peak = -minimize_scalar(
        lambda t: -at(t), bounds=(ts[ip - 1], ts[ip + 1]), method="bounded", options={"xatol": 1e-6}
    ).fun
    low = minimize_scalar(
        at,
        bounds=(ts[max(im - 1, 0)], ts[min(im + 1, ts.size - 1)]),
        method="bounded",
        options={"xatol": 1e-6},
    ).fun
    theta_end = th[0, np.searchsorted(ts, hold)]
    assert shs.mu_steady == pytest.approx(mu_steady, abs=1e-12)
    assert shs.peak == pytest.approx(peak - mu_steady, abs=1e-8)
    assert shs.relaxation == pytest.approx(mu_steady - low, abs=1e-8)
    assert shs.theta_end_of_hold[0] == pytest.approx(theta_end, rel=1e-8)
    assert shs.peak > 0 and shs.relaxation > 0


def test_stick_slip_with_mass_through_arrests_matches_radau():
    """PRZ with a small mass below k_c: a slip event at ~719.4 s reaches 0.48 m/s and
    ends in an arrest (v -> 1e-13 m/s in microseconds), after which the state heals.
    Reference: scipy's Radau on (ln v, theta, f), a different method and variables."""
    mu0, a, b, dc, k, m, v0, vlp = 0.6, 0.005, 0.01, 1e-5, 300.0, 1e-4, 1e-6, 1e-6

    def mu(lnv, th):
        return mu0 + a * (lnv - math.log(v0)) + b * np.log(v0 * th / (2 * dc))

    def rhs(t, y):
        lnv, th, f = y
        v = math.exp(lnv)
        return [(f - mu(lnv, th)) / (m * v), 1 - (v * th / (2 * dc)) ** 2, k * (vlp - v)]

    vi = 1.01e-6
    y0 = [math.log(vi), 2 * dc / vi, mu(math.log(vi), 2 * dc / vi)]
    ts = np.array([700.0, 719.0, 720.0, 725.0])
    sol = solve_ivp(rhs, (0.0, 725.0), y0, method="Radau", rtol=1e-9, atol=1e-12, t_eval=ts)
    assert sol.status == 0 and np.exp(sol.y[0]).min() < 1e-11  # the arrest happened
    values = {"mu0": mu0, "a": a, "b": b, "Dc": dc, "k": k, "mass": m}
    tr = simulate("prz", values, DriveHistory((725.0,), (vlp,)), ts, v_init=vi, rtol=1e-9)
    np.testing.assert_allclose(tr.spring, sol.y[2], rtol=0, atol=2e-8)
    np.testing.assert_allclose(tr.mu, mu(sol.y[0], sol.y[1]), rtol=0, atol=2e-8)
    assert tr.method_switches > 0  # stiff phases on RODAS4, the rest on DOP853


@pytest.mark.parametrize("law", ["aging", "nagata"])
def test_the_error_follows_the_tolerance(law):
    """Against the reference: the largest relative error in v and theta over a velocity
    step stays within 5 rtol (measured: 0.6 to 0.9 rtol), from 1e-5 to 1e-10."""
    params = {"mu0": 0.6, "a": 0.005, "b": [0.01], "Dc": [1e-5], "k": 1e3, "c": 0.5}
    ts = np.linspace(0.0, 40.0, 401)
    _, th, v = reference(law, params, STEP, ts)
    values = calib_values({k: x for k, x in params.items() if law == "nagata" or k != "c"})
    for rtol in (1e-5, 1e-7, 1e-10):
        tr = simulate(law, values, STEP, ts, rtol=rtol)
        err = max(np.max(np.abs(tr.v / v - 1)), np.max(np.abs(tr.theta[0] / th[0] - 1)))
        assert err < 5 * rtol, (rtol, err)


def test_nagata_with_radiation_damping_matches_its_explicit_form():
    """With damping the friction rate D and the state rates are coupled; for Nagata's
    law (affine in D) the coupling solves by hand: D (1 + c + a/(eta v)) =
    a k (v_lp - v)/(eta v) + b (1/theta - v/Dc), then dv/dt = (k (v_lp - v) - D)/eta.
    The engine solves it numerically (secant steps) for any law."""
    mu0, a, b, dc, k, c, eta = 0.6, 0.005, 0.01, 1e-5, 1e3, 1.2, 300.0

    def rhs(t, y, vlp):
        v, th = y
        D = (a * k * (vlp - v) / (eta * v) + b * (1 / th - v / dc)) / (1 + c + a / (eta * v))
        return [(k * (vlp - v) - D) / eta, 1 - v * th / dc - (c / b) * th * D]

    ts = np.linspace(0.0, 40.0, 81)
    y = [1e-6, dc / 1e-6]
    rows = []
    for (t0, t1), vlp in zip(((0.0, 10.0), (10.0, 40.0)), (1e-6, 1e-5), strict=True):
        sel = ts[(ts >= t0) & ((ts < t1) | (t1 == 40.0))]
        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-12, atol=1e-20,
                        dense_output=True, args=(vlp,))  # fmt: skip
        rows += [sol.sol(tt) for tt in sel]
        y = sol.y[:, -1]
    v, th = np.array(rows).T
    mu = mu0 + a * np.log(v / 1e-6) + b * np.log(1e-6 * th / dc)
    values = {"mu0": mu0, "a": a, "b": b, "Dc": dc, "k": k, "c": c, "eta": eta}
    tr = simulate("nagata", values, STEP, ts, rtol=1e-11)
    assert np.ptp(tr.v) > 1e-6  # a real transient, with eta v comparable to a
    assert np.max(np.abs(tr.mu - mu)) < 1e-9
    assert np.max(np.abs(tr.theta[0] / th - 1)) < 1e-8
