"""A complete, made-up results directory, for tests and for previewing the report.

The numbers are plausible in size and shape (SI units throughout) but come from no
fit: :func:`write_example_results` writes exactly the layout that ``calib fit``
writes (see :mod:`calib.reporting.results`), optionally without some parts, so that the
report layer can be exercised on its own.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from calib import __version__
from calib.atomic import write_json_atomic

__all__ = ["write_example_results"]

_TRUE = {"I": {"tau": 2.0, "alpha": 1.1e6}, "II": {"tau": 1.6, "alpha": 1.4e6}}


def _vc(k: np.ndarray, model: str, direction: str) -> np.ndarray:
    """A made-up V_c(k) [m/s], decreasing like k^-0.8, lower on the way down."""
    scale = 1.0 if model == "II" else 1.15
    return scale * 2e-6 * (k / 1e3) ** -0.8 * (1.0 if direction == "up" else 0.8)


def write_example_results(
    directory: str | Path,
    *,
    lubricant: str = "hexadecane",
    models: bool = True,
    stop_start: bool = True,
    chains: bool = True,
    converged: bool = True,
    seed: int = 7,
) -> Path:
    """Write a made-up results directory and return its path.

    Parameters
    ----------
    directory : path-like
        Created if absent.
    lubricant : str
        The ``lubricant`` header value of the data (any text).
    models : bool
        Include posteriors, evidence, samples, predictive bands (and chains).
    stop_start : bool
        Include a stop-start table, its fit and its estimates.
    chains : bool
        Include ``chains.h5`` (only with ``models``).
    converged : bool
        Whether model II's chain is marked as converged.
    seed : int
        Seed of the made-up noise.
    """
    rng = np.random.default_rng(seed)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "data").mkdir(exist_ok=True)

    k = np.geomspace(500.0, 2e4, 8)
    rows = []
    for direction in ("up", "down"):
        vc = _vc(k, "II", direction) * (1 + 0.05 * rng.standard_normal(k.size))
        rows += [(ki, vi, 0.06 * vi, direction) for ki, vi in zip(k, vc, strict=True)]
    vc_table = pd.DataFrame(rows, columns=["k [N/m]", "Vc [m/s]", "Vc_err [m/s]", "direction"])
    vc_table.to_csv(directory / "data" / "data_0.csv", index=False)
    files: list[dict[str, Any]] = [
        {
            "path": "data/hexadecane.csv",
            "sha256": hashlib.sha256(b"vc table").hexdigest(),
            "kind": "vc_table",
            "n_rows": len(vc_table),
            "metadata": {
                "lubricant": {"value": lubricant, "error": None, "raw": lubricant, "unit": None},
                "load": {"value": 0.1, "error": 0.005, "raw": "100 +- 5 mN", "unit": "N"},
                "temperature": {"value": 298.15, "error": None, "raw": "25 degC", "unit": "K"},
            },
            "si_copy": "data/data_0.csv",
        }
    ]
    estimates: dict[str, Any] = {}
    for model, true in _TRUE.items():
        analytic = {
            "tau": {"value": true["tau"] * 0.93, "stderr": 0.08},
            "alpha": {"value": true["alpha"] * 1.05, "stderr": 6e4},
            "chi2": 14.2,
            "n_points": len(vc_table),
            "aic": 18.2,
            "bic": 19.7,
            "ci95": {
                "tau": [true["tau"] * 0.93 - 0.16, true["tau"] * 0.93 + 0.16],
                "alpha": [true["alpha"] * 1.05 - 1.2e5, true["alpha"] * 1.05 + 1.2e5],
            },
            "flagged": [],
        }
        simulation = {
            "tau": {"value": true["tau"], "stderr": 0.07},
            "alpha": {"value": true["alpha"], "stderr": 5e4},
            "chi2": 12.9,
            "n_points": len(vc_table),
            "aic": 16.9,
            "bic": 18.4,
            "ci95": {
                "tau": [true["tau"] - 0.14, true["tau"] + 0.14],
                "alpha": [true["alpha"] - 1e5, true["alpha"] + 1e5],
            },
            "flagged": [],
        }
        estimates[model] = {
            "analytic": analytic,
            "simulation": simulation,
            "shift": {"tau": 1 / 0.93 - 1, "alpha": 1 / 1.05 - 1},
        }
    estimates["power_law"] = {
        "gamma": {"value": -0.81, "stderr": 0.03, "ci95": [-0.87, -0.75]},
        "k_range": [float(k[0]), float(k[-1])],
        "local_exponents": {"I": -0.78, "II": -0.80},
    }

    if stop_start:
        stop_time = np.geomspace(0.5, 200.0, 9)
        spike = 4e-3 * np.clip(np.log(stop_time / 1.2), 0, None) + 1e-4 * rng.standard_normal(9)
        ss = pd.DataFrame(
            {"stop_time [s]": stop_time, "spike [N]": spike, "spike_err [N]": np.full(9, 3e-4)}
        )
        ss.to_csv(directory / "data" / "data_1.csv", index=False)
        files.append(
            {
                "path": "data/stop_start.csv",
                "sha256": hashlib.sha256(b"stop start").hexdigest(),
                "kind": "stop_start",
                "n_rows": len(ss),
                "metadata": {
                    "lubricant": {
                        "value": lubricant,
                        "error": None,
                        "raw": lubricant,
                        "unit": None,
                    },
                    "k": {"value": 3500.0, "error": None, "raw": "3.5 kN/m", "unit": "N/m"},
                },
                "si_copy": "data/data_1.csv",
            }
        )
        grid = np.geomspace(0.3, 300.0, 60)
        pd.DataFrame(
            {
                "stop_time [s]": grid,
                "spike_I [N]": 4.2e-3 * np.clip(np.log(grid / 1.0), 0, None),
                "spike_II [N]": 4e-3 * np.clip(np.log(grid / 1.2), 0, None),
            }
        ).to_csv(directory / "stop_start_fit.csv", index=False)
        estimates["stop_start"] = {
            "onset_time": {"value": 1.2, "stderr": 0.1},
            "tau_from_tstar": {"value": 1.7, "stderr": 0.15},
            "tau_simulation": {"value": 1.62, "stderr": 0.12},
        }

    summary: dict[str, Any] = {
        "calib_version": __version__,
        "command": f"calib fit data/hexadecane.csv --seed {seed}",
        "seed": seed,
        "created": "2026-01-15T10:20:30+00:00",
        "files": files,
        "warnings": [
            f"data/hexadecane.csv: lubricant {lubricant!r} is not in the table of known fluids"
        ],
        "settings": {"sampler": {"n_walkers": 32, "n_steps": 400}, "temperatures": 12},
        "estimates": estimates,
    }

    (directory / "chains.h5").unlink(missing_ok=True)
    if models:
        k_grid = np.geomspace(400.0, 2.5e4, 40)
        predictive = {"k [N/m]": k_grid}
        model_nodes = {}
        beta = np.concatenate([[0.0], np.geomspace(1e-4, 1.0, 11)])
        for model, true in _TRUE.items():
            for direction in ("up", "down"):
                median = _vc(k_grid, model, direction)
                stem = f"Vc_{direction}_{model}"
                predictive[f"{stem}_median [m/s]"] = median
                predictive[f"{stem}_q025 [m/s]"] = median * 0.88
                predictive[f"{stem}_q975 [m/s]"] = median * 1.12
                predictive[f"{stem}_analytic [m/s]"] = median * 1.04
            n = 4000
            tau = true["tau"] + 0.07 * rng.standard_normal(n)
            alpha = true["alpha"] + 5e4 * (
                0.6 * (tau - true["tau"]) / 0.07 + 0.8 * rng.standard_normal(n)
            )
            sigma_rel = np.abs(0.05 + 0.01 * rng.standard_normal(n))
            log_like = -20.0 - 0.5 * rng.chisquare(3, n)
            pd.DataFrame(
                {
                    "tau [s]": tau,
                    "alpha [1/m]": alpha,
                    "sigma_rel": sigma_rel,
                    "log_likelihood": log_like,
                }
            ).to_csv(directory / f"samples_{model}.csv", index=False)
            ti = -21.0 - 4e3 * (1 - beta**0.12) - (2.0 if model == "I" else 0.0)
            log_z = -30.5 if model == "I" else -27.3
            ok = converged or model == "I"
            model_nodes[model] = {
                "parameters": {
                    "tau": {
                        "unit": "s",
                        "median": float(np.median(tau)),
                        "q025": float(np.quantile(tau, 0.025)),
                        "q975": float(np.quantile(tau, 0.975)),
                        "best_fit": true["tau"],
                    },
                    "alpha": {
                        "unit": "1/m",
                        "median": float(np.median(alpha)),
                        "q025": float(np.quantile(alpha, 0.025)),
                        "q975": float(np.quantile(alpha, 0.975)),
                        "best_fit": true["alpha"],
                    },
                    "sigma_rel": {
                        "unit": "",
                        "median": float(np.median(sigma_rel)),
                        "q025": float(np.quantile(sigma_rel, 0.025)),
                        "q975": float(np.quantile(sigma_rel, 0.975)),
                        "best_fit": 0.05,
                    },
                },
                "log_evidence": log_z,
                "log_evidence_err": 0.15,
                "chi2": 12.9 if model == "II" else 15.1,
                "n_data": len(vc_table),
                "converged": ok,
                "diagnostics": {
                    "acceptance_fraction": 0.38,
                    "autocorr_time": {"tau": 31.2, "alpha": 35.8, "sigma_rel": 28.4},
                    "n_steps": 400 if ok else 120,
                    "chain_over_tau": 11.2 if ok else 3.4,
                    "message": "" if ok else "chain shorter than 50 autocorrelation times",
                },
                "evidence": {
                    "thermodynamic": {"value": log_z, "err": 0.15},
                    "stepping_stone": {"value": log_z + 0.08, "err": 0.12},
                    "laplace": log_z - 0.4,
                    "bic": log_z - 1.1,
                    "ladder": {
                        "beta": beta.tolist(),
                        "mean_log_likelihood": ti.tolist(),
                        "err": (0.02 * np.abs(ti)).tolist(),
                    },
                },
            }
            if chains:
                _write_chain(directory / "chains.h5", model, true, rng)
        pd.DataFrame(predictive).to_csv(directory / "predictive.csv", index=False)
        summary["models"] = model_nodes
        log_bf = model_nodes["II"]["log_evidence"] - model_nodes["I"]["log_evidence"]
        summary["log_bayes_factor_II_vs_I"] = log_bf
        summary["log_bayes_factor_err"] = 0.21
        summary["preferred_model"] = "II"
        summary["bayes_factor_wording"] = "positive evidence for model II"

    write_json_atomic(directory / "summary.json", summary)
    return directory


def _write_chain(path: Path, model: str, true: dict[str, float], rng: np.random.Generator) -> None:
    import h5py

    n_steps, n_walkers, n_dim = 300, 16, 3
    start = np.array([true["tau"] * 1.3, true["alpha"] * 0.7, 0.2])
    target = np.array([true["tau"], true["alpha"], 0.05])
    width = np.array([0.07, 5e4, 0.01])
    decay = np.exp(-np.arange(n_steps) / 40.0)[:, None, None]
    chain = (
        target + (start - target) * decay + width * rng.standard_normal((n_steps, n_walkers, n_dim))
    )
    log_prob = -20.0 - 0.5 * np.sum(((chain - target) / width) ** 2, axis=2)
    with h5py.File(path, "a") as hf:
        group = hf.create_group(f"{model}/posterior")
        group.attrs["iteration"] = n_steps
        group.attrs["nwalkers"] = n_walkers
        group.attrs["ndim"] = n_dim
        # like emcee: datasets grown in chunks, filled up to `iteration`
        group.create_dataset(
            "chain", data=np.concatenate([chain, np.zeros((50, n_walkers, n_dim))])
        )
        group.create_dataset("log_prob", data=np.concatenate([log_prob, np.zeros((50, n_walkers))]))
        group.create_dataset("accepted", data=np.full(n_walkers, n_steps * 0.38))
