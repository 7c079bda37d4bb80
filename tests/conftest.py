"""Shared pytest configuration: the ``--run-slow`` switch and common fixtures."""

from __future__ import annotations

import os

import matplotlib
import numpy as np
import pytest
from hypothesis import settings

# CI runs the property-based tests with a fixed seed sequence (reproducible verdicts);
# locally they explore new examples each run
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_addoption(parser):
    parser.addoption(
        "--run-slow",
        action="store_true",
        default=False,
        help="also run the slow statistical studies (CI passes this)",
    )


def pytest_collection_modifyitems(config, items):
    if config.getoption("--run-slow"):
        return
    skip = pytest.mark.skip(reason="slow statistical study: pass --run-slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator; tests never seed globally."""
    return np.random.default_rng(20261213)


# ----------------------------------------------------------------------------------------
# real fit output for the report tests: `calib fit` (the command line, so the report is
# the one a fresh fit writes) on the shipped data with small sampler settings, run once
# per session and only when a test asks for it


REPORT_DATA = os.path.join(os.path.dirname(os.path.dirname(__file__)), "data")
#: small sampler settings: enough for every part of the output, not for convergence
REPORT_FIT = ("--walkers", "8", "--max-steps", "600", "--temperatures", "4", "--seed", "3")


def _report_fit(tmp_path_factory, name: str, files: list[str], *options: str):
    import warnings

    from calib.cli import main

    out = tmp_path_factory.mktemp("fitted") / name
    paths = [os.path.join(REPORT_DATA, f) for f in files]
    # the fit's own warnings (non-convergence, k >= k_max) are expected here
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(["fit", *paths, "--out", str(out), "--quiet", *REPORT_FIT, *options])
    assert code == 0, f"calib fit {files} failed with exit status {code}"
    return out


@pytest.fixture(scope="session")
def fitted_vc(tmp_path_factory):
    """Results directory of a fresh ``calib fit data/hexadecane.csv`` (estimators,
    posteriors, evidence, report), laws I and II."""
    return _report_fit(tmp_path_factory, "hexadecane", ["hexadecane.csv"])


@pytest.fixture(scope="session")
def fitted_estimators(tmp_path_factory):
    """Results directory of an estimators-only fit (--no-posterior) of data/hexadecane.csv."""
    return _report_fit(tmp_path_factory, "estimators", ["hexadecane.csv"], "--no-posterior")


@pytest.fixture(scope="session")
def fitted_stop_start(tmp_path_factory):
    """Results directory of a fit of data/hexadecane.csv with data/hexadecane_stopstart.csv."""
    return _report_fit(
        tmp_path_factory, "stopstart", ["hexadecane.csv", "hexadecane_stopstart.csv"]
    )


#: the record of `fitted_record`: steady sliding at 1 µm/s, a step up to 3 µm/s, one back
RECORD_SIMULATION = (
    "--model",
    "aging",
    "--k",
    "0.02 1/um",
    "--mu0",
    "0.6",
    "--a",
    "0.01",
    "--b",
    "0.013",
    "--Dc",
    "8 um",
    "--v0",
    "1 um/s",
    "--drive",
    "1 um/s:10 s,3 um/s:20 s,1 um/s:25 s",
    "--dt",
    "0.25 s",
)


@pytest.fixture(scope="session")
def fitted_record(tmp_path_factory):
    """Results directory of ``calib fit`` (posterior on, short chains) of a synthetic
    friction record with two velocity steps, laws aging and slip.

    The record is simulated by ``calib simulate`` (aging law) and written again with
    seeded white noise of 3e-4 in mu; what the report tests check is the report against
    the fit's own output, not the physics (tests/functional/test_record_fit.py does that).
    """
    import pandas as pd

    from calib.cli import main
    from calib.io.writers import write_friction_record

    folder = tmp_path_factory.mktemp("record")
    clean = folder / "clean.csv"
    assert main(["simulate", *RECORD_SIMULATION, "--out", str(clean)]) == 0
    frame = pd.read_csv(clean, comment="#")
    noise = np.random.default_rng(20261215).normal(0.0, 3e-4, len(frame))
    path = write_friction_record(
        folder / "velocity_steps.csv",
        frame["t [s]"].to_numpy(float),
        frame["load_point_displacement [um]"].to_numpy(float) * 1e-6,
        frame["mu"].to_numpy(float) + noise,
        header={
            "kind": "friction_record",
            "source": "synthetic (calib simulate) + noise",
            "k": "0.02 1/um",
        },
        units={"load_point_displacement": "um"},
        digits={"mu": 9, "t": 10, "load_point_displacement": 10},
    )
    return _report_fit(
        tmp_path_factory,
        "record",
        [str(path)],
        "--model",
        "aging,slip",
        "--walkers",
        "16",
        "--max-steps",
        "100",
    )
