"""Reading a results directory: the typed ``summary.json`` and the arrays beside it.

``summary.json`` is read by :meth:`calib.results.FitResult.read` (typed, versioned);
the arrays with pandas (CSV) and h5py (HDF5 datasets, read-only). Nothing is
executed or unpickled. Every file but ``summary.json`` is optional: what is absent
or unreadable is listed in :attr:`SavedRun.missing` or :attr:`SavedRun.problems` and
the report says so.

Layout of a results directory ``DIR`` (as :func:`calib.fitting.run_fit` writes it)::

    DIR/summary.json               the FitResult (schema 2)
    DIR/samples_<law>.csv          posterior samples, one column per parameter
                                   ("tau [s]", "alpha [1/m]", SI) + "log_likelihood"
    DIR/chains_<law>.h5            emcee HDF5 backends, groups "<law>/posterior", in the
                                   sampler's coordinates (log10 of log-scale parameters)
    DIR/predictive.csv             "k [N/m]" and "Vc_<d>_<law>_<q> [m/s]" for d in up,
                                   down and q in median, q025, q975, analytic
    DIR/data/...                   SI copies of the data (FileRecord.si_copy, relative)
    DIR/stop_start_fit.csv         "stop_time [s]" and "spike_<law> [N]"
    DIR/record_<i>.csv             friction-record windows of the posterior (i from 1):
                                   "t [s]", "load_point [m]", "mu", and per law
                                   "<law> best", "<law> residual", "<law> q025",
                                   "<law> median", "<law> q975"
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from calib.errors import CalibError
from calib.fitting import chains_name, record_name
from calib.results import FileRecord, FitResult

__all__ = ["Chain", "SavedRun", "load_results"]

SUMMARY_NAME = "summary.json"
PREDICTIVE_NAME = "predictive.csv"
STOP_START_FIT_NAME = "stop_start_fit.csv"
#: the columns every record_<i>.csv must have to be drawn
RECORD_COLUMNS = ("load_point [m]", "mu")
#: the name calib.fitting.record_name gives the i-th record file
_RECORD_FILE = re.compile(r"record_([0-9]+)\.csv")


@dataclass(frozen=True)
class Chain:
    """One emcee run as stored by its HDF5 backend.

    Attributes
    ----------
    chain : numpy.ndarray
        Positions in the sampler's coordinates, shape (n_steps, n_walkers, n_dim).
    log_prob : numpy.ndarray
        Log-posterior of each position, shape (n_steps, n_walkers).
    """

    chain: np.ndarray
    log_prob: np.ndarray


@dataclass(frozen=True)
class SavedRun:
    """Everything read from one results directory.

    Attributes
    ----------
    directory : pathlib.Path
    result : calib.results.FitResult
        ``summary.json``.
    samples : dict of str to pandas.DataFrame
        Posterior samples per law key, when saved (SI columns ``name [unit]``).
    predictive : pandas.DataFrame or None
        Posterior-predictive V_c(k) bands (SI).
    data : list of (FileRecord, pandas.DataFrame or None)
        Each data file of the run with its SI copy (None when absent).
    stop_start_fit : pandas.DataFrame or None
        Each law's spike curve for the stop-start data.
    chains : dict of str to Chain
        Posterior chains per law key from ``chains_<law>.h5``.
    records : list of (str, pandas.DataFrame)
        Each ``record_<i>.csv`` (file name, curves), in the order of i.
    missing : list of str
        Optional inputs that are absent, one sentence each.
    problems : list of str
        Inputs present but unreadable, one sentence each (shown as warnings).
    """

    directory: Path
    result: FitResult
    samples: dict[str, pd.DataFrame] = field(default_factory=dict)
    predictive: pd.DataFrame | None = None
    data: list[tuple[FileRecord, pd.DataFrame | None]] = field(default_factory=list)
    stop_start_fit: pd.DataFrame | None = None
    chains: dict[str, Chain] = field(default_factory=dict)
    records: list[tuple[str, pd.DataFrame]] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def laws(self) -> list[str]:
        """The laws of the run, in the order they were fitted."""
        return self.result.laws


def _inside(directory: Path, relative: str) -> Path | None:
    """``directory / relative`` when it stays inside ``directory``, else None."""
    candidate = (directory / relative).resolve()
    return candidate if candidate.is_relative_to(directory.resolve()) else None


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


def _read_result(directory: Path) -> FitResult:
    if not directory.is_dir():
        raise CalibError(f"results directory {str(directory)!r} does not exist or is not a folder")
    path = directory / SUMMARY_NAME
    if not path.is_file():
        raise CalibError(
            f"{str(path)!r} not found: 'calib report DIR' needs the summary.json that "
            "'calib fit' writes into DIR"
        )
    return FitResult.read(path)


def _read_chains(directory: Path, laws: list[str], problems: list[str]) -> dict[str, Chain]:
    """Each law's first posterior ensemble from its HDF5 file (``chains_<law>.h5``)."""
    chains: dict[str, Chain] = {}
    for key in laws:
        path = directory / chains_name(key)
        if path.is_file():
            chain = _read_chain(path, key, problems)
            if chain is not None:
                chains[key] = chain
    return chains


