"""Reading a results directory: ``summary.json`` and the saved arrays, nothing executed.

Only JSON, CSV (pandas) and HDF5 datasets (h5py, read-only) are read; nothing is
unpickled. Every file but ``summary.json`` is optional: what is absent or unreadable
is listed in :attr:`Results.missing` or :attr:`Results.problems` and the report says so.

Layout of a results directory ``DIR`` (as written by ``calib fit``)::

    DIR/summary.json                 the run: provenance, estimates, models, evidence
    DIR/samples_I.csv, samples_II.csv  posterior samples, one column per parameter
                                     (e.g. "tau [s]", "alpha [1/m]") + "log_likelihood"
    DIR/chains.h5                    emcee HDF5 backends, groups "I/posterior", "II/posterior"
    DIR/predictive.csv               "k [N/m]" and, for d in up, down, M in I, II, q in median,
                                     q025, q975, analytic: "Vc_{d}_{M}_{q} [m/s]"
    DIR/<files[i].si_copy>           SI copies of the data (paths relative to DIR)
    DIR/stop_start_fit.csv           "stop_time [s]", "spike_I [N]", "spike_II [N]"
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from calib.errors import CalibError

__all__ = ["MODELS", "Chain", "Results", "load_results"]

#: the friction laws a results directory may hold, in the order they are shown
MODELS = ("I", "II")

SUMMARY_NAME = "summary.json"
CHAINS_NAME = "chains.h5"
PREDICTIVE_NAME = "predictive.csv"
STOP_START_FIT_NAME = "stop_start_fit.csv"


@dataclass(frozen=True)
class Chain:
    """One emcee run as stored by its HDF5 backend.

    Attributes
    ----------
    chain : numpy.ndarray
        Positions, shape (n_steps, n_walkers, n_dim).
    log_prob : numpy.ndarray
        Log-posterior of each position, shape (n_steps, n_walkers).
    """

    chain: np.ndarray
    log_prob: np.ndarray


@dataclass(frozen=True)
class Results:
    """Everything read from one results directory.

    Attributes
    ----------
    directory : pathlib.Path
        The results directory.
    summary : dict
        ``summary.json`` as parsed.
    samples : dict of str to pandas.DataFrame
        Posterior samples per model ("I", "II"), when saved.
    predictive : pandas.DataFrame or None
        Posterior-predictive V_c(k) bands (SI).
    data : list of (dict, pandas.DataFrame or None)
        Each ``summary["files"]`` entry with its SI copy (None when absent).
    stop_start_fit : pandas.DataFrame or None
        Model spike curves for the stop-start data.
    chains : dict of str to Chain
        MCMC chains per model from ``chains.h5``.
    missing : list of str
        Optional inputs that are absent, one sentence each.
    problems : list of str
        Inputs present but unreadable, one sentence each (shown as warnings).
    """

    directory: Path
    summary: dict[str, Any]
    samples: dict[str, pd.DataFrame] = field(default_factory=dict)
    predictive: pd.DataFrame | None = None
    data: list[tuple[dict[str, Any], pd.DataFrame | None]] = field(default_factory=list)
    stop_start_fit: pd.DataFrame | None = None
    chains: dict[str, Chain] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    def section(self, *keys: str) -> Any:
        """``summary[keys[0]][keys[1]]...`` or None when any level is absent or not a dict."""
        node: Any = self.summary
        for key in keys:
            if not isinstance(node, dict) or key not in node:
                return None
            node = node[key]
        return node


def _inside(directory: Path, relative: str) -> Path | None:
    """``directory / relative`` when it stays inside ``directory``, else None."""
    candidate = (directory / relative).resolve()
    root = directory.resolve()
    return candidate if candidate.is_relative_to(root) else None


def _read_csv(path: Path, problems: list[str]) -> pd.DataFrame | None:
    try:
        frame = pd.read_csv(path, comment="#")
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        problems.append(f"{path.name} could not be read ({exc}); its figures are left out")
        return None
    if frame.empty:
        problems.append(f"{path.name} has no rows; its figures are left out")
        return None
    return frame


def _read_summary(directory: Path) -> dict[str, Any]:
    path = directory / SUMMARY_NAME
    if not directory.is_dir():
        raise CalibError(f"results directory {str(directory)!r} does not exist or is not a folder")
    if not path.is_file():
        raise CalibError(
            f"{str(path)!r} not found: 'calib report DIR' needs the summary.json that "
            "'calib fit' writes into DIR"
        )
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise CalibError(f"{str(path)!r} is not UTF-8 text: {exc}") from None
    except json.JSONDecodeError as exc:
        raise CalibError(
            f"{str(path)!r} is not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"
        ) from None
    if not isinstance(summary, dict):
        raise CalibError(f"{str(path)!r} must hold a JSON object, found a {type(summary).__name__}")
    return summary


def _read_chains(path: Path, problems: list[str]) -> dict[str, Chain]:
    import h5py

    chains: dict[str, Chain] = {}
    try:
        with h5py.File(path, "r") as hf:
            for model in MODELS:
                name = f"{model}/posterior"
                if name not in hf:
                    continue
                group = hf[name]
                if "chain" not in group or "log_prob" not in group:
                    problems.append(f"{path.name}: group {name!r} has no 'chain'/'log_prob'")
                    continue
                # emcee preallocates; only the first `iteration` steps are filled
                n_steps = int(group.attrs.get("iteration", group["chain"].shape[0]))
                chain = np.asarray(group["chain"][:n_steps], dtype=float)
                log_prob = np.asarray(group["log_prob"][:n_steps], dtype=float)
                if chain.ndim != 3 or n_steps == 0:
                    problems.append(
                        f"{path.name}: {name!r}/chain has shape {chain.shape}, "
                        "expected (n_steps > 0, n_walkers, n_dim)"
                    )
                    continue
                chains[model] = Chain(chain=chain, log_prob=log_prob)
    except (OSError, KeyError, ValueError, TypeError) as exc:
        problems.append(f"{path.name} could not be read ({exc}); no trace plots")
    return chains


def load_results(directory: str | Path) -> Results:
    """Read a results directory.

    Parameters
    ----------
    directory : path-like
        The folder ``calib fit`` wrote.

    Returns
    -------
    Results

    Raises
    ------
    calib.errors.CalibError
        When the folder or its ``summary.json`` is missing or the JSON is invalid.
    """
    directory = Path(directory)
    summary = _read_summary(directory)
    missing: list[str] = []
    problems: list[str] = []

    samples: dict[str, pd.DataFrame] = {}
    for model in MODELS:
        path = directory / f"samples_{model}.csv"
        if path.is_file():
            frame = _read_csv(path, problems)
            if frame is not None:
                samples[model] = frame
        elif isinstance(summary.get("models"), dict) and model in summary["models"]:
            missing.append(f"samples_{model}.csv is absent: no corner plot for model {model}")

    predictive = None
    path = directory / PREDICTIVE_NAME
    if path.is_file():
        predictive = _read_csv(path, problems)
        if predictive is not None and "k [N/m]" not in predictive.columns:
            problems.append(f"{PREDICTIVE_NAME} has no 'k [N/m]' column; it is left out")
            predictive = None
    else:
        missing.append(f"{PREDICTIVE_NAME} is absent: no posterior-predictive bands")

    data: list[tuple[dict[str, Any], pd.DataFrame | None]] = []
    files = summary.get("files")
    for entry in files if isinstance(files, list) else []:
        if not isinstance(entry, dict):
            continue
        frame = None
        copy = entry.get("si_copy")
        if isinstance(copy, str) and copy:
            path = _inside(directory, copy)
            if path is None:
                problems.append(f"si_copy {copy!r} points outside the results directory; ignored")
            elif path.is_file():
                frame = _read_csv(path, problems)
            else:
                missing.append(f"data copy {copy} is absent: its data are not plotted")
        data.append((entry, frame))

    stop_start_fit = None
    path = directory / STOP_START_FIT_NAME
    if path.is_file():
        stop_start_fit = _read_csv(path, problems)

    chains: dict[str, Chain] = {}
    path = directory / CHAINS_NAME
    if path.is_file():
        chains = _read_chains(path, problems)
    elif isinstance(summary.get("models"), dict):
        missing.append(f"{CHAINS_NAME} is absent: no trace plots")

    return Results(
        directory=directory,
        summary=summary,
        samples=samples,
        predictive=predictive,
        data=data,
        stop_start_fit=stop_start_fit,
        chains=chains,
        missing=missing,
        problems=problems,
    )


def finite(value: Any) -> float | None:
    """``value`` as a finite float, or None when it is missing, not a number, NaN or inf."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    value = float(value)
    return value if math.isfinite(value) else None
