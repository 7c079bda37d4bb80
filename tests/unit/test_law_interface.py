"""The law interface: a law declares itself once; definitions missing a part fail at once."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.errors import InputError
from calib.laws import (
    MODEL_II,
    FrictionLaw,
    HealingMeltingLaw,
    LawDefinitionError,
    ParameterSpec,
    PriorSpec,
    available_laws,
    get_law,
)
from calib.laws.registry import unregister


def test_the_base_cannot_be_instantiated():
    with pytest.raises(TypeError):
        FrictionLaw()
    with pytest.raises(TypeError):
        HealingMeltingLaw()


def test_steady_friction_is_sigma_theta_plus_beta_v():
    V = 0.3e-6
    F = MODEL_II.steady_friction({"tau": 2.0, "alpha": 1e6}, V)
    assert pytest.approx(0.1 / (1 + 1e6 * 2.0 * V) + 6e4 * V, rel=1e-12) == F


def test_a_law_missing_parts_fails_when_defined_naming_them():
    with pytest.raises(LawDefinitionError, match="'exponent'"):

        class NoExponent(HealingMeltingLaw):
            name = "no-exponent"
            title = "x"
            equation = "y"

    with pytest.raises(LawDefinitionError, match=r"'title'.*'equation'"):

        class NoTitle(HealingMeltingLaw):
            name = "no-title"
            exponent = 0.5

    assert "no-exponent" not in available_laws()


def test_a_fitted_parameter_needs_a_prior_and_sane_bounds():
    with pytest.raises(LawDefinitionError, match="needs a default prior"):
        ParameterSpec("x", "time", "a time")
    with pytest.raises(LawDefinitionError, match="bounds must have low < high"):
        ParameterSpec("x", "time", "a time", bounds=(1.0, 0.0), prior=PriorSpec("uniform", 0, 1))
    with pytest.raises(LawDefinitionError, match="quantity 'furlong'"):
        ParameterSpec("x", "furlong", "?", role="header")
    with pytest.raises(LawDefinitionError, match="'log-uniform' needs 0 < low"):
        ParameterSpec("x", "time", "t", scale="log", prior=PriorSpec("log-uniform", 0.0, 1.0))


def test_a_name_is_taken_once():
    with pytest.raises(LawDefinitionError, match="taken by"):

        class Impostor(HealingMeltingLaw):
            name = "II"
            title = "x"
            equation = "y"
            exponent = 3.0


def test_parameter_sets_fill_defaults_and_list_every_problem():
    ps = MODEL_II.parameter_set(tau=3.0)
    assert ps.tau == 3.0 and ps["alpha"] == 1e6 and ps.load == 0.1
    with pytest.raises(InputError, match=r"unknown parameter 'taux'.*alpha = -1"):
        MODEL_II.parameter_set(taux=1.0, alpha=-1.0)
    with pytest.raises(InputError, match=r"theta_M .* must exceed theta_m"):
        MODEL_II.parameter_set(theta_m=0.5, theta_M=0.4)


def test_specs_derive_the_sampled_coordinates():
    tau = MODEL_II.spec("tau")
    assert tau.sampled_name == "log10_tau" and tau.unit == "s"
    assert tau.from_sampled(tau.to_sampled(2.5)) == pytest.approx(2.5, rel=1e-15)
    assert [s.name for s in MODEL_II.fitted] == ["tau", "alpha"]
    assert {s.name for s in MODEL_II.header_parameters} >= {"load", "beta", "theta_M"}


def test_invalid_is_vectorised_over_parameter_sets():
    values = {
        "tau": np.array([1.0, 1.0]),
        "alpha": np.array([1e6, 1e6]),
        "theta_m": np.zeros(2),
        "theta_M": np.array([1.0, -0.1]),
    }
    assert list(MODEL_II.invalid(values)) == [False, True]


def test_laws_travel_to_worker_processes_by_name():
    import pickle

    assert pickle.loads(pickle.dumps(MODEL_II)) is MODEL_II
    assert get_law("model 2") is MODEL_II
    with pytest.raises(InputError, match="did you mean 'II'"):
        get_law("IIi")


def test_numerical_defaults_of_the_family_agree_with_closed_forms(request):
    """A law that declares only its exponent gets the family's numerical closed forms;
    for p = 1 they must reproduce model II's closed forms."""

    class Numerical(HealingMeltingLaw):
        name = "numerical-p1"
        title = "model II with numerical closed forms only"
        equation = "as model II"
        exponent = 1.0
        fit_by_default = False

    law = get_law("numerical-p1")
    request.addfinalizer(lambda: unregister("numerical-p1"))
    tau, alpha = 0.11667, 28.571
    assert law.hopf_velocity(tau, alpha) == pytest.approx(
        MODEL_II.hopf_velocity(tau, alpha), rel=1e-9
    )
    assert law.lyapunov_coefficient(tau, alpha) == pytest.approx(
        MODEL_II.lyapunov_coefficient(tau, alpha), rel=1e-6
    )
    p = MODEL_II.family_parameters({})
    assert law.k_max(p) == pytest.approx(MODEL_II.k_max(p), rel=1e-9)
    assert math.isnan(law.hopf_velocity(tau, 1.0))
