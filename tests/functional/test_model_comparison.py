"""The Bayes factor picks the model that made the data (seeded synthetic data)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from calib.analysis.phase import phase_point
from calib.fitting import FitSettings, run_fit
from calib.io import write_vc_table
from calib.laws import PAPER_PARAMETERS


def _table(path, law, direction, seed, noise=0.03):
    ks = np.geomspace(300.0, 6.0e4, 12)
    pts = [phase_point(law, PAPER_PARAMETERS, k) for k in ks]
    v = np.array([p.Vc_up if direction == "up" else p.Vc_down for p in pts])
    rng = np.random.default_rng(seed)
    vc = v * (1 + noise * rng.standard_normal(v.size))
    write_vc_table(
        path,
        ks,
        vc,
        noise * v,
        [direction] * ks.size,
        header={"load": "100 mN", "beta": "6e4 N*s/m", "theta_M": "1"},
    )
    return path


@pytest.mark.slow
@pytest.mark.parametrize("truth", ["I", "II"])
def test_bayes_factor_favours_the_true_model(truth, tmp_path):
    # upward sweeps: model II's hysteresis separates the laws (model I has none)
    data = _table(tmp_path / "data.csv", truth, "up", seed=21)
    out = run_fit([data], FitSettings(seed=4), out_dir=tmp_path / "fit")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["preferred_model"] == truth
    ln_b = summary["log_bayes_factor_II_vs_I"]
    assert (ln_b > 0) == (truth == "II")
    for law in ("I", "II"):
        assert summary["models"][law]["converged"]
    # the true model's posterior covers the true parameters
    p = summary["models"][truth]["parameters"]
    assert p["tau"]["q025"] <= PAPER_PARAMETERS.tau <= p["tau"]["q975"]
    assert p["alpha"]["q025"] <= PAPER_PARAMETERS.alpha <= p["alpha"]["q975"]
