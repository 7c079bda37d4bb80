"""posterior_<law>.nc: ArviZ's netCDF layout written without ArviZ, read back without it,
and the per-point ln L that az.loo needs adding up to the observable's ln L."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from calib.io.posterior import PosteriorDraws, read_posterior, write_posterior


def _draws(rng) -> PosteriorDraws:
    shape = (4, 25)
    return PosteriorDraws(
        groups={
            "posterior": {"tau": rng.lognormal(size=shape), "alpha": rng.normal(size=shape)},
            "sample_stats": {
                "lp": rng.normal(size=shape),
                "total_log_likelihood": rng.normal(size=shape),
            },
            "log_likelihood": {"critical_velocity": rng.normal(size=(*shape, 6))},
            "observed_data": {"critical_velocity": rng.normal(size=6)},
            "posterior_predictive": {"critical_velocity": rng.normal(size=(*shape, 6))},
        },
        sampler_coordinates=("log10_tau", "alpha"),
        attrs={"law": "II", "draw_thinning": 2, "fixed": json.dumps({"beta": 6e4})},
    )


def test_round_trip_without_arviz(tmp_path):
    draws = _draws(np.random.default_rng(1))
    path = write_posterior(tmp_path / "posterior_II.nc", draws)
    assert [p.name for p in tmp_path.iterdir()] == ["posterior_II.nc"]  # no temporary left
    back = read_posterior(path)
    assert back.sampler_coordinates == draws.sampler_coordinates
    assert back.attrs == draws.attrs
    assert set(back.groups) == set(draws.groups)
    for group, variables in draws.groups.items():
        assert set(back.groups[group]) == set(variables)
        for name, values in variables.items():
            np.testing.assert_array_equal(back.groups[group][name], values)


def test_arviz_reads_the_file_as_written(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az

    draws = _draws(np.random.default_rng(2))
    path = write_posterior(tmp_path / "posterior_II.nc", draws)
    data = az.from_netcdf(path)
    assert set(data.groups()) == set(draws.groups)
    assert data.posterior.sizes == {"chain": 4, "draw": 25}
    np.testing.assert_array_equal(data.posterior["tau"], draws.groups["posterior"]["tau"])
    assert data.log_likelihood["critical_velocity"].shape == (4, 25, 6)
    assert json.loads(data.posterior.attrs["sampler_coordinates"]) == ["log10_tau", "alpha"]
    memory = draws.to_arviz()
    np.testing.assert_array_equal(memory.posterior["alpha"], data.posterior["alpha"])
    assert "mean" in az.summary(data, var_names=["tau"]).columns


@pytest.mark.parametrize("censored", [False, True])
def test_pointwise_terms_add_up_to_the_log_likelihood(censored):
    from calib.laws import get_law
    from calib.observables.critical_velocity import CriticalVelocities

    law = get_law("II")
    k = np.array([1e3, 2e3, 3.5e3, 7e3, 1.4e4])
    vc = np.array([4.1e-7, 4.0e-7, 3.9e-7, 3.6e-7, 2.9e-7])
    lo = hi = None
    if censored:
        lo = np.array([np.nan, 3.8e-7, np.nan, 3.4e-7, np.nan])
        hi = np.array([np.nan, 4.2e-7, np.nan, 3.8e-7, np.nan])
    obs = CriticalVelocities(k, vc, None, np.zeros(5, bool), Vc_lo=lo, Vc_hi=hi)
    n = 3
    values = {s.name: np.full(n, s.default, float) for s in law.specs if s.default is not None}
    values |= {"tau": np.array([1.5, 2.0, 2.5]), "alpha": np.array([8e5, 1e6, 1.2e6])}
    values["noise"] = np.array([0.02, 0.05, 0.1])
    terms = obs.pointwise(law, values, "analytic")
    assert terms.log_likelihood.shape == terms.predicted.shape == terms.sigma.shape == (n, 5)
    np.testing.assert_allclose(
        terms.log_likelihood.sum(axis=1), obs.log_likelihood(law, values, "analytic"), rtol=1e-12
    )


def test_stop_start_pointwise_terms_add_up(monkeypatch):
    from calib.laws import get_law
    from calib.observables.stop_start import StopStartSpikes

    rng = np.random.default_rng(3)
    stops = np.geomspace(1.0, 100.0, 6)
    obs = StopStartSpikes(stops, rng.normal(1e-3, 1e-4, 6), np.full(6, 5e-5), 3.5e3, V=1e-7)
    predicted = rng.normal(1e-3, 1e-4, (4, 6))
    monkeypatch.setattr(StopStartSpikes, "predict", lambda self, law, values, stage: predicted)
    law = get_law("II")
    terms = obs.pointwise(law, {}, "simulation")
    assert terms.log_likelihood.shape == (4, 6)
    np.testing.assert_allclose(
        terms.log_likelihood.sum(axis=1), obs.log_likelihood(law, {}, "simulation"), rtol=1e-12
    )
    no_errors = StopStartSpikes(stops, obs.spike, None, 3.5e3, V=1e-7)
    assert no_errors.pointwise(law, {}, "simulation") is None
