"""The engine's forward sensitivities d mu/dp and d f/dp (f: the spring force) against two
independent references: central finite differences of the solution, and scipy's
solve_ivp on the sensitivity system of the aging spring-slider written out here by
hand. The laws' own partial derivatives against differences of their rates, and the
kernel's fallback (a law that gives none) against a law that gives them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from calib.laws import RateStateLaw, get_law, state_rate
from calib.laws.registry import unregister
from calib.simulation import rsf_kernel
from calib.simulation.protocols import DriveHistory
from calib.simulation.rate_state import ForwardModel

VALUES = {"mu0": 0.6, "a": 0.01, "b": 0.013, "Dc": 8e-6, "k": 2e4, "c": 0.8}
DRIVE = DriveHistory((30.0, 40.0, 30.0), (1e-6, 3e-6, 1e-6))
T = np.linspace(0.0, 100.0, 501)


def law_values(law):
    names = {s.name for s in law.specs}
    out = {k: v for k, v in VALUES.items() if k in names}
    if law.states == 2:
        out |= {"b2": 0.004, "Dc2": 3e-5}
    return out


def fitted(law):
    return [s.name for s in law.specs if s.role != "header"] + ["k"]


def finite_differences(model, values, name, h=1e-3, v_init=1e-6):
    """Central differences of the spring force in ln p (in p where p may be 0). The step:
    at h = 1e-3 the differences agreed best with the sensitivities (1e-4 and 1e-5 more
    than 1e-6 off: the integration error over h, not truncation, dominates there)."""
    x = values[name]
    if x > 0:
        up, down = x * math.exp(h), x * math.exp(-h)
    else:
        up, down = x + h, x - h
    f_up = model.run({**values, name: up}, v_init=v_init).spring[0]
    f_down = model.run({**values, name: down}, v_init=v_init).spring[0]
    return (f_up - f_down) / (up - down)


@pytest.mark.parametrize("key", ["aging", "slip", "prz", "nagata", "aging-2sv"])
def test_sensitivities_match_finite_differences_of_the_solution(key):
    law = get_law(key)
    values = law_values(law) | {"v0": 1e-6}
    names = fitted(law)
    model = ForwardModel(law, DRIVE, T, rtol=1e-13)
    sens = model.run_sensitivities(values, names, v_init=1e-6)
    assert sens.run.ok.all()
    # the run itself is the forward model's (the same steps up to the error control)
    plain = model.run(values, v_init=1e-6).spring[0]
    np.testing.assert_allclose(sens.run.spring[0], plain, rtol=0, atol=1e-10)
    for p, name in enumerate(names):
        exact = sens.d_spring[0, p]
        fd = finite_differences(model, values, name)
        scale = np.max(np.abs(exact))
        assert scale > 0, name
        assert np.max(np.abs(exact - fd)) < 2e-6 * scale, (key, name)


@pytest.mark.parametrize("extra", [{"eta": 3e2}, {"mass": 1e-4}, {"eta": 1e2, "mass": 1e-4}])
def test_sensitivities_with_damping_and_mass(extra):
    """Nagata's law (the friction rate solved for) with radiation damping and with mass
    (the inertial mode; RODAS4 takes the stiff relaxation: rtol 1e-10, where 1e-13 made
    it crawl)."""
    law = get_law("nagata")
    values = law_values(law) | {"v0": 1e-6} | extra
    names = ["mu0", "a", "b", "Dc", "k", "c"] + (["eta"] if "eta" in extra else [])
    model = ForwardModel(law, DRIVE, T, rtol=1e-10 if "mass" in extra else 1e-13)
    sens = model.run_sensitivities(values, names, v_init=1e-6)
    assert sens.run.ok.all()
    for p, name in enumerate(names):
        exact = sens.d_spring[0, p]
        fd = finite_differences(model, values, name)
        scale = np.max(np.abs(exact))
        assert np.max(np.abs(exact - fd)) < 2e-6 * scale, (extra, name)


def aging_sensitivity_reference(values, drive, t, v_init):
    """mu and d mu/d(a, b, Dc, k) of the quasi-static aging spring-slider by LSODA on the
    state (ln v, ln theta) and its sensitivity system, written out here by hand:
    dS/dt = (df/dy) S + df/dp, S(0) = dy(0)/dp."""
    mu0, a, b, dc, k, v0 = (values[n] for n in ("mu0", "a", "b", "Dc", "k", "v0"))

    def rhs(_, z, vlp):
        u, lt = z[0], z[1]
        S = z[2:].reshape(2, 4)  # rows: ln v, ln theta; columns: a, b, Dc, k
        v, inv_th = math.exp(u), math.exp(-lt)
        G = inv_th - v / dc
        du = (k * (vlp - v) - b * G) / a
        Gu, Gl, Gdc = -v / dc, -inv_th, v / dc**2
        Jy = np.array([[(-k * v - b * Gu) / a, -b * Gl / a], [Gu, Gl]])
        Jp = np.array([[-du / a, -G / a, -b * Gdc / a, (vlp - v) / a], [0.0, 0.0, Gdc, 0.0]])
        return np.concatenate(([du, G], (Jy @ S + Jp).ravel()))

    S0 = np.zeros((2, 4))
    S0[1, 2] = 1.0 / dc  # ln theta_ss = ln(Dc/v_init)
    z = np.concatenate(([math.log(v_init), math.log(dc / v_init)], S0.ravel()))
    out = np.empty((t.size, z.size))
    edges = np.concatenate(([0.0], np.cumsum(drive.durations)))
    for i, vlp in enumerate(drive.velocities):
        last = i == len(drive.velocities) - 1
        sel = np.nonzero((t >= edges[i]) & ((t < edges[i + 1]) | last))[0]
        sol = solve_ivp(
            rhs, (edges[i], edges[i + 1]), z, method="LSODA", args=(vlp,), rtol=1e-12,
            atol=1e-14, dense_output=True,
        )  # fmt: skip
        assert sol.success
        out[sel] = sol.sol(t[sel]).T
        z = sol.sol(edges[i + 1])
    u, lt, S = out[:, 0], out[:, 1], out[:, 2:].reshape(-1, 2, 4)
    mu = mu0 + a * (u - math.log(v0)) + b * (lt + math.log(v0 / dc))
    d_mu = a * S[:, 0, :] + b * S[:, 1, :]
    d_mu[:, 0] += u - math.log(v0)
    d_mu[:, 1] += lt + math.log(v0 / dc)
    d_mu[:, 2] -= b / dc
    return mu, d_mu.T


@pytest.mark.parametrize("v_init", [1e-6, 2e-6])
def test_sensitivities_match_an_independent_solution_of_the_sensitivity_system(v_init):
    values = {k: VALUES[k] for k in ("mu0", "a", "b", "Dc", "k")} | {"v0": 1e-6}
    names = ["a", "b", "Dc", "k"]
    model = ForwardModel("aging", DRIVE, T, rtol=1e-11)
    sens = model.run_sensitivities(values, [*names, "mu0"], v_init=v_init)
    mu, d_mu = aging_sensitivity_reference(values, DRIVE, T, v_init)
    np.testing.assert_allclose(sens.run.mu[0], mu, rtol=0, atol=1e-10)
    for p, name in enumerate(names):
        scale = np.max(np.abs(d_mu[p]))
        assert np.max(np.abs(sens.d_mu[0, p] - d_mu[p])) < 1e-7 * scale, name
    np.testing.assert_array_equal(sens.d_mu[0, 4], 1.0)
    # quasi-static without damping: the spring force is mu itself
    np.testing.assert_allclose(sens.d_spring[0], sens.d_mu[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("key", ["aging", "slip", "prz", "nagata"])
def test_the_laws_partial_derivatives_match_differences_of_their_rates(key, rng):
    rate = get_law(key).state_rate
    assert rate.partials is not None
    for _ in range(20):
        args = [
            10 ** rng.uniform(-7, -4),  # v
            10 ** rng.uniform(-1, 2),  # theta
            10 ** rng.uniform(-6, -4),  # Dc
            rng.uniform(0, 100),  # extra
            rng.uniform(-1e-2, 1e-2),  # dmu/dt
        ]
        for which in range(5):
            # fourth-order central differences, relative step 1e-3 (1 for the arguments
            # that may be 0): truncation and rounding both ~1e-12 of the rate's own scale
            x = args[which]
            h = 1e-3 * (abs(x) if which < 3 else 1.0)

            def at(d, which=which, args=args):
                moved = list(args)
                moved[which] += d
                return rate(*moved)

            fd = (8 * (at(h) - at(-h)) - (at(2 * h) - at(-2 * h))) / (12 * h)
            exact = rate.partials(*args, which)
            scale = abs(exact) + abs(rate(*args)) / (abs(x) if which < 3 else 1.0)
            assert abs(exact - fd) < 1e-8 * scale, (key, which, args, exact, fd)


def test_a_law_without_partials_gets_the_kernels_fallback(request):
    """A plugin declaring only its state rate (here the aging law's, again) has the same
    sensitivities, from the kernel's differences of its compiled rate."""

    @state_rate
    def plain_aging_rate(v, theta, Dc, extra, dmu_dt):
        return 1.0 / theta - v / Dc

    class PlainAging(RateStateLaw):
        name = "plain-aging"
        title = "the aging law without partial derivatives (a test law)"
        equation = "d theta/dt = 1 - v theta/Dc"
        state_rate = plain_aging_rate
        fit_by_default = False

    request.addfinalizer(lambda: unregister("plain-aging"))
    assert PlainAging.state_rate.partials is None
    values = law_values(get_law("aging")) | {"v0": 1e-6}
    names = ["mu0", "a", "b", "Dc", "k"]
    # the fallback's partials themselves, called as the kernel calls them
    aging = get_law("aging").state_rate
    address = plain_aging_rate.cfunc.address
    for v, theta, dc in ((1e-6, 10.0, 1e-5), (3e-6, 2.5, 8e-6), (1e-7, 300.0, 2e-5)):
        for which in range(5):
            exact = aging.partials(v, theta, dc, 0.0, 0.0, which)
            fallback = rsf_kernel._partial(address, 0, v, theta, dc, 0.0, 0.0, which)
            assert abs(fallback - exact) <= 1e-10 * max(abs(exact), 1.0 / theta**2), which
    # and the sensitivities of a run: the two runs take their own steps (rounding makes
    # them differ by a step or two), so they agree to the integration's accuracy (a
    # floor of ~2e-9 relative was measured at rtol 1e-11 to 1e-13), not to the partials'
    given = ForwardModel("aging", DRIVE, T, rtol=1e-12).run_sensitivities(values, names)
    fallback = ForwardModel("plain-aging", DRIVE, T, rtol=1e-12).run_sensitivities(values, names)
    for p in range(len(names)):
        scale = np.max(np.abs(given.d_spring[0, p]))
        assert np.max(np.abs(given.d_spring[0, p] - fallback.d_spring[0, p])) < 1e-8 * scale


def test_several_sets_and_invalid_rows():
    values = {
        "mu0": np.array([0.6, 0.6, 0.6]),
        "a": np.array([0.01, -1.0, 0.012]),  # the second is outside the law's bounds
        "b": 0.013,
        "Dc": 8e-6,
        "k": 2e4,
    }
    model = ForwardModel("aging", DRIVE, T)
    sens = model.run_sensitivities(values, ["a", "Dc"], v_init=1e-6)
    assert list(sens.run.ok) == [True, False, True]
    assert np.isnan(sens.d_spring[1]).all() and np.isfinite(sens.d_spring[[0, 2]]).all()
    one = model.run_sensitivities({k: np.ravel(v)[-1] for k, v in values.items()}, ["a", "Dc"])
    np.testing.assert_allclose(one.d_spring[0], sens.d_spring[2], rtol=1e-12)
