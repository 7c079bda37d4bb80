"""The dry rate-and-state laws as plugins of the law interface: keys, parameters,
closed forms (steady state, linearisation, k_c and the period at k_c)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from calib.errors import InputError
from calib.laws import LawDefinitionError, RateStateLaw, available_laws, get_law, state_rate
from calib.laws.rate_state import critical_stiffness_numeric
from calib.units import SI_UNITS

LAWS = ["aging", "slip", "prz", "nagata"]
ONE = {"mu0": 0.6, "a": 0.005, "b": 0.01, "Dc": 1e-5, "k": 1e3, "c": 0.8}


def values_for(law, **more):
    names = {s.name for s in law.specs}
    out = {k: v for k, v in ONE.items() if k in names}
    for i in range(1, law.states):
        out[f"b{i + 1}"] = 0.004 * (i + 1)
        out[f"Dc{i + 1}"] = 1e-5 * 10**i
    return law.parameter_set(out | more)


def test_the_four_laws_are_registered_in_the_family():
    assert set(LAWS) <= set(available_laws())
    for name in LAWS:
        law = get_law(name)
        assert isinstance(law, RateStateLaw) and law.family == "rate-state"
        assert law.observables == frozenset({"friction_record"})
    assert [get_law(n).fit_by_default for n in LAWS] == [True, True, False, False]


def test_keys_with_states_and_one_instance_per_key():
    two = get_law("aging", states=2)
    assert two.key == "aging-2sv" and two.states == 2
    assert get_law("aging-2sv") is two and get_law("Aging-2SV") is two
    assert get_law("dieterich-2sv") is two  # an alias with a state count
    assert get_law("aging") is get_law("aging", states=1)
    assert get_law("aging").key == "aging"
    assert pickle.loads(pickle.dumps(two)) is two
    assert two.with_states(3) is get_law("aging-3sv")


def test_bad_state_counts_are_refused():
    with pytest.raises(InputError, match="states must be between 1 and 8"):
        get_law("slip", states=0)
    with pytest.raises(InputError, match="whole number"):
        get_law("slip", states=1.5)


def test_specs_expand_per_state_with_issue_12_names():
    assert [s.name for s in get_law("aging").specs] == [
        "mu0", "a", "b", "Dc", "v0", "k", "eta", "mass"
    ]  # fmt: skip
    assert [s.name for s in get_law("nagata-2sv").specs] == [
        "mu0", "a", "b", "Dc", "b2", "Dc2", "c", "v0", "k", "eta", "mass"
    ]  # fmt: skip
    law = get_law("prz-3sv")
    assert [s.name for s in law.fitted] == ["mu0", "a", "b", "Dc", "b2", "Dc2", "b3", "Dc3"]
    assert "state variable 3" in law.spec("Dc3").description
    units = {s.name: s.unit for s in law.specs}
    assert units["Dc"] == "m" and units["k"] == "1/m" and units["v0"] == "m/s"
    assert units["eta"] == SI_UNITS["damping"] == "s/m"
    assert units["mass"] == SI_UNITS["inertia"] == "s^2/m"
    assert law.spec("v0").default == 1e-6 and law.spec("eta").default == 0.0
    assert {s.name for s in law.header_parameters} == {"v0", "k", "eta", "mass"}


def test_priors_cover_laboratory_values():
    law = get_law("nagata")
    a, dc, mu0 = law.spec("a").prior, law.spec("Dc").prior, law.spec("mu0").prior
    assert (a.low, a.high) == (1e-5, 0.1) and law.spec("a").scale == "log"
    assert (dc.low, dc.high) == (1e-7, 1e-3) and law.spec("Dc").scale == "log"
    assert (mu0.low, mu0.high) == (0.0, 1.5)
    assert law.spec("c").prior.dist == "uniform"


def test_k_is_required_and_problems_are_listed_together():
    law = get_law("aging")
    with pytest.raises(InputError, match=r"'k' of law aging needs a value"):
        law.parameter_set({"a": 0.01})
    with pytest.raises(InputError, match=r"unknown parameter 'b2'.*Dc = -1"):
        law.parameter_set({"k": 1.0, "b2": 0.01, "Dc": -1.0})


@pytest.mark.parametrize("name", LAWS)
@pytest.mark.parametrize("states", [1, 2])
def test_steady_state_closed_form(name, states):
    law = get_law(name, states=states)
    values = values_for(law)
    V = np.array([1e-8, 1e-6, 3e-4])
    b_total = sum(values[law.state_name("b", i)] for i in range(states))
    expected = 0.6 + (0.005 - b_total) * np.log(V / 1e-6)
    np.testing.assert_allclose(law.steady_friction(values, V), expected, rtol=0, atol=1e-14)
    for i in range(states):
        dc = values[law.state_name("Dc", i)]
        theta = law.steady_state_theta(values, V, i)
        np.testing.assert_allclose(theta, law.theta_scale * dc / V, rtol=1e-15)
        extra = float(law.state_extra(values, i))
        for v, th in zip(V, theta, strict=True):
            # the state rate vanishes at steady state (also the compiled one)
            assert abs(law.state_rate(v, th, dc, extra, 0.0)) < 1e-12 * v / dc
            assert abs(law.state_rate.cfunc.ctypes(v, th, dc, extra, 0.0)) < 1e-12 * v / dc


@pytest.mark.parametrize("name", LAWS)
def test_closed_form_linearisation_agrees_with_the_numerical_default(name):
    law = get_law(name)
    values = values_for(law)
    for V in (1e-7, 1e-5):
        closed = law.linearisation(values, V)
        numeric = RateStateLaw.linearisation(law, values, V)
        np.testing.assert_allclose(numeric, closed, rtol=1e-8, atol=1e-9)


def test_one_state_k_c_is_b_minus_a_over_dc():
    for name in ("aging", "slip", "prz"):
        law = get_law(name)
        assert law.critical_stiffness(values_for(law)) == pytest.approx(500.0, rel=1e-12)
        # the period at the boundary: 2 pi (Dc/v) sqrt(a/(b - a))
        V = 2e-6
        assert law.boundary_period(values_for(law), V) == pytest.approx(
            2 * math.pi * 1e-5 / V * math.sqrt(0.005 / 0.005), rel=1e-12
        )
    nagata = get_law("nagata")
    assert nagata.critical_stiffness(values_for(nagata)) == pytest.approx(500.0 / 1.8, rel=1e-12)
    strengthening = values_for(get_law("aging"), a=0.02)
    assert get_law("aging").critical_stiffness(strengthening) == 0.0
    assert math.isnan(get_law("aging").boundary_period(strengthening))


@pytest.mark.parametrize("name", LAWS)
@pytest.mark.parametrize("extra", [{}, {"eta": 20.0}, {"mass": 300.0}, {"eta": 50, "mass": 80}])
def test_one_state_closed_form_agrees_with_the_stability_matrix(name, extra):
    """The closed form (Rice & Ruina 1983 with damping and mass) against the largest k
    where the leading eigenvalue of the linearised system crosses zero."""
    law = get_law(name)
    values = values_for(law, **extra)
    for V in (1e-6, 3e-5):
        kc = law.critical_stiffness(values, V)
        assert kc > 0
        assert critical_stiffness_numeric(law, values, V) == pytest.approx(kc, rel=1e-9)
        lead = law.stability_eigenvalues(values, V, kc)[0]
        assert abs(lead.real) < 1e-9 * abs(lead.imag)
        assert 2 * math.pi / abs(lead.imag) == pytest.approx(
            law.boundary_period(values, V), rel=1e-9
        )
    if "mass" in extra and "eta" not in extra and name != "nagata":
        # Rice & Ruina (1983): k_c = (b - a)/Dc [1 + mass v^2/(a Dc)]
        V = 3e-5
        expected = 0.005 / 1e-5 * (1 + extra["mass"] * V * V / (0.005 * 1e-5))
        assert law.critical_stiffness(values, V) == pytest.approx(expected, rel=1e-12)


def test_two_state_k_c_against_routh_hurwitz():
    """Two aging state variables: the characteristic polynomial of the quasi-static
    system is cubic, c3 s^3 + c2 s^2 + c1 s + c0 with coefficients affine in k; the
    boundary c2 c1 = c3 c0 is a quadratic in k (Gu et al. 1984), solved here."""
    law = get_law("aging-2sv")
    a, b1, b2, L1, L2, V = 0.01, 0.012, 0.006, 1e-5, 1e-4, 1e-6
    values = law.parameter_set({"a": a, "b": b1, "Dc": L1, "b2": b2, "Dc2": L2, "k": 1.0})
    l1, l2 = V / L1, V / L2
    # (s + l1)(s + l2)(a s + k V) - s (b1 l1 (s + l2) + b2 l2 (s + l1)) = 0
    c3 = (a, 0.0)
    c2 = (a * (l1 + l2) - b1 * l1 - b2 * l2, V)  # (value at k = 0, coefficient of k)
    c1 = (a * l1 * l2 - (b1 + b2) * l1 * l2, V * (l1 + l2))
    c0 = (0.0, V * l1 * l2)
    # (c2_0 + c2_1 k)(c1_0 + c1_1 k) - c3 (c0_1 k) = 0
    A = c2[1] * c1[1]
    B = c2[0] * c1[1] + c2[1] * c1[0] - c3[0] * c0[1]
    C = c2[0] * c1[0]
    roots = np.roots([A, B, C])
    kc = float(max(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0))
    assert law.critical_stiffness(values, V) == pytest.approx(kc, rel=1e-9)
    assert law.stability_eigenvalues(values, V, 1.01 * kc)[0].real < 0
    assert law.stability_eigenvalues(values, V, 0.99 * kc)[0].real > 0
    # with b2 = 0 the second state variable does not matter: the one-state closed form
    one = law.parameter_set(dict(values) | {"b2": 1e-8})
    assert law.critical_stiffness(one, V) == pytest.approx((b1 - a) / L1, rel=1e-5)


@pytest.mark.parametrize("name", ["aging", "slip", "prz", "nagata"])
def test_healing_closed_forms_solve_the_state_equation(name):
    """theta(t) at constant imposed v: d theta/dt from the closed form (differences)
    equals theta times the law's d ln theta/dt (its own rate, a separate function)."""
    law = get_law(name)
    values = values_for(law)
    dc = values["Dc"]
    extra = float(law.state_extra(values, 0))
    t = np.linspace(0.0, 30.0, 301)
    for v, theta0 in ((1e-6, 3.0), (1e-6, 40.0), (4e-6, 10.0), (0.0, 5.0)):
        th = law.healing_theta(values, theta0, v, t)
        assert th[0] == pytest.approx(theta0, rel=1e-14)
        h = 1e-4
        dth = (
            law.healing_theta(values, theta0, v, t + h)
            - law.healing_theta(values, theta0, v, np.maximum(t - h, 0.0))
        ) / (t + h - np.maximum(t - h, 0.0))
        if name == "nagata":
            # imposed v: dmu/dt = b d ln theta/dt, so G = (1/th - v/Dc)/(1 + c)
            G = np.array([law.state_rate(v, x, dc, 0.0, 0.0) for x in th]) / (1 + values["c"])
        else:
            G = np.array([law.state_rate(v, x, dc, extra, 0.0) for x in th])
        np.testing.assert_allclose(dth[1:], (th * G)[1:], rtol=1e-6, atol=1e-9)


def test_a_law_without_its_state_rate_fails_when_defined():
    with pytest.raises(LawDefinitionError, match="'state_rate'"):

        class NoRate(RateStateLaw):
            name = "no-rate"
            title = "x"
            equation = "y"

    with pytest.raises(TypeError, match=r"must take \(v, theta, Dc, extra, dmu_dt\)"):

        @state_rate
        def two_arguments(v, theta):
            return 0.0

    assert "no-rate" not in available_laws()
