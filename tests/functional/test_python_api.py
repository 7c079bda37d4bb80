"""The Python API as a notebook user meets it: ``import calib`` exposes the laws and the
result types; a saved fit reads back with its samples and chains (emcee-style access),
predicts with a posterior band, converts to ArviZ, and reports into another folder.

The fits are the session fixtures of tests/conftest.py (short chains, REPORT_FIT)."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

import calib
from calib.errors import InputError
from calib.results import FitResult, ResultsError


def test_import_calib_exposes_laws_and_types_lazily():
    code = (
        "import sys, json, calib\n"
        "loaded = [m for m in ('calib.laws', 'calib.fitting', 'numpy') if m in sys.modules]\n"
        "law = calib.laws.get_law('aging')\n"
        "names = [calib.FitResult.__name__, calib.FitSettings.__name__,\n"
        "         calib.get_law('aging').key]\n"
        "print(json.dumps({'loaded': loaded, 'names': names, 'all': sorted(calib.__all__)}))\n"
    )  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    found = json.loads(out.stdout)
    assert found["loaded"] == []  # import calib loads neither the laws, the fit nor numpy
    assert found["names"] == ["FitResult", "FitSettings", "aging"]
    assert {"FitResult", "FitSettings", "get_law", "laws", "fit", "report"} <= set(found["all"])
    with pytest.raises(AttributeError):
        calib.no_such_thing  # noqa: B018


def test_fit_passes_columns_and_format_on(monkeypatch):
    import calib.fitting

    seen = {}

    def fake_fit(files, settings, **kwargs):
        seen.update(kwargs, files=files, models=settings.models)
        return "result"

    monkeypatch.setattr(calib.fitting, "fit", fake_fit)
    out = calib.fit("x.csv", ["aging"], columns="mu=friction", format="lab-text", posterior=False)
    assert out == "result"
    assert seen["columns"] == "mu=friction" and seen["format"] == "lab-text"
    assert seen["files"] == ["x.csv"] and seen["models"] == ("aging",)


@pytest.fixture(scope="module")
def saved(fitted_vc):
    return FitResult.read(fitted_vc)


def test_reload_keeps_samples_and_chains(fitted_vc, saved):
    assert saved.directory == fitted_vc
    assert FitResult.read(fitted_vc / "summary.json").posterior_samples == {}  # the file alone
    for key in saved.models:
        samples = saved.posterior_samples[key]
        header = (fitted_vc / f"samples_{key}.csv").read_text().splitlines()[0].split(",")
        names = [h.split(" [")[0] for h in header if h != "log_likelihood"]
        assert list(samples) == names
        n = len((fitted_vc / f"samples_{key}.csv").read_text().splitlines()) - 1
        assert all(v.shape == (n,) for v in samples.values())

        chain = saved.get_chain(key)
        n_steps, n_walkers, n_dim = chain.shape
        assert n_walkers == 8 and n_dim == len(names) == len(saved.chain_coordinates(key))
        assert saved.get_chain(key, discard=10, thin=3).shape == (
            len(range(12, n_steps, 3)),
            8,
            n_dim,
        )
        flat = saved.get_chain(key, discard=10, flat=True)
        np.testing.assert_array_equal(flat, chain[10:].reshape(-1, n_dim))
        assert saved.get_log_prob(key).shape == (n_steps, n_walkers)
        second = saved.get_chain(key, ensemble=1)
        assert second.shape[1:] == (n_walkers, n_dim) and not np.array_equal(second, chain)
        with pytest.raises(ResultsError, match="no group"):
            saved.get_chain(key, ensemble=2)
        # the physical draws are the sampler's coordinates through each parameter's scale
        draws = saved.posterior_draws[key]
        for name, coord in zip(names, saved.chain_coordinates(key), strict=True):
            assert coord in (name, f"log10_{name}")
            assert np.all(np.isfinite(draws.groups["posterior"][name]))


def test_get_chain_needs_a_directory(saved):
    in_memory = saved.replace(directory=None)
    with pytest.raises(ResultsError, match="out_dir"):
        in_memory.get_chain(saved.preferred())
    with pytest.raises(ResultsError, match="no law"):
        saved.get_chain("no-such-law")


def test_predict_band_holds_the_best_fit(saved):
    key = saved.preferred()
    k = np.geomspace(1e3, 2e4, 7)
    for direction in ("up", "down"):
        p = saved.predict(key, k=k, direction=direction, draws=60)
        assert p.x.shape == p.best.shape == p.lower.shape == (7,)
        assert p.draws.shape == (60, 7)
        assert np.all(p.lower <= p.median) and np.all(p.median <= p.upper)
        assert np.all(p.lower <= p.best) and np.all(p.best <= p.upper)
    # V_c(up) >= V_c(down) = V_H at the best fit, as each law says
    up, down = (saved.predict(key, k=k, direction=d, draws=10).best for d in ("up", "down"))
    assert np.all(up >= down * (1 - 1e-6))
    with pytest.raises(InputError, match="not fitted to a friction record"):
        saved.predict(key, t=[0.0, 1.0])
    with pytest.raises(InputError, match="give k="):
        saved.predict(key)


def test_predict_a_friction_record_at_other_times(fitted_record):
    import pandas as pd

    saved = FitResult.read(fitted_record)
    curves = pd.read_csv(fitted_record / "record_1.csv")
    t = curves["t [s]"].to_numpy()
    for key in saved.models:
        # at the data's own times: the best-fit curve the fit saved, and a band around it
        p = saved.predict(key, t=t, draws=40)
        np.testing.assert_allclose(p.best, curves[f"{key} best"], rtol=0, atol=1e-9)
        assert np.all(p.lower <= p.upper) and p.draws.shape[1] == t.size
        inside = (p.lower - 1e-9 <= p.best) & (p.best <= p.upper + 1e-9)
        assert inside.mean() > 0.9
        # at other times in the window: finer sampling, the same curve where they meet
        fine = np.linspace(0.0, t[-1], 2 * t.size)
        q = saved.predict(key, t=fine, draws=10)
        assert q.best.shape == fine.shape and np.all(np.isfinite(q.best))
        assert q.best[0] == pytest.approx(p.best[0], abs=1e-9)
    with pytest.raises(InputError, match="must lie in the window"):
        saved.predict(next(iter(saved.models)), t=[0.0, t[-1] + 10.0])
    with pytest.raises(InputError, match=r"give k= .* or t="):
        saved.predict(next(iter(saved.models)), k=[1e3], t=[0.0])


def test_to_arviz_and_the_netcdf_file(fitted_vc, saved):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az

    key = saved.preferred()
    data = saved.to_arviz(key)
    groups = set(data.groups())
    assert {"posterior", "sample_stats", "log_likelihood", "observed_data"} <= groups
    assert "posterior_predictive" in groups
    post = data.posterior
    assert post.sizes["chain"] == 2 * 8  # two ensembles of 8 walkers
    assert post.sizes["draw"] >= 10
    assert set(saved.models[key].parameters) <= set(post.data_vars)
    n_points = saved.files[0].n_rows
    assert data.log_likelihood["critical_velocity"].shape[-1] == n_points
    assert data.observed_data["critical_velocity"].shape == (n_points,)
    # the sum of the pointwise terms is the ln L the sampler saw
    total = data.log_likelihood["critical_velocity"].sum("critical_velocity_dim_0")
    np.testing.assert_allclose(
        total, data.sample_stats["total_log_likelihood"], rtol=1e-9, atol=1e-9
    )
    summary = az.summary(data, var_names=list(saved.models[key].parameters))
    assert {"mean", "sd", "r_hat", "ess_bulk"} <= set(summary.columns)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # short chains: Pareto k warnings
        loo = az.loo(data)
    assert np.isfinite(loo.elpd_loo)
    on_disk = az.from_netcdf(fitted_vc / f"posterior_{key}.nc")
    np.testing.assert_array_equal(
        on_disk.posterior[next(iter(saved.models[key].parameters))],
        post[next(iter(saved.models[key].parameters))],
    )
    # the in-memory result of a fit and its reload agree
    fresh = saved.posterior_draws[key]
    assert fresh.n_chains == post.sizes["chain"] and fresh.n_draws == post.sizes["draw"]


def test_repr_html_is_tables(saved):
    html = saved._repr_html_()
    assert "<pre>" not in html
    assert html.count("<table>") >= 3
    for caption in ("Parameters", "Evidence", "Checks"):
        assert f"<b>{caption}</b>" in html
    for key in saved.models:
        assert f"<td>{key}</td>" in html


def test_report_of_a_directory_into_another(fitted_vc, saved, tmp_path):
    before = (fitted_vc / "report.html").stat().st_mtime_ns
    out = tmp_path / "elsewhere"
    calib.report(fitted_vc, out)
    assert (out / "report.html").is_file() and (out / "report.md").is_file()
    assert (out / "summary.json").read_text() == (fitted_vc / "summary.json").read_text()
    assert (fitted_vc / "report.html").stat().st_mtime_ns == before
    # a result read from a directory brings its saved arrays along
    second = tmp_path / "second"
    calib.report(saved, second)
    assert (second / f"samples_{saved.preferred()}.csv").is_file()


def test_joint_fit_has_each_kind_pointwise(fitted_stop_start):
    """V_c and stop-start data together: one pointwise variable each, adding up to ln L."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az

    saved = FitResult.read(fitted_stop_start)
    data = saved.to_arviz(saved.preferred())
    names = set(data.log_likelihood.data_vars)
    assert names == {"critical_velocity", "stop_start"}
    total = sum(data.log_likelihood[n].sum(f"{n}_dim_0") for n in names)
    stats = data.sample_stats["total_log_likelihood"]
    np.testing.assert_allclose(total, stats, rtol=1e-9, atol=1e-9)
    assert data.observed_data["stop_start"].shape == (saved.files[1].n_rows,)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert np.isfinite(az.loo(data, var_name="stop_start").elpd_loo)