def _read_chain(path: Path, key: str, problems: list[str]) -> Chain | None:
    import h5py

    name = f"{key}/posterior"
    try:
        with h5py.File(path, "r") as hf:
            if name not in hf:
                problems.append(f"{path.name}: no group {name!r}; no trace plots for law {key}")
                return None
            group = hf[name]
            if "chain" not in group or "log_prob" not in group:
                problems.append(f"{path.name}: group {name!r} has no 'chain'/'log_prob'")
                return None
            # emcee preallocates; only the first `iteration` steps are filled
            n_steps = int(group.attrs.get("iteration", group["chain"].shape[0]))
            chain = np.asarray(group["chain"][:n_steps], dtype=float)
            log_prob = np.asarray(group["log_prob"][:n_steps], dtype=float)
            if chain.ndim != 3 or n_steps == 0 or log_prob.shape != chain.shape[:2]:
                problems.append(
                    f"{path.name}: {name!r}/chain has shape {chain.shape}, "
                    "expected (n_steps > 0, n_walkers, n_dim) with a matching log_prob"
                )
                return None
            return Chain(chain=chain, log_prob=log_prob)
    except (OSError, KeyError, ValueError, TypeError) as exc:
        problems.append(f"{path.name} could not be read ({exc}); no trace plots for law {key}")
    return None


def _read_data(directory: Path, result: FitResult, missing: list[str], problems: list[str]):
    data = []
    for record in result.files:
        frame = None
        if record.si_copy:
            path = _inside(directory, record.si_copy)
            if path is None:
                problems.append(
                    f"si_copy {record.si_copy!r} points outside the results directory; ignored"
                )
            elif path.is_file():
                frame = _read_csv(path, problems)
            else:
                missing.append(f"data copy {record.si_copy} is absent: its data are not plotted")
        data.append((record, frame))
    return data


def _read_records(directory: Path, problems: list[str]) -> list[tuple[str, pd.DataFrame]]:
    """Every ``record_<i>.csv`` of the directory, in the order of i."""
    found = []
    for path in directory.iterdir():
        match = _RECORD_FILE.fullmatch(path.name)
        if match and path.is_file() and path.name == record_name(int(match.group(1))):
            found.append((int(match.group(1)), path))
    records = []
    for _, path in sorted(found):
        frame = _read_csv(path, problems)
        if frame is None:
            continue
        absent = [c for c in RECORD_COLUMNS if c not in frame.columns]
        if absent:
            problems.append(
                f"{path.name} has no column {', '.join(map(repr, absent))}; it is left out"
            )
            continue
        records.append((path.name, frame))
    return records


def load_results(directory: str | Path) -> SavedRun:
    """Read a results directory.

    Parameters
    ----------
    directory : path-like
        The folder ``calib fit`` wrote.

    Returns
    -------
    SavedRun

    Raises
    ------
    calib.errors.CalibError
        When the folder or its ``summary.json`` is missing, or the summary cannot be
        read as a :class:`~calib.results.FitResult` (invalid JSON, wrong schema).
    """
    directory = Path(directory)
    result = _read_result(directory)
    missing: list[str] = []
    problems: list[str] = []
    laws = result.laws

    samples: dict[str, pd.DataFrame] = {}
    for key in laws:
        if key not in result.models:
            continue
        path = directory / f"samples_{key}.csv"
        if path.is_file():
            frame = _read_csv(path, problems)
            if frame is not None:
                samples[key] = frame
        else:
            missing.append(f"samples_{key}.csv is absent: no corner plot for law {key}")

    predictive = None
    path = directory / PREDICTIVE_NAME
    if path.is_file():
        predictive = _read_csv(path, problems)
        if predictive is not None and "k [N/m]" not in predictive.columns:
            problems.append(f"{PREDICTIVE_NAME} has no 'k [N/m]' column; it is left out")
            predictive = None
    elif result.models and any(f.kind == "vc_table" for f in result.files):
        missing.append(f"{PREDICTIVE_NAME} is absent: no posterior-predictive bands")

    stop_start_fit = None
    path = directory / STOP_START_FIT_NAME
    if path.is_file():
        stop_start_fit = _read_csv(path, problems)
        if stop_start_fit is not None and "stop_time [s]" not in stop_start_fit.columns:
            problems.append(f"{STOP_START_FIT_NAME} has no 'stop_time [s]' column; left out")
            stop_start_fit = None

    chains: dict[str, Chain] = {}
    chains = _read_chains(directory, laws, problems)
    for key in result.models:
        if not (directory / chains_name(key)).is_file():
            missing.append(f"{chains_name(key)} is absent: no trace plots for law {key}")

    return SavedRun(
        directory=directory,
        result=result,
        samples=samples,
        predictive=predictive,
        data=_read_data(directory, result, missing, problems),
        stop_start_fit=stop_start_fit,
        chains=chains,
        records=_read_records(directory, problems),
        missing=missing,
        problems=problems,
    )
