"""Data layer: calib's readers against numpy.loadtxt, and the step detection.

Three figures, each the ratio of a plain ``numpy.loadtxt`` of the same file (no
checks, no units, no metadata: the floor of what reading text costs in numpy) to
calib's ``load_file``:

1. a force trace of 10^6 rows in calib's CSV (the two-tier reader: pandas' C parser
   for clean blocks, with every check calib makes);
2. the measured sepiolite record (16,466 rows of lab text), where ``load_file`` also
   derives the load-point velocity by the step detection (here the figure is
   loadtxt's speed-up over calib: what the checks and the detection cost);
3. a synthetic slide-hold-slide record of 10^6 samples (12 breakpoints, noise): the
   step detection alone against loadtxt of the record, to show what the detection
   costs per sample.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from benchmarks.common import Ratio, best_time, load_note
from calib.io import detect_segments, load_file, write_trace

DATA = Path(__file__).resolve().parents[1] / "data"


def _shs(n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0, 1000, n)
    breaks = [100, 101, 200, 210, 300, 330, 400, 500, 600, 700, 800, 900]
    vs = [1e-5, 0, 1e-5, 0, 1e-5, 0, 1e-5, 3e-6, 1e-5, 1e-6, 1e-5, 3e-5, 1e-5]
    edges = np.concatenate([[0.0], breaks, [np.inf]])
    x = np.zeros(n)
    start = 0.0
    for a, b, v in zip(edges[:-1], edges[1:], vs, strict=True):
        inside = (t >= a) & (t < b)
        x[inside] = start + v * (t[inside] - a)
        if np.isfinite(b):
            start += v * (b - a)
    return t, x + rng.normal(0, 2e-7, n)


def run(quick: bool = False) -> list[Ratio]:
    rng = np.random.default_rng(1)
    n = 200_000 if quick else 1_000_000
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "trace.csv"
        t = np.arange(n) * 1e-4
        write_trace(path, t, rng.normal(0, 1e-3, n), np.full(n, 4e-7), k=3500.0)
        load_file(path)  # warm up (pandas, pint)
        base = best_time(lambda: np.loadtxt(path, delimiter=",", comments="#", skiprows=3))
        cand = best_time(lambda: load_file(path))
        out.append(
            Ratio(
                f"force trace of {n:,} rows, calib CSV",
                "numpy.loadtxt",
                base,
                "calib.io.load_file",
                cand,
                note=load_note(),
            )
        )
    sepiolite = DATA / "velstep3_TR2_exp013_sepiolite.txt"
    load_file(sepiolite)
    base = best_time(lambda: np.loadtxt(sepiolite, skiprows=1))
    cand = best_time(lambda: load_file(sepiolite))
    out.append(
        Ratio(
            "sepiolite record (16,466 rows of lab text): what calib's checks and step "
            "detection cost over a bare loadtxt",
            "calib.io.load_file",
            cand,
            "numpy.loadtxt",
            base,
            note="load_file derives the load-point velocity from the segments it finds",
        )
    )
    t, x = _shs(n, rng)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "shs.txt"
        np.savetxt(path, np.column_stack([t, x]), delimiter="\t")
        base = best_time(lambda: np.loadtxt(path, delimiter="\t"), repeat=1)
    segments = []
    cand = best_time(lambda: segments.append(detect_segments(t, displacement=x)), repeat=1)
    found = len(segments[-1].segments)
    out.append(
        Ratio(
            f"step detection on a slide-hold-slide record of {n:,} samples",
            "numpy.loadtxt of the record",
            base,
            "calib.io.detect_segments",
            cand,
            note=f"{found} segments found (13 in the record); {load_note()}",
        )
    )
    return out
