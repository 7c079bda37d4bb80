"""A whole lab run, segmented: sampling regimes, transducer resets, velocity steps and
holds found against the noise of each regime, normal-stress changes, unload-reload
cycles, the loading and unloading ends, and the fit window of every step (SI).

A run as a lab records it starts before the normal load is on, changes its sampling
interval (1 s, 0.1 s, 0.01 s, 0.001 s), has transducer resets and 1 kHz noise of a few
um per sample. The rules, in order:

1. **Sampling regimes.** The sampling interval, smoothed by a running median of
   :data:`REGIME_MEDIAN` intervals, starts a new regime where it differs from the
   regime's reference (the median of its first :data:`REGIME_MEDIAN` smoothed
   intervals) by more than a factor :data:`REGIME_RATIO`;
   regimes of fewer than :data:`REGIME_MIN_ROWS` rows join the one before. Each regime
   has its own displacement noise sigma (:func:`calib.io.segments.sample_noise`: the
   median absolute deviation of each sample from the line through its neighbours) and
   long-run factor L (correlated noise).
2. **Transducer resets.** Each displacement increment is compared with the range of
   the median velocities of the :data:`RESET_NEIGHBOURS` increments before it and after
   it (times its interval): an increment outside that range by more than
   :data:`RESET_Z` sqrt(2) sigma of its regime (and by more than 1e-6 of the record's
   span) is a reset (a velocity change falls
   inside the range, a ramp too). Its size is the step between two least-squares
   lines of one slope over up to :data:`RESET_ROWS` rows on either side (not past
   another reset), and it is removed from every later sample; a one-sample spike is
   two such jumps and is removed the same way.
3. **Velocity segments.** :func:`calib.io.segments.detect_segments` runs on each
   regime of the corrected displacement, with that regime's noise (its penalty and its
   merging thresholds). The segments of all regimes are then merged, least distinct
   first, until (a) neighbours differ in velocity by more than 3 combined standard
   errors and more than 5 % of the larger (two holds are one), and (b) **every segment
   persists over a displacement well above the noise**: |v - v_neighbour| times its
   time at velocity is at least :data:`MIN_DISPLACEMENT_NOISE` times the long-run
   displacement noise sigma sqrt(L) of its regime, for the neighbour closest in
   velocity. A segment that fails (b) joins that neighbour (the detector's transitions,
   ramps between two distinct velocities, are kept). Holds: |v| at most 1e-3 of
   the largest velocity, or within 3 standard errors of 0. Kinds as in
   :mod:`calib.io.segments` (initial, step_up, step_down, hold, transition).
4. **Contact and normal stress.** Rows with normal stress <= 0 are not in contact.
   The *loading* end runs from the first row to the first row in contact whose normal
   stress is within :data:`NORMAL_TOLERANCE` of the level of the first sliding segment;
   the *unloading* end from the last such row of the last sliding segment's level to
   the end. The normal stress of a segment is the median of its first and of its last
   :data:`LEVEL_ROWS` rows; where they differ by more than :data:`NORMAL_TOLERANCE` of
   the larger, the segment holds a **normal-stress change** (at the time the normal
   stress crosses the middle of the two levels).
5. **Unload-reload cycles.** A segment that moves the load point back (velocity below
   minus the hold velocity) and the forward slide after it.
6. **Steps** (:attr:`RunSegmentation.steps`, in time order): each velocity step and
   hold numbered as ``calib fit --steps`` numbers them
   (:func:`calib.io.segments.numbered_changes`), and each normal-stress change during
   sliding (no number: calib fit has no window for it). A step **can be fitted** unless
   its window leaves contact, reaches the loading or unloading end, holds a
   normal-stress change, moves the load point back, or has no forward slide before or
   after it; :attr:`RunStep.reason` says which.
7. **Fit windows** (:func:`steady_start`): the friction of a slide, as medians over
   :data:`STEADY_BLOCKS` equal stretches of its load-point displacement (equal times, the
   velocity being constant), is steady from the first block after which every block lies
   within :data:`STEADY_Z` block noise of the straight line (level and linear trend: a
   slip-hardening or -weakening trend is steady sliding) fitted to the blocks of the
   slide's second half. The block noise is that of a median of the block's rows,
   1.2533 sigma sqrt(L / rows), with the friction's sample noise sigma and long-run
   factor L measured on the slide (:func:`calib.io.segments.sample_noise`), or the
   scatter of the second half's blocks (1.4826 times the median absolute deviation of
   their second differences over sqrt(6): noise correlated over longer than L sees),
   whichever is larger. A step's window starts at the steady start of the slide before
   it, but never more load-point slip before the change than the window has after it;
   it ends after the slide after the change (for a hold, the slide after the hold) has
   been steady for as much slip as its transient took (its steady start minus its
   start) and for at least a quarter of the slide, or at the slide's end (a friction
   that evolves over the whole slide has no steady state: then the window runs to the
   slide's end, and ``window`` sets it). ``window=(before, after)`` overrides it: that much
   load-point slip (m, floats; for a hold, the slip after counts from the reload) or
   that many rows (ints, counted from the change) before and after each change, each
   within its slide.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from calib.errors import InputError
from calib.io.segments import (
    LoadPointHistory,
    LoadPointSegment,
    detect_segments,
    numbered_changes,
    sample_noise,
)

#: running-median width (intervals) of the sampling interval
REGIME_MEDIAN = 51
#: a new sampling regime where the interval changes by more than this factor
REGIME_RATIO = 2.5
#: a shorter regime joins the one before
REGIME_MIN_ROWS = 20
#: increments on either side whose median velocities bound a normal increment
RESET_NEIGHBOURS = 8
#: a reset: an increment outside that range by this many increment noise sigmas
RESET_Z = 10.0
#: rows on either side of a reset that measure its size
RESET_ROWS = 200
#: a segment must persist over this many long-run noise sigmas of displacement
MIN_DISPLACEMENT_NOISE = 10.0
#: relative change of normal stress that counts (levels, loading and unloading)
NORMAL_TOLERANCE = 0.05
#: rows whose median is a segment's normal stress at its start and at its end
LEVEL_ROWS = 20
#: blocks of displacement over a slide in the steady-state rule
STEADY_BLOCKS = 20
#: a block is steady within this many block noise sigmas of the line
STEADY_Z = 3.0
#: velocities merge below this relative difference
MIN_RELATIVE_CHANGE = 0.05


@dataclass(frozen=True)
class SamplingRegime:
    """Rows [i_start, i_end) sampled every ``dt`` s (median), with displacement noise
    ``noise`` (m) and long-run factor ``long_run_factor``."""

    i_start: int
    i_end: int
    dt: float
    noise: float
    long_run_factor: float


@dataclass(frozen=True)
class Reset:
    """A transducer reset: the displacement jumps by ``jump`` (m) between rows
    ``row - 1`` and ``row`` (at time ``t``, s); removed from every later row."""

    row: int
    t: float
    jump: float


@dataclass(frozen=True)
class RunPart:
    """A part of the run that is not fitted: ``kind`` is "not in contact", "loading",
    "unloading" or "unload-reload cycle"; rows [i_start, i_end)."""

    kind: str
    i_start: int
    i_end: int
    t_start: float
    t_end: float


@dataclass(frozen=True)
class RunStep:
    """One velocity step, hold or normal-stress change of a run (SI).

    Attributes
    ----------
    number : int or None
        What ``calib fit --steps`` takes (None for a normal-stress change during sliding,
        which calib fit does not number).
    kind : str
        "velocity step up", "velocity step down", "hold", "hold with normal-stress
        change", "normal-stress change", "unload", "reload".
    t : float
        When it happens, s (the start of the change).
    v_before, v_after : float
        Load-point velocity before and after, m/s (0 for a hold).
    sigma_n, sigma_n_after : float
        Normal stress before and after, Pa (NaN without a normal-stress column).
    segment : int
        The index of its segment in :attr:`RunSegmentation.history`.
    fittable : bool
    reason : str
        Why it cannot be fitted ("" when it can).
    window : (int, int, int)
        Rows of its fit window (0-based indices of the record's samples): first row, the
        row where it changes, end (exclusive). In :meth:`RunSegmentation.as_dict`,
        ``window`` is a mapping (first_row, change_row, end_row, rows, rule, slip_before,
        slip_after) and ``window_rows`` is [first_row, end_row].
    window_rule : str
        "steady state" (the rule of the module notes) or "user" (``window``).
    slip_before, slip_after : float
        Load-point slip of the window before and after the change, m.
    hold_time : float
        For a hold, how long it held, s (NaN otherwise).
    """

    number: int | None
    kind: str
    t: float
    v_before: float
    v_after: float
    sigma_n: float
    sigma_n_after: float
    segment: int
    fittable: bool
    reason: str
    window: tuple[int, int, int]
    window_rule: str
    slip_before: float
    slip_after: float
    hold_time: float = math.nan


@dataclass(frozen=True)
class RunSegmentation:
    """A whole run, segmented (see the module notes).

    ``history`` has the velocity segments (fitted to ``displacement``, the displacement
    with the resets removed), which ``calib fit`` windows; ``steps`` lists what can
    be fitted and what cannot."""

    history: LoadPointHistory
    regimes: tuple[SamplingRegime, ...]
    resets: tuple[Reset, ...]
    parts: tuple[RunPart, ...]
    steps: tuple[RunStep, ...]
    displacement: np.ndarray = field(repr=False)
    notes: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        """A JSON-ready form (SI; NaN becomes None)."""
        out = {
            "regimes": [asdict(r) for r in self.regimes],
            "resets": [asdict(r) for r in self.resets],
            "parts": [asdict(p) for p in self.parts],
            "steps": [_step_dict(s) for s in self.steps],
            "run_notes": list(self.notes),
        }
        return _clean(out)

    def fittable_numbers(self) -> tuple[int, ...]:
        """The ``--steps`` numbers of the steps that can be fitted."""
        return tuple(s.number for s in self.steps if s.fittable and s.number is not None)


def _step_dict(s: RunStep) -> dict:
    d = asdict(s)
    first, change, end = s.window
    d["window"] = {
        "first_row": first,
        "change_row": change,
        "end_row": end,
        "rows": end - first,
        "rule": s.window_rule,
        "slip_before": s.slip_before,
        "slip_after": s.slip_after,
    }
    d["window_rows"] = [first, end]
    del d["window_rule"], d["slip_before"], d["slip_after"]
    return d


def _clean(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    return obj


# ----------------------------------------------------------------------------------------
# 1. sampling regimes, 2. resets


def sampling_regimes(t: np.ndarray) -> list[tuple[int, int, float]]:
    """(first row, end row, median interval) of each sampling regime (rule 1)."""
    from scipy.ndimage import median_filter

    n = t.size
    if n < 3:
        return [(0, n, float(np.median(np.diff(t))) if n > 1 else 0.0)]
    dt = np.diff(t)
    smooth = np.log(median_filter(dt, size=min(REGIME_MEDIAN, dt.size), mode="reflect"))
    limit = math.log(REGIME_RATIO)
    starts = [0]
    # a regime's reference: the median of its first REGIME_MEDIAN smoothed intervals
    ref = float(np.median(smooth[:REGIME_MEDIAN]))
    i = 0
    while True:
        out = np.flatnonzero(np.abs(smooth[i:] - ref) > limit)
        if out.size == 0:
            break
        i += int(out[0])
        # interval i is between rows i and i + 1; a row belongs to the regime of the
        # interval after it (the first row of a phase sampled anew is that phase's)
        starts.append(i)
        ref = float(np.median(smooth[i : i + REGIME_MEDIAN]))
    bounds = [*sorted({s for s in starts if 0 <= s < n}), n]
    merged = [bounds[0]]
    for b in bounds[1:-1]:
        if b - merged[-1] >= REGIME_MIN_ROWS:
            merged.append(b)
    merged.append(n)
    if len(merged) > 2 and merged[-1] - merged[-2] < REGIME_MIN_ROWS:
        del merged[-2]
    return [
        (a, b, float(np.median(dt[a : max(a + 1, b - 1)]))) for a, b in itertools.pairwise(merged)
    ]


def remove_resets(t: np.ndarray, y: np.ndarray, sigma_row: np.ndarray):
    """(displacement without its resets, [Reset]) by rule 2; ``sigma_row`` is the
    displacement noise of each row's regime."""
    n = y.size
    k = RESET_NEIGHBOURS
    if n < 2 * k + 3:
        return y.copy(), []
    d = np.diff(y)
    dt = np.diff(t)
    rate = d / dt
    windows = np.lib.stride_tricks.sliding_window_view(rate, k)
    med = np.median(windows, axis=1)  # med[j]: median of rate[j : j + k]
    idx = np.arange(d.size)
    left = med[np.clip(idx - k, 0, med.size - 1)]
    right = med[np.clip(idx + 1, 0, med.size - 1)]
    lo = np.minimum(left, right) * dt
    hi = np.maximum(left, right) * dt
    excess = d - np.clip(d, lo, hi)
    # never below 1e-6 of the record's span: a noise-free record's rounding is no reset
    tol = np.maximum(RESET_Z * math.sqrt(2.0) * sigma_row[1:], 1e-6 * float(np.ptp(y)))
    jumps = np.flatnonzero(np.abs(excess) > tol)
    if jumps.size == 0:
        return y.copy(), []
    sizes = [_jump(t, y, jumps, i) for i in range(jumps.size)]
    step = np.zeros(d.size)
    step[jumps] = sizes
    corrected = y - np.concatenate([[0.0], np.cumsum(step)])
    resets = [
        Reset(int(j + 1), float(t[j + 1]), float(s)) for j, s in zip(jumps, sizes, strict=True)
    ]
    return corrected, resets


def _jump(t: np.ndarray, y: np.ndarray, jumps: np.ndarray, i: int) -> float:
    """The size of reset ``i`` (between rows jumps[i] and jumps[i] + 1), m: the step of a
    least-squares line with one slope and an intercept on either side, over up to
    :data:`RESET_ROWS` rows a side (not past the next reset)."""
    j = int(jumps[i]) + 1
    lo = int(jumps[i - 1]) + 1 if i > 0 else 0
    hi = int(jumps[i + 1]) + 1 if i + 1 < jumps.size else t.size
    a, b = max(lo, j - RESET_ROWS), min(hi, j + RESET_ROWS)
    tt = t[a:b] - t[j]
    after = (np.arange(a, b) >= j).astype(float)
    design = np.column_stack([np.ones(b - a), after, tt])
    coef, *_ = np.linalg.lstsq(design, y[a:b], rcond=None)
    return float(coef[1])


# ----------------------------------------------------------------------------------------
# 3. velocity segments over the regimes


@dataclass
class _Part:
    """A segment being merged: rows [a, b), its velocity and error, the long-run
    displacement noise of its regime(s), and whether the regime's detector found it to be
    a transition (a ramp between two velocities)."""

    a: int
    b: int
    v: float
    err: float
    noise: float
    transition: bool = False


def _line(t: np.ndarray, y: np.ndarray, noise: float, cuts=()) -> tuple[float, float]:
    """Least-squares slope of y(t), one intercept per stretch between ``cuts`` (rows
    relative to the start: the resets inside), and its standard error (the residuals'
    AR(1) inflation, never below what ``noise`` gives)."""
    bounds = [0, *[int(c) for c in cuts if 0 < c < t.size], t.size]
    dts, dys = [], []
    for a, b in itertools.pairwise(bounds):
        dts.append(t[a:b] - t[a:b].mean())
        dys.append(y[a:b] - y[a:b].mean())
    dt, r0 = np.concatenate(dts), np.concatenate(dys)
    sxx = float(np.dot(dt, dt))
    if t.size < 3 or sxx <= 0:
        return 0.0, math.inf
    v = float(np.dot(dt, r0)) / sxx
    r = r0 - v * dt
    den = float(np.dot(r, r))
    rho = min(max(float(np.dot(r[1:], r[:-1])) / den, 0.0), 0.99) if den > 0 else 0.0
    var = den / max(t.size - len(bounds), 1) * (1 + rho) / (1 - rho)
    return v, math.sqrt(max(var, noise * noise) / sxx)


class _RunMerger:
    """Rule 3's merging of the regimes' segments."""

    def __init__(self, t, y, parts: list[_Part], reset_rows=()):
        self.t, self.y, self.parts = t, y, parts
        self.reset_rows = np.asarray(sorted(reset_rows), dtype=np.int64)
        for k, p in enumerate(parts):
            if self.cuts(p.a, p.b).size:  # a reset inside: one intercept on either side
                self.parts[k] = self.refit(p.a, p.b, p.noise)

    def cuts(self, a: int, b: int) -> np.ndarray:
        """The reset rows inside [a, b), relative to a."""
        r = self.reset_rows
        return r[(r > a) & (r < b)] - a

    def refit(self, a: int, b: int, noise: float) -> _Part:
        v, err = _line(self.t[a:b], self.y[a:b], noise, self.cuts(a, b))
        return _Part(a, b, v, err, noise)

    def time_at(self, p: _Part) -> float:
        end = self.t[p.b] if p.b < self.t.size else self.t[-1] + (self.t[-1] - self.t[-2])
        return float(end - self.t[p.a])

    @staticmethod
    def still(p: _Part) -> bool:
        return abs(p.v) <= 3.0 * p.err

    def distinctness(self, p: _Part, q: _Part) -> float:
        if self.still(p) and self.still(q):
            return 0.0
        limit = max(3.0 * math.hypot(p.err, q.err), MIN_RELATIVE_CHANGE * max(abs(p.v), abs(q.v)))
        diff = abs(p.v - q.v)
        return diff / limit if limit > 0 else (0.0 if diff == 0 else math.inf)

    def persistence(self, j: int) -> tuple[float, int]:
        """(departure over its threshold, index of the closest neighbour) of part j."""
        p = self.parts[j]
        best, where = math.inf, -1
        for i in (j - 1, j + 1):
            if 0 <= i < len(self.parts):
                q = self.parts[i]
                ratio = abs(p.v - q.v) * self.time_at(p) / (MIN_DISPLACEMENT_NOISE * p.noise)
                if ratio < best:
                    best, where = ratio, i
        return best, where

    def join(self, j: int) -> None:
        """Parts j and j + 1 become one."""
        p, q = self.parts[j], self.parts[j + 1]
        self.parts[j : j + 2] = [self.refit(p.a, q.b, max(p.noise, q.noise))]

    def merge(self) -> None:
        parts = self.parts
        while len(parts) > 1:
            scores = [self.distinctness(p, q) for p, q in itertools.pairwise(parts)]
            j = int(np.argmin(scores))
            if scores[j] < 1.0:
                self.join(j)
                continue
            # the detector's transitions (ramps between two distinct velocities) are kept
            persist = [
                (math.inf, -1) if p.transition else self.persistence(i) for i, p in enumerate(parts)
            ]
            i = int(np.argmin([r for r, _ in persist]))
            ratio, where = persist[i]
            if ratio >= 1.0:
                break
            self.join(min(i, where))


def _regime_parts(t, y, regimes: list[SamplingRegime]) -> list[_Part]:
    """The detector's segments of each regime, as parts."""
    parts = []
    # a noise-free record is not infinitely precise: its resolution is the noise floor
    floor = 1e-9 * float(np.ptp(y)) + 1e-300
    for r in regimes:
        a, b = r.i_start, r.i_end
        noise = max(r.noise * math.sqrt(r.long_run_factor), floor)
        if b - a < 10:
            v, err = _line(t[a:b], y[a:b], 0.0)
            parts.append(_Part(a, b, v, err, noise))
            continue
        h = detect_segments(t[a:b], displacement=y[a:b])
        for s in h.segments:
            parts.append(
                _Part(
                    a + s.i_start,
                    a + s.i_end,
                    s.velocity,
                    s.velocity_err,
                    noise,
                    transition=s.kind == "transition",
                )
            )
    return parts


def _history(t, y, parts: list[_Part], regimes, notes) -> LoadPointHistory:
    """The merged parts as a :class:`LoadPointHistory` (kinds as in calib.io.segments)."""
    moving = [abs(p.v) for p in parts if abs(p.v) > 3.0 * p.err]
    hold_v = 1e-3 * max(moving or [0.0])

    def is_hold(p: _Part) -> bool:
        return abs(p.v) <= hold_v or abs(p.v) <= 3.0 * p.err

    segments = []
    previous, t_change = math.nan, None
    for index, p in enumerate(parts):
        left = parts[index - 1] if index else None
        right = parts[index + 1] if index + 1 < len(parts) else None
        transition = p.transition or (
            left is not None
            and right is not None
            and not (is_hold(left) or is_hold(right) or is_hold(p))
            and (left.v < p.v < right.v or left.v > p.v > right.v)
            and p.b - p.a < 0.1 * min(left.b - left.a, right.b - right.a)
        )
        if is_hold(p):
            kind = "hold"
        elif transition:
            kind = "transition"
        elif index == 0:
            kind = "initial"
        else:
            kind = "step_up" if p.v > previous else "step_down"
        tm = t[p.a : p.b]
        v_line = p.v
        ym = float(np.mean(y[p.a : p.b]))
        y0 = ym + v_line * (t[p.a] - tm.mean())
        y1 = ym + v_line * (t[p.b - 1] - tm.mean())
        t_next = float(t[p.b]) if p.b < t.size else float(t[-1] + (t[-1] - t[-2]))
        segments.append(
            LoadPointSegment(
                index=index,
                kind=kind,
                velocity=float(p.v),
                velocity_err=float(p.err),
                velocity_before=float(previous),
                t_start=float(t[p.a]),
                t_end=float(t[p.b - 1]),
                displacement_start=float(y0),
                displacement_end=float(y1),
                i_start=int(p.a),
                i_end=int(p.b),
                t_change=float(t[p.a]) if t_change is None else t_change,
                t_next=t_next,
            )
        )
        if kind == "transition":
            t_change = float(t[p.a]) if t_change is None else t_change
        else:
            previous, t_change = float(p.v), None
    main = max(regimes, key=lambda r: r.i_end - r.i_start)
    return LoadPointHistory(
        segments=tuple(segments),
        source="displacement",
        noise=main.noise,
        long_run_factor=main.long_run_factor,
        hold_velocity=hold_v,
        notes=tuple(notes),
    )


def run_history(t, displacement) -> tuple[LoadPointHistory, list, list, np.ndarray]:
    """Rules 1 to 3: (history, regimes, resets, corrected displacement)."""
    t = np.asarray(t, float)
    y = np.asarray(displacement, float)
    regimes = []
    sigma_row = np.empty(t.size)
    for a, b, dt in sampling_regimes(t):
        sigma, factor = sample_noise(t[a:b], y[a:b]) if b - a >= 4 else (0.0, 1.0)
        regimes.append(SamplingRegime(a, b, dt, sigma, factor))
        sigma_row[a:b] = sigma
    corrected, resets = remove_resets(t, y, sigma_row)
    if resets:
        # the noise of each regime again, on the corrected record
        regimes = [
            SamplingRegime(
                r.i_start,
                r.i_end,
                r.dt,
                *sample_noise(t[r.i_start : r.i_end], corrected[r.i_start : r.i_end]),
            )
            if r.i_end - r.i_start >= 4
            else r
            for r in regimes
        ]
    parts = _regime_parts(t, corrected, regimes)
    _RunMerger(t, corrected, parts, [r.row for r in resets]).merge()
    notes = []
    if len(regimes) > 1:
        notes.append(f"{len(regimes)} sampling regimes; each segmented with its own noise")
    if resets:
        notes.append(f"{len(resets)} transducer reset(s) removed from the displacement")
    return _history(t, corrected, parts, regimes, notes), regimes, resets, corrected


# ----------------------------------------------------------------------------------------
# 4. contact and normal stress, 5. unload-reload cycles


def _levels(sigma_n: np.ndarray, seg: LoadPointSegment) -> tuple[float, float]:
    """Normal stress at the start and at the end of a segment (medians of
    :data:`LEVEL_ROWS` rows), Pa."""
    m = max(1, min(LEVEL_ROWS, seg.n_samples // 4 or 1))
    return (
        float(np.median(sigma_n[seg.i_start : seg.i_start + m])),
        float(np.median(sigma_n[seg.i_end - m : seg.i_end])),
    )


def normal_stress_changed(s0: float, s1: float) -> bool:
    """Whether two normal-stress levels differ (rule 4)."""
    return abs(s1 - s0) > NORMAL_TOLERANCE * max(abs(s0), abs(s1))


def _crossing_time(t, sigma_n, seg: LoadPointSegment, s0: float, s1: float) -> float:
    """When the normal stress of ``seg`` first crosses the middle of its two levels, s."""
    mid = 0.5 * (s0 + s1)
    x = sigma_n[seg.i_start : seg.i_end]
    beyond = (x > mid) if s1 > s0 else (x < mid)
    k = int(np.argmax(beyond)) if beyond.any() else 0
    return float(t[seg.i_start + k])


def _sliding(history: LoadPointHistory) -> list[int]:
    """Indices of the forward slides (not holds, not transitions, v > 0)."""
    return [
        i
        for i, s in enumerate(history.segments)
        if s.kind not in ("hold", "transition") and s.velocity > history.hold_velocity
    ]


def _parts(t, sigma_n, history: LoadPointHistory) -> list[RunPart]:
    """The loading and unloading ends, the rows out of contact, and the unload-reload
    cycles (rules 4 and 5)."""
    segs = history.segments
    n = t.size
    parts = []
    slides = _sliding(history)
    if sigma_n is not None and slides:
        level0 = _levels(sigma_n, segs[slides[0]])[0]
        level1 = _levels(sigma_n, segs[slides[-1]])[1]
        near0 = np.flatnonzero(np.abs(sigma_n - level0) <= NORMAL_TOLERANCE * abs(level0))
        near1 = np.flatnonzero(np.abs(sigma_n - level1) <= NORMAL_TOLERANCE * abs(level1))
        first = int(near0[0]) if near0.size else 0
        last = int(near1[-1]) + 1 if near1.size else n
        if first > 0:
            parts.append(RunPart("loading", 0, first, float(t[0]), float(t[first - 1])))
        if last < n:
            parts.append(RunPart("unloading", last, n, float(t[last]), float(t[-1])))
    if sigma_n is not None:
        out = sigma_n <= 0
        if out.any():
            edges = np.flatnonzero(np.diff(np.concatenate([[0], out.astype(np.int8), [0]])))
            for a, b in zip(edges[::2], edges[1::2], strict=True):
                parts.append(
                    RunPart("not in contact", int(a), int(b), float(t[a]), float(t[b - 1]))
                )
    for i, s in enumerate(segs):
        if s.kind == "transition" or s.velocity >= -history.hold_velocity:
            continue
        after = [j for j in slides if j > i]
        end = segs[after[0]].i_end if after else s.i_end
        parts.append(RunPart("unload-reload cycle", s.i_start, end, s.t_start, float(t[end - 1])))
    return sorted(parts, key=lambda p: (p.i_start, p.i_end))


# ----------------------------------------------------------------------------------------
# 7. fit windows


def steady_start(t: np.ndarray, mu: np.ndarray, a: int, b: int) -> int:
    """The first row of rows [a, b) (one slide) from which its friction is steady
    (rule 7): block medians over :data:`STEADY_BLOCKS` equal stretches of displacement,
    each within :data:`STEADY_Z` block noise of the line through the second half's
    blocks."""
    if b - a < 2 * STEADY_BLOCKS:
        return a
    # equal stretches of displacement are equal times over a slide (constant velocity);
    # times, unlike a displacement sampled at 1 kHz, have no noise
    d = t[a:b]
    edges = np.linspace(d[0], d[-1], STEADY_BLOCKS + 1)
    if not edges[-1] > edges[0]:
        return a
    k = np.clip(np.searchsorted(edges, d, side="right") - 1, 0, STEADY_BLOCKS - 1)
    count = np.bincount(k, minlength=STEADY_BLOCKS).astype(float)
    values = mu[a:b]
    mean = np.array([np.median(values[k == j]) if count[j] else 0.0 for j in range(STEADY_BLOCKS)])
    full = count > 0
    if full[STEADY_BLOCKS // 2 :].sum() < 3:
        return a
    # the level and trend of the second half (a slip-hardening trend is steady sliding)
    second = full & (np.arange(STEADY_BLOCKS) >= STEADY_BLOCKS // 2)
    centre = 0.5 * (edges[:-1] + edges[1:])
    slope, level = np.polyfit(centre[second] - d[0], mean[second], 1)
    resid = mean - (level + slope * (centre - d[0]))
    # a median of n samples: 1.2533 sigma sqrt(L / n), L the long-run factor; noise
    # correlated beyond L's scale shows in the scatter of the second half's blocks (their
    # second differences, which a smooth transient or a trend hardly moves)
    sigma, factor = sample_noise(t[a:b], mu[a:b])
    noise = 1.2533 * sigma * math.sqrt(factor) / np.sqrt(np.maximum(count, 1))
    half = mean[STEADY_BLOCKS // 2 :][full[STEADY_BLOCKS // 2 :]]
    if half.size >= 5:
        d2 = np.diff(half, 2)
        scatter = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0)
        noise = np.maximum(noise, scatter)
    bad = np.flatnonzero(full & (np.abs(resid) > STEADY_Z * noise))
    if bad.size == 0:
        return a
    first_block = int(bad[-1]) + 1
    if first_block >= STEADY_BLOCKS:
        return b
    return a + int(np.argmax(k >= first_block))


def _row_at(t: np.ndarray, when: float, lo: int, hi: int) -> int:
    """The first row in [lo, hi) at or after time ``when`` (hi when none)."""
    return int(min(max(np.searchsorted(t, when, side="left"), lo), hi))


@dataclass(frozen=True)
class _Window:
    first: int
    change: int
    end: int
    rule: str
    slip_before: float
    slip_after: float


def _fit_window(t, mu, before, after, change_row, window) -> _Window:
    """Rows of the fit window of a change between slide ``before`` and slide ``after``
    (LoadPointSegments; for a hold, ``after`` is the slide after it), rule 7."""
    vb, va = before.velocity, after.velocity
    if window is not None:
        wb, wa = window
        if isinstance(wb, int | np.integer) and isinstance(wa, int | np.integer):
            first = max(before.i_start, change_row - int(wb))
            end = min(after.i_end, change_row + int(wa))
        else:
            first = _row_at(t, before.t_end - float(wb) / vb, before.i_start, before.i_end)
            end = _row_at(t, after.t_start + float(wa) / va, after.i_start, after.i_end)
        rule = "user"
    else:
        s_after = steady_start(t, mu, after.i_start, after.i_end)
        transient = float(t[min(s_after, after.i_end - 1)] - after.t_start)
        steady_for = max(transient, 0.25 * after.duration)
        end = _row_at(
            t, float(t[min(s_after, after.i_end - 1)]) + steady_for, after.i_start, after.i_end
        )
        end = max(end, min(after.i_end, after.i_start + 2 * STEADY_BLOCKS))
        slip_after = va * float(t[end - 1] - after.t_start)
        s_before = steady_start(t, mu, before.i_start, before.i_end)
        s_before = min(s_before, max(before.i_start, before.i_end - 2 * STEADY_BLOCKS))
        cap = _row_at(t, before.t_end - slip_after / vb, before.i_start, before.i_end)
        first = max(s_before, cap)
        rule = "steady state"
    end = max(end, change_row + 1)
    first = min(first, change_row - 1)
    slip_before = vb * float(t[change_row - 1] - t[first]) if change_row > first else 0.0
    slip_after = va * max(float(t[end - 1] - after.t_start), 0.0)
    return _Window(int(first), int(change_row), int(end), rule, slip_before, slip_after)


# ----------------------------------------------------------------------------------------
# 6. steps


def _overlap(part: RunPart, a: int, b: int) -> bool:
    return part.i_start < b and a < part.i_end


def _reason(parts, sigma_n, w: _Window, v_before, v_after, hold_v) -> str:
    """Why a step cannot be fitted ('' when it can)."""
    if v_before <= hold_v:
        return "no forward slide before it (the simulation starts in steady sliding)"
    if v_after < -hold_v:
        return "the load point moves back (an unload-reload cycle): not a velocity step"
    if math.isnan(v_after):
        return "no slide after the hold"
    for p in parts:
        if _overlap(p, w.first, w.end) and p.kind != "unload-reload cycle":
            return f"its window reaches the run's {p.kind} part"
    for p in parts:
        if _overlap(p, w.first, w.end):
            return "its window holds an unload-reload cycle"
    if sigma_n is not None:
        m = min(LEVEL_ROWS, max(1, (w.end - w.first) // 4))
        s0 = float(np.median(sigma_n[w.first : w.first + m]))
        s1 = float(np.median(sigma_n[w.end - m : w.end]))
        if normal_stress_changed(s0, s1):
            return (
                f"the normal stress changes in its window ({s0 / 1e6:.4g} -> {s1 / 1e6:.4g} "
                "MPa); calib's simulation holds it constant"
            )
    return ""


def _change_kind(history, i: int, before: int, parts, sigma_n) -> str:
    segs = history.segments
    s = segs[i]
    if s.kind == "hold":
        if sigma_n is not None:
            stop = min([p.i_start for p in parts if p.kind == "unloading"] + [s.i_end])
            if stop - s.i_start >= 2:
                inside = _with_rows(s, s.i_start, stop)
                if normal_stress_changed(*_levels(sigma_n, inside)):
                    return "hold with normal-stress change"
        return "hold"
    if s.velocity < -history.hold_velocity:
        return "unload"
    if segs[before].velocity < -history.hold_velocity:
        return "reload"
    return "velocity step up" if s.kind == "step_up" else "velocity step down"


def _with_rows(seg: LoadPointSegment, a: int, b: int) -> LoadPointSegment:
    """``seg`` over rows [a, b) (for the normal stress of a part of it)."""
    from dataclasses import replace

    return replace(seg, i_start=a, i_end=b)


def _steps(t, disp, mu, sigma_n, history, parts, window) -> list[RunStep]:
    """Rule 6: the numbered changes, and the normal-stress changes during sliding."""
    segs = history.segments
    hold_v = history.hold_velocity
    slides = [j for j, s in enumerate(segs) if s.kind not in ("transition", "hold")]
    level = (
        (lambda a, b: math.nan)
        if sigma_n is None
        else (lambda a, b: float(np.median(sigma_n[a:b])))
    )
    out = []
    for number, i in enumerate(numbered_changes(history), 1):
        s = segs[i]
        before = max(j for j in slides if j < i)
        later = [j for j in slides if j >= i] if s.kind == "hold" else [i]
        b_seg = segs[before]
        a_seg = segs[later[0]] if later else None
        change_row = _row_at(t, s.t_change, b_seg.i_end, s.i_start + 1)
        v_after = 0.0 if s.kind == "hold" else s.velocity
        if (
            a_seg is not None
            and b_seg.velocity > hold_v
            and a_seg.velocity > hold_v
            and mu is not None
        ):
            w = _fit_window(t, mu, b_seg, a_seg, change_row, window)
        else:
            end = a_seg.i_end if a_seg is not None else s.i_end
            w = _Window(b_seg.i_start, change_row, end, "none", math.nan, math.nan)
        reason = _reason(
            parts, sigma_n, w, b_seg.velocity, math.nan if a_seg is None else v_after, hold_v
        )
        if a_seg is not None and a_seg.velocity < -hold_v and not reason:
            reason = "the load point moves back after the hold"
        kind = _change_kind(history, i, before, parts, sigma_n)
        if kind == "hold with normal-stress change" and not reason.startswith("no"):
            reason = "a normal-stress change during the hold: not a healing measurement"
        m = LEVEL_ROWS
        after_row = a_seg.i_start if a_seg is not None else s.i_start
        out.append(
            RunStep(
                number=number,
                kind=kind,
                t=float(s.t_change),
                v_before=float(b_seg.velocity),
                v_after=float(v_after),
                sigma_n=level(max(b_seg.i_end - m, b_seg.i_start), b_seg.i_end),
                sigma_n_after=level(after_row, after_row + m),
                segment=i,
                fittable=not reason,
                reason=reason,
                window=(w.first, w.change, w.end),
                window_rule=w.rule,
                slip_before=w.slip_before,
                slip_after=w.slip_after,
                hold_time=float(s.time_at_velocity) if s.kind == "hold" else math.nan,
            )
        )
    if sigma_n is not None:
        out += _normal_changes(t, sigma_n, history, parts)
    return sorted(out, key=lambda s: s.t)


def _normal_changes(t, sigma_n, history, parts) -> list[RunStep]:
    """Normal-stress changes inside forward slides (rule 4), outside the loading and
    unloading ends."""
    out = []
    ends = [p for p in parts if p.kind in ("loading", "unloading", "not in contact")]
    for i in _sliding(history):
        s = history.segments[i]
        if any(_overlap(p, s.i_start, s.i_end) for p in ends):
            continue
        s0, s1 = _levels(sigma_n, s)
        if not normal_stress_changed(s0, s1):
            continue
        out.append(
            RunStep(
                number=None,
                kind="normal-stress change",
                t=_crossing_time(t, sigma_n, s, s0, s1),
                v_before=float(s.velocity),
                v_after=float(s.velocity),
                sigma_n=s0,
                sigma_n_after=s1,
                segment=i,
                fittable=False,
                reason="during sliding: calib fit numbers velocity steps and holds only, "
                "and its simulation holds the normal stress constant",
                window=(s.i_start, s.i_start, s.i_end),
                window_rule="none",
                slip_before=math.nan,
                slip_after=math.nan,
            )
        )
    return out


def segment_run(
    t, displacement, mu=None, normal_stress=None, *, window=None, history=None
) -> RunSegmentation:
    """Segment a whole run (module notes, rules 1 to 7).

    Parameters
    ----------
    t : array_like
        Time, s (strictly increasing).
    displacement : array_like
        Load-point displacement, m (as recorded: resets and noise included).
    mu : array_like, optional
        Friction coefficient (for the fit windows; without it there are none).
    normal_stress : array_like, optional
        Normal stress, Pa (rows <= 0 are not in contact).
    window : (before, after), optional
        Fit windows by the user instead of rule 7: load-point slip in m (floats) or rows
        (ints) before and after each change.
    history : LoadPointHistory, optional
        The segments, when found otherwise (a record with a velocity column only:
        :func:`calib.io.segments.detect_segments` on its velocity); rules 1 to 3 are then
        skipped (one regime, no resets).
    """
    t = np.asarray(t, float)
    y = np.asarray(displacement, float)
    if t.ndim != 1 or y.shape != t.shape or t.size < 2:
        raise InputError(
            f"segment_run: t and displacement must be 1-D, equally long, >= 2 "
            f"samples; got {t.shape}, {y.shape}"
        )
    if not (np.isfinite(t).all() and np.isfinite(y).all()) or not (np.diff(t) > 0).all():
        raise InputError("segment_run: t and displacement must be finite, t increasing")
    if window is not None:
        _check_window(window)
    if history is None:
        history, regimes, resets, corrected = run_history(t, y)
    else:
        regimes = [SamplingRegime(0, t.size, float(np.median(np.diff(t))), history.noise,
                                  history.long_run_factor)]  # fmt: skip
        resets, corrected = [], y
    mu = None if mu is None else np.asarray(mu, float)
    sigma_n = None if normal_stress is None else np.asarray(normal_stress, float)
    parts = _parts(t, sigma_n, history)
    steps = _steps(t, corrected, mu, sigma_n, history, parts, window)
    notes = list(history.notes)
    return RunSegmentation(
        history, tuple(regimes), tuple(resets), tuple(parts), tuple(steps), corrected, tuple(notes)
    )


def _check_window(window) -> None:
    try:
        before, after = window
    except (TypeError, ValueError):
        raise InputError(f"window must be (before, after), got {window!r}") from None
    for x in (before, after):
        if not (
            isinstance(x, int | float | np.integer | np.floating) and x > 0 and math.isfinite(x)
        ):
            raise InputError(f"window: before and after must be > 0, got {window!r}")


def record_run(record, *, window=None) -> RunSegmentation:
    """:func:`segment_run` of a :class:`calib.io.FrictionRecord`: on its displacement
    column when the file has one, else on the segments of its velocity column
    (:func:`calib.io.segments.record_segments`) and the displacement integrated from it."""
    from calib.io.segments import record_segments

    source = record.info.column_sources.get("load_point_displacement")
    derived = source is None or source.how == "derived"
    return segment_run(
        record.t,
        record.load_point_displacement,
        record.mu,
        record.normal_stress,
        window=window,
        history=record_segments(record) if derived else None,
    )


@dataclass(frozen=True)
class FitPlan:
    """What ``calib fit`` fits of a friction record: its segments, the fit window (rows)
    of each numbered step, the numbers that can be fitted, and the others with why not."""

    history: LoadPointHistory
    rows: dict
    fittable: tuple[int, ...]
    skipped: tuple[tuple[int, str], ...]
    displacement: np.ndarray | None = None  # without the resets; None: the record's
    #: step number -> normal stress before the change, Pa (NaN without that column)
    sigma_n: dict = field(default_factory=dict)

    def steps(self, requested):
        """The steps to fit: those requested, or for 'all' the ones that can be fitted
        (all when none can, so that calib fit says why)."""
        if requested != "all" or not self.skipped or not self.fittable:
            return requested
        return self.fittable

    def note(self) -> str:
        """Which steps 'all' leaves out, and why ('' when none)."""
        if not self.skipped or not self.fittable:
            return ""
        return "steps not fitted: " + "; ".join(f"{n}: {why}" for n, why in self.skipped)


def fit_plan(record, *, window=None) -> FitPlan:
    """The :class:`FitPlan` of a record (:func:`record_run`)."""
    run = record_run(record, window=window)
    numbered = [s for s in run.steps if s.number is not None]
    rows = {s.number: (s.window[0], s.window[2]) for s in numbered if s.window_rule != "none"}
    skipped = tuple((s.number, s.reason) for s in numbered if not s.fittable)
    sigma_n = {s.number: float(s.sigma_n) for s in numbered}
    return FitPlan(run.history, rows, run.fittable_numbers(), skipped, run.displacement, sigma_n)
