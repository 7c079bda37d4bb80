"""Features of an SFA force trace: segments, stick slip, V_c and stop-start spikes.

A trace F(t) recorded under a piecewise-constant drive V(t) is cut into segments of
constant V (V = 0: a stop). Each moving segment is judged **stick slip** or
**steady** against the trace's noise level sigma, estimated robustly from the
residual of F around a running median (1.4826 x the median absolute deviation,
corrected for the median's own scatter). A segment is stick slip when, over its
second half (the settled part),

* the force range exceeds ``ratio`` sigma (default 10 sigma; never less than 1e-3
  of the whole trace's force span, nor 1e-4 of its largest force, so a noise-free
  trace is judged sensibly), and
* the force shows repeated drops: at least two drops of at least that size in the
  segment, one of them in its second half, and not shrinking (a decaying
  oscillation of steady sliding is not stick slip). Only major drops count, those
  of at least 0.3 times the segment's largest (not the small wiggles within a slip).

Drops are found by a hysteresis (zig-zag) peak detector on the lightly smoothed
force (Savitzky-Golay, order 2, 7 samples, only when the noise is resolved).

From a stepped drive, a transition is interval-censored: V_c(up) (the first V,
going up, at which the block no longer resticks: the paper's ramp definition,
Batista & Carlson 1998, Fig. 3 caption) lies in the bracket (V_lo, V_hi] between a
stick-slip segment at V_lo and the steady segment after it at V_hi; V_c(down)
likewise going down (steady at V_hi, stick slip at V_lo). The point estimate is the
bracket's midpoint with the error of a uniform distribution over it,
(V_hi - V_lo)/sqrt(12). From stops, the stiction
spike is the peak force after restart (up to the first drop) minus the mean force
over the second half of the steady segment before the stop.

All values SI (s, N, m/s, N/m).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from calib.errors import InputError

#: a segment is stick slip if its late force range exceeds this many noise sigmas
DEFAULT_RATIO = 10.0
#: running-median window (samples) of the noise estimate
NOISE_WINDOW = 9
#: Savitzky-Golay window (samples) of the smoothing for peaks and troughs
SMOOTH_WINDOW = 7
#: drops smaller than this fraction of a segment's largest drop are not cycle drops
MAJOR_DROP = 0.3
#: std of (x - median of its window - 1 neighbours) for unit Gaussian x, by window
_RESIDUAL_SCALE = {9: 1.0812}
#: floor of the threshold, as a fraction of the whole trace's force span
RELATIVE_FLOOR = 1e-3


@dataclass(frozen=True)
class Segment:
    """One constant-drive segment of a trace (SI).

    Attributes
    ----------
    index : int
        Position in the trace (0-based).
    t_start, t_end : float
        Time of the first sample and of the first sample after the segment, s.
    V : float
        Drive velocity, m/s (0: a stop).
    kind : str
        ``'stop'``, ``'stick_slip'`` or ``'steady'``.
    n_samples : int
    mean_force, peak_force : float
        Mean and maximum of the (smoothed) force over the second half, N.
    late_range : float
        Force range (max - min) over the second half, N.
    n_drops, n_late_drops : int
        Force drops of at least the threshold, in the segment and in its second half.
    spike_amplitude : float
        Mean peak-to-trough drop of the stick-slip cycle over the second half, N
        (NaN unless stick slip).
    period : float
        Mean time between force drops over the second half, s (NaN with < 2 drops
        there, or unless stick slip).
    """

    index: int
    t_start: float
    t_end: float
    V: float
    kind: str
    n_samples: int
    mean_force: float
    peak_force: float
    late_range: float
    n_drops: int
    n_late_drops: int
    spike_amplitude: float = math.nan
    period: float = math.nan

    @property
    def duration(self) -> float:
        """t_end - t_start, s."""
        return self.t_end - self.t_start


@dataclass(frozen=True)
class Transition:
    """A transition between two adjacent segments: V_c in a direction (SI, m/s, s).

    The transition is interval-censored: V_c lies in (``Vc_lo``, ``Vc_hi``], the drive
    velocities of the two segments. ``Vc`` is the bracket's midpoint and ``Vc_err`` the
    standard deviation of a uniform distribution over it, (Vc_hi - Vc_lo)/sqrt(12).
    """

    direction: str
    Vc: float
    Vc_err: float
    V_before: float
    V_after: float
    t: float
    segment: int
    Vc_lo: float = math.nan
    Vc_hi: float = math.nan


@dataclass(frozen=True)
class StopSpike:
    """The stiction spike after one stop (SI): ``spike = peak_force - steady_force``, not
    clipped (after a short stop it is a difference of two noisy forces, which may be a
    little below 0)."""

    stop_time: float
    V: float
    spike: float
    steady_force: float
    peak_force: float
    t_restart: float
    segment: int


@dataclass(frozen=True)
class TraceFeatures:
    """Everything :func:`extract_features` found in a trace (SI).

    ``noise`` is the estimated force noise sigma (N), ``threshold`` the force range
    and drop size (N) that count as stick slip; ``notes`` say what was skipped, and why.
    """

    k: float
    noise: float
    threshold: float
    segments: tuple[Segment, ...]
    transitions: tuple[Transition, ...]
    stop_spikes: tuple[StopSpike, ...]
    notes: tuple[str, ...] = field(default=())

    def transitions_in(self, direction: str) -> tuple[Transition, ...]:
        return tuple(t for t in self.transitions if t.direction == direction)

    def as_dict(self) -> dict:
        """A JSON-ready form (SI; NaN becomes None)."""

        def clean(obj):
            if isinstance(obj, float) and not math.isfinite(obj):
                return None
            if isinstance(obj, dict):
                return {key: clean(v) for key, v in obj.items()}
            if isinstance(obj, list | tuple):
                return [clean(v) for v in obj]
            if isinstance(obj, np.generic):
                return clean(obj.item())
            return obj

        return clean(asdict(self))


# ----------------------------------------------------------------------------------------
# building blocks


def estimate_noise(F, window: int = NOISE_WINDOW) -> float:
    """Sigma (N) of white noise on a force signal, from the residual around a running
    median of the neighbours: 1.4826 MAD(residual), divided by the residual's scale for
    unit white noise (1.0812 for 8 neighbours, measured on 2e6 samples; it includes the
    scatter of the median itself). Smooth signal (ramps, slow curves) leaves no residual."""
    from numpy.lib.stride_tricks import sliding_window_view

    F = np.asarray(F, float)
    if F.size < window:
        return 0.0
    half = window // 2
    # the median of the neighbours, not counting the sample itself: independent of it
    keep = np.r_[0:half, half + 1 : window]
    parts = []
    for start in range(0, F.size - window + 1, 100_000):
        block = sliding_window_view(F[start : start + 100_000 + window - 1], window)
        parts.append(block[:, half] - np.median(block[:, keep], axis=1))
    residual = np.concatenate(parts)
    mad = np.median(np.abs(residual - np.median(residual)))
    return float(1.4826 * mad / _RESIDUAL_SCALE.get(window, math.sqrt(1 + 1.4 / (window - 1))))


def find_drops(F, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices of force peaks and the troughs after them, for every drop >= threshold.

    A hysteresis (zig-zag) detector: a peak is confirmed once the signal has fallen
    ``threshold`` below it, a trough once it has risen ``threshold`` above it (or the
    signal ends). Returns ``(peaks, troughs)``, equally long, ``troughs[i]`` the
    minimum between ``peaks[i]`` and the next peak.
    """
    F = np.asarray(F, float)
    peaks: list[int] = []
    if F.size == 0 or not threshold > 0:
        return np.zeros(0, int), np.zeros(0, int)
    i_max = i_min = 0
    falling = False
    for i in range(1, F.size):
        x = F[i]
        if falling:
            if x < F[i_min]:
                i_min = i
            elif x - F[i_min] >= threshold:
                falling = False
                i_max = i
        else:
            if x > F[i_max]:
                i_max = i
            elif F[i_max] - x >= threshold:
                peaks.append(i_max)
                falling = True
                i_min = i
    peak_arr = np.asarray(peaks, int)
    troughs = np.empty_like(peak_arr)
    for j, p in enumerate(peak_arr):
        end = peak_arr[j + 1] if j + 1 < peak_arr.size else F.size
        troughs[j] = p + int(np.argmin(F[p:end]))
    return peak_arr, troughs


