"""Serial against --workers 2 (and a dask LocalCluster): the same fit, the same seed,
timed in one run.

Each workload is fitted with :func:`calib.fitting.fit` serially, then with a pool of two
processes, with a check that both runs give the same posterior medians:

* the emulated V_c likelihood: ``calib fit data/hexadecane.csv`` (models I and II);
  with two laws the pool runs them side by side, as the likelihood itself is far too
  cheap to ship walkers to another process; the same with ``--scheduler local`` (a
  dask LocalCluster of two worker processes);
* the joint fit ``calib fit data/hexadecane.csv data/hexadecane_stopstart.csv`` (the
  laws side by side; model I's evidence ladder is the longest part);
* a simulation-based likelihood: the measured basalt record with the aging and slip
  laws (every evaluation simulates the spring-slider over 5849 samples); here each
  ensemble's walkers are split over the pool as well.

``--quick`` caps the samplers at 2000 steps (hexadecane) and fits the record with 16
walkers and a step cap of 600: the times are for the parallel grain, not the answers.
The machine's load is in the note: on a loaded 2-core machine no pool can gain.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from benchmarks.common import Ratio, load_note

ROOT = Path(__file__).resolve().parent.parent
HEXADECANE = ROOT / "data" / "hexadecane.csv"
STOP_START = ROOT / "data" / "hexadecane_stopstart.csv"
RECORD = ROOT / "data" / "velstep4_BRAVA_expb819_basalt.txt"


def _timed(files, settings):
    from calib.fitting import fit

    out = Path(tempfile.mkdtemp(prefix="calib-bench-parallel-"))
    try:
        t0 = time.perf_counter()
        result = fit(files, settings, out_dir=out)
        return time.perf_counter() - t0, result
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _medians(result) -> dict[str, float]:
    return {
        f"{law}.{name}": p.median
        for law, model in result.models.items()
        for name, p in model.parameters.items()
    }


def _ratio(name: str, files, settings, pool=None, label="--workers 2") -> Ratio:
    load = load_note()
    serial, a = _timed(files, settings)
    pooled, b = _timed(files, settings.model_copy(update=pool or {"workers": 2}))
    ma, mb = _medians(a), _medians(b)
    same = ma.keys() == mb.keys() and all(ma[k] == mb[k] for k in ma)
    return Ratio(
        name=name,
        baseline="serial",
        baseline_seconds=serial,
        candidate=label,
        candidate_seconds=pooled,
        note=(
            "posterior medians "
            + ("identical" if same else "DIFFER between the two runs")
            + f"; {load} at the start"
        ),
    )


def run(quick: bool = False):
    from calib.fitting import FitSettings

    hexadecane = FitSettings(models=("I", "II"), max_steps=2000 if quick else 20_000)
    yield _ratio(
        "calib fit data/hexadecane.csv (emulated V_c likelihood)", [HEXADECANE], hexadecane
    )
    yield _ratio(
        "calib fit data/hexadecane.csv, dask",
        [HEXADECANE],
        hexadecane,
        pool={"workers": 2, "scheduler": "local"},
        label="--scheduler local --workers 2 (dask LocalCluster)",
    )
    yield _ratio(
        "calib fit data/hexadecane.csv data/hexadecane_stopstart.csv (joint)",
        [HEXADECANE, STOP_START],
        hexadecane,
    )
    record = (
        FitSettings(models=("aging", "slip"), free=("k",), walkers=16, max_steps=600)
        if quick
        else FitSettings(models=("aging", "slip"), free=("k",))
    )
    yield _ratio("basalt record, aging and slip (simulation-based likelihood)", [RECORD], record)
