"""Timing helpers shared by the benchmarks."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Ratio:
    """One benchmark figure: how many times faster ``candidate`` is than ``baseline``."""

    name: str
    baseline: str
    baseline_seconds: float
    candidate: str
    candidate_seconds: float
    target: float | None = None
    note: str = ""

    @property
    def ratio(self) -> float:
        return self.baseline_seconds / self.candidate_seconds

    def line(self) -> str:
        verdict = ""
        if self.target is not None:
            verdict = "  meets target" if self.ratio >= self.target else "  BELOW TARGET"
            verdict = f"  (target >= {self.target:g}x){verdict}"
        note = f"\n      {self.note}" if self.note else ""
        return (
            f"{self.name}: {self.ratio:,.1f}x{verdict}\n"
            f"      baseline  {self.baseline}: {self.baseline_seconds:.4g} s\n"
            f"      candidate {self.candidate}: {self.candidate_seconds:.4g} s{note}"
        )


def best_time(func: Callable[[], object], repeat: int = 3) -> float:
    """Best wall-clock time of ``repeat`` calls (after the caller has warmed up)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - t0)
    return best


def load_note() -> str:
    """The machine's load average (1, 5, 15 min) and CPU count, for a benchmark's note."""
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:
        return "load average unavailable"
    cpus = os.cpu_count()
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} (1/5/15 min) on {cpus} CPUs"