def _smooth(F: np.ndarray, noise: float, floor: float) -> np.ndarray:
    from scipy.signal import savgol_filter

    if noise <= 0.01 * floor or F.size < SMOOTH_WINDOW:
        return F
    return savgol_filter(F, SMOOTH_WINDOW, 2, mode="interp")


def _segments(V: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index ranges of constant V."""
    change = np.flatnonzero(np.diff(V) != 0) + 1
    edges = np.concatenate(([0], change, [V.size]))
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges)]


def _trace_problems(t, F, V, ratio, noise) -> list[str]:
    """The problems of :func:`extract_features`'s arguments, one message each."""
    problems = []
    if not (t.ndim == F.ndim == V.ndim == 1 and t.size == F.size == V.size):
        problems.append(
            f"t, F and V must be 1-D and equally long, got {t.size}, {F.size}, {V.size}"
        )
    elif t.size < 4:
        problems.append(f"a trace needs at least 4 samples, got {t.size}")
    if not (isinstance(ratio, int | float) and ratio > 0):
        problems.append(f"ratio must be > 0, got {ratio!r}")
    if noise is not None and not (math.isfinite(noise) and noise >= 0):
        problems.append(f"noise must be >= 0 (N), got {noise!r}")
    return problems


def _cycle_drops(s: np.ndarray, threshold: float):
    """Drops of one segment's force ``s`` (N): every drop of at least ``threshold``
    (peaks, troughs), and the peaks and troughs of its whole, major ones (indices into
    ``s``)."""
    peaks, troughs = find_drops(s, threshold)
    every = (peaks, troughs)
    # a drop cut by the segment's ends is not a whole cycle
    whole = (peaks > 0) & (troughs < s.size - 1)
    peaks, troughs = peaks[whole], troughs[whole]
    if peaks.size:
        # only the major drops of the cycle: not the small wiggles within a slip
        amps = s[peaks] - s[troughs]
        major = amps >= MAJOR_DROP * amps.max()
        peaks, troughs = peaks[major], troughs[major]
    return every, peaks, troughs


def _stick_slip_cycle(s: np.ndarray, t: np.ndarray, peaks: np.ndarray, troughs: np.ndarray):
    """(kind, spike amplitude N, period s) of a segment whose late force range and drops
    make it a stick-slip candidate, from its late major drops (``peaks``, ``troughs``
    into force ``s`` at times ``t``): steady when the drops decay."""
    amps = s[peaks] - s[troughs]
    decaying = amps.size >= 3 and amps[-1] < 0.5 * amps[0]
    if decaying:
        return "steady", math.nan, math.nan
    period = math.nan
    late_peak_t = t[peaks]
    if late_peak_t.size >= 2:
        period = float(np.mean(np.diff(late_peak_t)))
    return "stick_slip", float(np.mean(amps)), period


def _segment(index: int, a: int, b: int, t, V, smooth, threshold: float):
    """The :class:`Segment` of samples ``[a, b)`` of the smoothed force, judged against
    ``threshold`` (N), and its drops (peaks, troughs: indices into the trace)."""
    t_end = float(t[b]) if b < t.size else float(t[-1] + (t[-1] - t[-2]))
    v = float(V[a])
    s = smooth[a:b]
    mid = (b - a) // 2
    late = s[mid:] if b - a >= 2 else s
    (every_peak, every_trough), peaks, troughs = _cycle_drops(s, threshold)
    is_late = peaks >= mid
    n_late = int(np.count_nonzero(is_late))
    late_range = float(np.ptp(late)) if late.size else 0.0
    kind, amplitude, period = "steady", math.nan, math.nan
    if v == 0:
        kind = "stop"
    elif late_range > threshold and peaks.size >= 2 and n_late >= 1:
        kind, amplitude, period = _stick_slip_cycle(s, t[a:b], peaks[is_late], troughs[is_late])
    segment = Segment(
        index=index,
        t_start=float(t[a]),
        t_end=t_end,
        V=v,
        kind=kind,
        n_samples=b - a,
        mean_force=float(np.mean(late)),
        peak_force=float(np.max(late)),
        late_range=late_range,
        n_drops=int(peaks.size),
        n_late_drops=n_late,
        spike_amplitude=amplitude,
        period=period,
    )
    return segment, (every_peak + a, every_trough + a)


def _transitions(segments: list[Segment]) -> list[Transition]:
    """The interval-censored transitions between neighbouring moving segments: stick slip
    then steady going up, steady then stick slip going down."""
    transitions = []
    for before, after in itertools.pairwise(segments):
        if before.kind == "stop" or after.kind == "stop" or before.V == after.V:
            continue
        step = abs(after.V - before.V)
        if after.V > before.V and before.kind == "stick_slip" and after.kind == "steady":
            direction = "up"
        elif after.V < before.V and before.kind == "steady" and after.kind == "stick_slip":
            direction = "down"
        else:
            continue
        lo, hi = min(before.V, after.V), max(before.V, after.V)
        transitions.append(
            Transition(
                direction,
                0.5 * (lo + hi),
                step / math.sqrt(12.0),
                before.V,
                after.V,
                after.t_start,
                after.index,
                Vc_lo=lo,
                Vc_hi=hi,
            )
        )
    return transitions


def _stop_spikes(segments: list[Segment], bounds, drops_of, smooth):
    """The stiction spike after each stop between two moving segments, steady before it,
    and notes on the stops skipped or restarted at another velocity."""
    spikes, notes = [], []
    for j, seg in enumerate(segments):
        if seg.kind != "stop":
            continue
        if j == 0 or j + 1 == len(segments):
            notes.append(f"stop at t = {seg.t_start:g} s: not between two moving segments; skipped")
            continue
        before, after = segments[j - 1], segments[j + 1]
        if after.kind == "stop" or before.kind == "stop":
            continue
        if before.kind != "steady":
            notes.append(
                f"stop at t = {seg.t_start:g} s: the block was in stick slip before it, so "
                "there is no steady force to measure a spike from; skipped"
            )
            continue
        a, b = bounds[after.index]
        peaks, _ = drops_of[after.index]
        end = int(peaks[0]) + 1 if peaks.size else b
        peak = float(np.max(smooth[a:end]))
        spikes.append(
            StopSpike(
                stop_time=seg.duration,
                V=after.V,
                spike=peak - before.mean_force,
                steady_force=before.mean_force,
                peak_force=peak,
                t_restart=after.t_start,
                segment=after.index,
            )
        )
        if after.V != before.V:
            notes.append(
                f"stop at t = {seg.t_start:g} s: restarted at {after.V:g} m/s, not at the "
                f"{before.V:g} m/s slid at before; the spike is measured from the earlier force"
            )
    return spikes, notes


# ----------------------------------------------------------------------------------------
# the extractor


def extract_features(
    t, F, V, k: float, *, noise: float | None = None, ratio: float = DEFAULT_RATIO
) -> TraceFeatures:
    """Segments, transitions and stop-start spikes of a force trace.

    Parameters
    ----------
    t : array_like
        Time, s (increasing).
    F : array_like
        Spring force, N.
    V : array_like
        Drive velocity at each sample, m/s (>= 0; 0 while stopped).
    k : float
        Spring stiffness, N/m (only recorded).
    noise : float, optional
        Force noise sigma, N; estimated from the trace (:func:`estimate_noise`) if omitted.
    ratio : float
        Stick slip needs a late force range (and drops) of at least ``ratio`` sigma.
    """
    t = np.asarray(t, float)
    F = np.asarray(F, float)
    V = np.asarray(V, float)
    problems = _trace_problems(t, F, V, ratio, noise)
    if problems:
        raise InputError("; ".join(problems))
    sigma = estimate_noise(F) if noise is None else float(noise)
    span = float(np.max(F) - np.min(F))
    floor = max(RELATIVE_FLOOR * span, 0.1 * RELATIVE_FLOOR * float(np.max(np.abs(F))), 1e-30)
    threshold = max(ratio * sigma, floor)
    smooth = _smooth(F, sigma, floor)
    segments: list[Segment] = []
    drops_of: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    bounds = _segments(V)
    for index, (a, b) in enumerate(bounds):
        segment, drops_of[index] = _segment(index, a, b, t, V, smooth, threshold)
        segments.append(segment)
    spikes, notes = _stop_spikes(segments, bounds, drops_of, smooth)
    return TraceFeatures(
        k=float(k),
        noise=sigma,
        threshold=threshold,
        segments=tuple(segments),
        transitions=tuple(_transitions(segments)),
        stop_spikes=tuple(spikes),
        notes=tuple(notes),
    )


def trace_features(trace, **kwargs) -> TraceFeatures:
    """:func:`extract_features` of a loaded :class:`calib.io.Trace`."""
    return extract_features(trace.t, trace.F, trace.V, trace.k, **kwargs)
