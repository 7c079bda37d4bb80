"""--workers and --scheduler change where the work runs, never the results (the default,
--workers auto, runs the two laws side by side on a machine with two CPUs).

The laws run side by side (one per worker); every diagnostic is computed from the
chains in the parent process, so nothing is lost in a worker (the emulator's off-table
count used to read 0 under --workers because it was counted inside the likelihood).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from calib.cli import main
from calib.results import FitResult

DATA = Path(__file__).resolve().parents[2] / "data" / "hexadecane.csv"
SMALL = ["--walkers", "8", "--max-steps", "600", "--temperatures", "4", "--seed", "7", "--quiet"]


def _fit(out: Path, *extra: str) -> FitResult:
    assert main(["fit", str(DATA), "--out", str(out), *SMALL, *extra]) == 0
    return FitResult.read(out / "summary.json")


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return out, _fit(out, "--workers", "1")


@pytest.mark.parametrize(
    "where",
    [("--workers", "2"), ("--scheduler", "local"), ()],
    ids=["workers", "dask-local", "default-auto"],
)
def test_parallel_runs_give_the_serial_samples_and_diagnostics(serial, tmp_path, where):
    serial_out, serial_result = serial
    result = _fit(tmp_path, *where)
    for law in ("I", "II"):
        a = (serial_out / f"samples_{law}.csv").read_bytes()
        b = (tmp_path / f"samples_{law}.csv").read_bytes()
        assert a == b, f"samples of law {law} differ"
        sm, pm = serial_result.models[law], result.models[law]
        assert sm.log_evidence == pm.log_evidence
        assert (
            sm.diagnostics.emulator_points_outside_table
            == pm.diagnostics.emulator_points_outside_table
        )
        assert sm.diagnostics.extra["convergence"] == pm.diagnostics.extra["convergence"]
        assert sm.converged == pm.converged
    assert serial_result.bayes_factors == result.bayes_factors
    assert serial_result.warnings == result.warnings
    # in the laws' order, whichever finished first
    assert list(serial_result.models) == list(result.models)
    predictive = [d / "predictive.csv" for d in (serial_out, tmp_path)]
    assert predictive[0].read_bytes() == predictive[1].read_bytes()
