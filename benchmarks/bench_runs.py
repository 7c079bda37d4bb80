"""Whole-run segmentation: ``calib inspect`` + ``calib extract --json`` of a 100,000-row
lab run against the 2 s budget (issue 20).

The run is the tests' independent generator (tests/functional/whole_run.py): loading,
sampling changes 1 s -> 0.001 s, two transducer resets, 1 kHz noise, velocity steps at
75 and 100 MPa, holds, an unload-reload cycle, unloading. Each figure is the 2 s
budget over the time taken (>= 1 meets it):

1. ``calib.io.runs.segment_run`` alone on the arrays (wall clock; its CPU time in the
   note);
2. ``calib inspect FILE`` then ``calib extract FILE --json`` in one process (imports
   warm: what the commands cost), by the wall clock and in process CPU time (on a
   machine shared by many jobs the wall clock is mostly the wait for a CPU);
3. the same as two fresh ``python -m calib`` processes (interpreter start and imports
   included).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import Ratio, best_time, load_note
from calib.cli import main
from calib.io.runs import segment_run

BUDGET = 2.0
GENERATOR = Path(__file__).resolve().parents[1] / "tests" / "functional" / "whole_run.py"


def _generator():
    spec = importlib.util.spec_from_file_location("whole_run", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    sys.modules["whole_run"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _cpu_time(func, repeat: int = 3) -> float:
    """Best process CPU time of ``repeat`` calls, s: on a loaded machine (2 cores shared
    by many) the wall clock measures the queue, not the work."""
    best = float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        func()
        best = min(best, time.process_time() - c0)
    return best


def _commands(path: Path) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["inspect", str(path)]) == 0
        assert main(["extract", str(path), "--json"]) == 0


def _fresh(path: Path) -> float:
    env = dict(os.environ)
    t0 = time.perf_counter()
    for argv in (["inspect", str(path)], ["extract", str(path), "--json"]):
        subprocess.run(
            [sys.executable, "-m", "calib", *argv], check=True, capture_output=True, env=env
        )
    return time.perf_counter() - t0


def run(quick: bool = False) -> list[Ratio]:
    gen = _generator()
    slow_rows = 20_000 if quick else 81_200
    r = gen.whole_run(seed=1, slow_rows=slow_rows)
    n = r.t.size
    out = []
    found = []
    segment_run(r.t, r.disp, r.mu, r.sigma_n)  # warm up (scipy.ndimage)
    cand = best_time(lambda: found.append(segment_run(r.t, r.disp, r.mu, r.sigma_n)), repeat=3)
    cpu = _cpu_time(lambda: segment_run(r.t, r.disp, r.mu, r.sigma_n))
    seg = found[-1]
    out.append(
        Ratio(
            f"segment_run of a whole run of {n:,} rows",
            "the 2 s budget",
            BUDGET,
            "calib.io.runs.segment_run",
            cand,
            target=1.0,
            note=f"{len(seg.history.segments)} segments, {len(seg.steps)} steps, "
            f"{len(seg.resets)} resets; CPU time {cpu:.3g} s; {load_note()}",
        )
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.txt"
        keep = r.sigma_n > 0  # today's readers refuse rows out of contact
        first, last = int(np.argmax(keep)), n - int(np.argmax(keep[::-1]))
        gen.write_run(path, r, slice(first, last))
        _commands(path)  # warm up
        cand = best_time(lambda: _commands(path), repeat=3)
        cpu = _cpu_time(lambda: _commands(path))
        out.append(
            Ratio(
                f"calib inspect + calib extract --json of the run ({last - first:,} rows)",
                "the 2 s budget",
                BUDGET,
                "both commands in one process (wall clock)",
                cand,
                target=1.0,
                note="loading the file (twice) included; imports warm",
            )
        )
        out.append(
            Ratio(
                "the same, in process CPU time",
                "the 2 s budget",
                BUDGET,
                "both commands in one process (CPU time)",
                cpu,
                target=1.0,
                note=f"the wall clock above includes waiting for a CPU; {load_note()}",
            )
        )
        cand = min(_fresh(path) for _ in range(2 if quick else 3))
        out.append(
            Ratio(
                "the same as two fresh 'python -m calib' processes",
                "the 2 s budget",
                BUDGET,
                "python -m calib inspect; python -m calib extract --json",
                cand,
                target=1.0,
                note="interpreter start and imports included",
            )
        )
    return out
