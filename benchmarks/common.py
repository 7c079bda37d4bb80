"""Timing helpers shared by the benchmarks."""

from __future__ import annotations

import logging
import math
import os
import re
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


class StageClock(logging.Handler):
    """Where a job's time goes, from the INFO messages of the ``calib`` loggers.

    Each INFO message whose text matches one of ``stages`` (label, regular expression;
    the first match wins) starts that stage; it lasts until the next such message or
    the end of the ``with`` block. Time before the first message goes to ``first``;
    INFO messages that match no stage go to ``other`` (warnings start no stage). The
    messages are the job's own progress log, so nothing of calib is patched.
    Messages from worker processes are not seen: time the job with ``workers=None``.

    Use as ``with StageClock(stages) as clock: job()``; then ``clock.total`` (s) and
    ``clock.seconds`` (label -> s, in the order first seen).
    """

    def __init__(self, stages, first: str = "loading", other: str = "other"):
        super().__init__(level=logging.INFO)
        self._stages = [(label, re.compile(pattern)) for label, pattern in stages]
        self._first, self._other = first, other
        self.seconds: dict[str, float] = {}
        self.total = math.nan

    def _switch(self, label: str, now: float) -> None:
        self.seconds[self._label] = self.seconds.get(self._label, 0.0) + now - self._since
        self._label, self._since = label, now

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno != logging.INFO:
            return
        text = record.getMessage()
        label = next((lab for lab, rx in self._stages if rx.search(text)), self._other)
        self._switch(label, time.perf_counter())

    def __enter__(self) -> StageClock:
        self._logger = logging.getLogger("calib")
        self._level = self._logger.level
        if self._logger.getEffectiveLevel() > logging.INFO:
            self._logger.setLevel(logging.INFO)
        self._logger.addHandler(self)
        self._label, self._start = self._first, time.perf_counter()
        self._since = self._start
        return self

    def __exit__(self, *exc) -> None:
        now = time.perf_counter()
        self._switch(self._label, now)
        self.total = now - self._start
        self._logger.removeHandler(self)
        self._logger.setLevel(self._level)

    def breakdown(self) -> str:
        """'stage 12.3 s, ...', longest first."""
        parts = sorted(self.seconds.items(), key=lambda kv: -kv[1])
        return ", ".join(f"{label} {s:.1f} s" for label, s in parts if s >= 0.05)


#: the stages of calib.fitting.fit and calib.jobs.fit_and_report, by their log messages
FIT_STAGES = (
    ("closed forms", r"closed-form fit"),
    ("least squares on the simulation", r"least squares on the simulation"),
    ("least squares of the steps", r"least squares, step"),
    ("stop-start estimators", r"^stop-start: "),
    ("stop-start surrogates", r"stop-start surrogate"),
    ("mode search", r"global search for the posterior"),
    ("posterior ensembles", r"posterior ensemble"),
    ("evidence ladder", r"evidence \(\d+ temperatures\)"),
    ("evidence by importance sampling", r"evidence by importance sampling"),
    ("nested sampling", r"evidence by nested sampling"),
    ("report", r"^writing the report"),
)
