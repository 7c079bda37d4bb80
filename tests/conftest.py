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
