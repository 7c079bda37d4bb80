"""Slide-hold-slide holds measured on a friction record: healing and relaxation (SI).

The quantities are those of :func:`calib.simulation.rsf_protocols.slide_hold_slide`,
measured on sampled, noisy friction instead of a simulation:

* ``mu_steady`` -- the friction of the slide before the hold;
* ``relaxation`` = Delta mu_min = mu_steady - the lowest friction during the hold (up to
  the reload);
* ``peak`` = Delta mu_peak = the highest friction on reload - mu_steady;
* the healing rate beta = d(Delta mu_peak)/d(log10 t_hold) over the holds of a record
  (:func:`calib.simulation.rsf_protocols.healing_rate`, weighted least squares).

How each is measured (``sigma`` and the long-run factor ``L`` of the record's noise from
:func:`calib.io.segments.sample_noise`; the variance of a mean of n samples is
L sigma^2 / n, so correlated noise widens every error):

1. **Hold time**: from the hold segment's first sample (``t_start``) to the next
   segment's first sample.
2. **mu_steady**: the mean of the last :data:`STEADY_FRACTION` of the samples of the
   slide before the hold (at least :data:`MIN_SAMPLES`), after dropping samples more than
   :data:`CLIP` robust standard deviations from their median (robust to spikes);
   standard error sigma sqrt(L / n).
3. **Lowest friction**: the relaxation is smooth, so a quadratic in time is fitted to
   the last :data:`STEADY_FRACTION` of the hold's samples (at least :data:`MIN_SAMPLES`)
   and a straight line to the first :data:`RELOAD_SAMPLES` samples of the reload; the
   reload starts where they cross (a kink between two samples), and the lowest friction
   is the least of the quadratic from its first sample to that time.
4. **Peak**: the samples of the slide after the hold, smoothed by a running mean of
   :data:`SMOOTH_SAMPLES` (only to locate the maximum); the samples around it whose
   smoothed friction is within :data:`PEAK_BAND` sigma of the maximum (at least
   :data:`PEAK_HALF_WIDTH` on each side, not before the reload) get a least-squares
   quadratic, whose vertex is the peak. The raw maximum of noisy samples is biased up
   (1.3 sigma on the test records, sigma 2e-4 at 10 Hz); the vertex is not, to within
   0.1 standard error for a band of 2.5 sigma (measured over 60 noise draws: a band of
   4 sigma biases the peak down by 0.5 standard error, as the quadratic misses the
   asymmetric peak; one of 1.5 sigma up by 0.25, as the band follows the noise).

A hold during which the normal stress changes (the medians of the 20 samples before
and after it, or at its start and end, differ by more than 5 %; given
``normal_stress``) is not a healing measurement: its friction drops or rises with the
normal stress, not with the contacts' aging. It is left out of the holds and of the
healing rate, and a note says so.

Standard errors of the fitted values are those of the least-squares coefficients with
the record's sigma (times sqrt(L)), at the located time; Delta mu_peak and Delta mu_min
add mu_steady's in quadrature. On noise-free input (sigma = 0) the windows shrink to
:data:`PEAK_HALF_WIDTH` samples a side and the errors are 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.errors import InputError
from calib.io.segments import LoadPointHistory, sample_noise
from calib.simulation.rsf_protocols import has_healing_rate, healing_rate

#: fraction of the slide before a hold (and of the hold) whose samples are used
STEADY_FRACTION = 0.25
#: fewest samples of a steady mean or of the fit of the end of a hold
MIN_SAMPLES = 5
#: samples further than this many robust standard deviations from the median are
#: dropped from the steady mean
CLIP = 3.0
#: samples of the reload in the straight line that locates its start
RELOAD_SAMPLES = 3
#: running-mean width (samples) that locates the peak
SMOOTH_SAMPLES = 5
#: the peak's quadratic uses the samples within this many sigma of the smoothed maximum
PEAK_BAND = 2.5
#: fewest samples on each side of the peak in its quadratic
PEAK_HALF_WIDTH = 2


@dataclass(frozen=True)
class HoldMeasurement:
    """One hold of a friction record, measured (SI; times are record times, s).

    Attributes
    ----------
    t_start : float
        First sample of the hold, s.
    hold_time : float
        From ``t_start`` to the first sample of the next segment, s.
    v_slide : float
        Load-point velocity of the slide before the hold, m/s.
    mu_steady, mu_steady_err : float
        Mean friction over the end of the slide before the hold, and its standard error.
    n_steady : int
        Samples in that mean.
    mu_min, t_min : float
        Lowest friction during the hold (to the start of the reload) and its time, s.
    relaxation, relaxation_err : float
        Delta mu_min = mu_steady - mu_min and its standard error.
    mu_peak, t_peak : float
        Highest friction on reload and its time, s.
    peak, peak_err : float
        Delta mu_peak = mu_peak - mu_steady and its standard error.
    """

    t_start: float
    hold_time: float
    v_slide: float
    mu_steady: float
    mu_steady_err: float
    n_steady: int
    mu_min: float
    t_min: float
    relaxation: float
    relaxation_err: float
    mu_peak: float
    t_peak: float
    peak: float
    peak_err: float


@dataclass(frozen=True)
class HealingMeasurement:
    """The holds of a record and its healing rate.

    Attributes
    ----------
    holds : tuple of HoldMeasurement
        In time order.
    noise : float
        Sample noise sigma of the friction used for the errors.
    long_run_factor : float
        Long-run variance over sigma^2 (1 for white noise).
    beta_heal, beta_heal_err : float
        d(Delta mu_peak)/d(log10 t_hold) per decade and its standard error (NaN with fewer
        than two distinct hold times).
    notes : tuple of str
        Holds that could not be measured, and why.
    """

    holds: tuple[HoldMeasurement, ...]
    noise: float
    long_run_factor: float
    beta_heal: float
    beta_heal_err: float
    notes: tuple[str, ...] = ()


def measure_holds(
    t,
    mu,
    history: LoadPointHistory,
    *,
    noise: tuple[float, float] | None = None,
    normal_stress=None,
) -> HealingMeasurement:
    """Measure every hold of a friction record (:mod:`module notes <calib.analysis.healing>`).

    Parameters
    ----------
    t : (n,) s, increasing
        Sample times (record times: those of ``history``'s segments). May be a part of
        the record: holds whose slides fall outside it are skipped.
    mu : (n,)
        Friction coefficient at ``t``.
    history : LoadPointHistory
        The record's load-point segments (:func:`calib.io.record_segments`).
    noise : (sigma, long-run factor), optional
        The noise of ``mu`` (default: measured on ``mu`` by
        :func:`calib.io.segments.sample_noise`); (0, 1) for a noise-free curve such as a
        law's prediction.
    normal_stress : (n,) Pa, optional
        The normal stress at ``t``. A hold during which it changes (see
        :func:`normal_stress_change`) is not a healing measurement: it is left out, with
        a note, of the holds and of the healing rate.
    """
    t = np.asarray(t, float)
    mu = np.asarray(mu, float)
    problems = []
    if t.ndim != 1 or t.shape != mu.shape:
        problems.append(f"t and mu must be 1-d of one length, got shapes {t.shape}, {mu.shape}")
    elif t.size > 1 and not np.all(np.diff(t) > 0):
        problems.append("t must be strictly increasing")
    if t.shape == mu.shape and not np.all(np.isfinite(mu)):
        problems.append(f"mu has {int(np.sum(~np.isfinite(mu)))} non-finite values")
    if problems:
        raise InputError("measure_holds: " + "; ".join(problems))
    sigma, factor = sample_noise(t, mu) if noise is None else (float(noise[0]), float(noise[1]))
    scale = sigma * math.sqrt(max(factor, 1.0))
    segs = list(history.segments)
    holds, notes = [], []
    for i, seg in enumerate(segs):
        if seg.kind != "hold":
            continue
        before = [s for s in segs[:i] if s.kind != "transition"]
        after = [j for j in range(i + 1, len(segs)) if segs[j].kind != "transition"]
        label = f"hold at t = {seg.t_start:.6g} s"
        if not before or before[-1].kind == "hold" or not after or segs[after[0]].kind == "hold":
            notes.append(f"{label}: no slide before and after it; not measured")
            continue
        if normal_stress is not None:
            change = normal_stress_change(t, normal_stress, before[-1], seg, segs[after[0]])
            if change is not None:
                notes.append(
                    f"{label}: the normal stress changed during it ({change[0] / 1e6:.4g} -> "
                    f"{change[1] / 1e6:.4g} MPa), so it is not a healing measurement; left "
                    "out of the holds and of the healing rate"
                )
                continue
        slide, t_reload = before[-1], segs[i + 1].t_start
        j_end = after[0] + 1
        t_slide_end = segs[j_end].t_start if j_end < len(segs) else math.inf
        try:
            holds.append(_measure(t, mu, slide, seg, t_reload, t_slide_end, scale))
        except _NotMeasured as exc:
            notes.append(f"{label}: {exc}; not measured")
    beta, beta_err = math.nan, math.nan
    times = [h.hold_time for h in holds]
    if has_healing_rate(times):
        errors = [h.peak_err for h in holds]
        beta, beta_err = healing_rate(times, [h.peak for h in holds], errors)
    return HealingMeasurement(tuple(holds), sigma, factor, beta, beta_err, tuple(notes))


def normal_stress_change(t, normal_stress, slide, hold, reslide, rows: int = 20):
    """(before, after) normal stress (Pa) when it changes across a hold, else None: the
    medians of the last ``rows`` samples of the slide before it and of the first of the
    slide after it, or of the first and last of the hold itself, differ by more than
    :data:`calib.io.runs.NORMAL_TOLERANCE` (5 %) of the larger."""
    from calib.io.runs import NORMAL_TOLERANCE

    t = np.asarray(t, float)
    sn = np.asarray(normal_stress, float)

    def median(a: float, b: float, last: bool) -> float:
        idx = np.flatnonzero((t >= a) & (t <= b))
        if idx.size == 0:
            return math.nan
        idx = idx[-rows:] if last else idx[:rows]
        return float(np.median(sn[idx]))

    pairs = [
        (median(slide.t_start, slide.t_end, True), median(reslide.t_start, reslide.t_end, False)),
        (median(hold.t_start, hold.t_end, False), median(hold.t_start, hold.t_end, True)),
    ]
    for s0, s1 in pairs:
        finite = math.isfinite(s0) and math.isfinite(s1)
        if finite and abs(s1 - s0) > NORMAL_TOLERANCE * max(abs(s0), abs(s1)):
            return s0, s1
    return None


class _NotMeasured(Exception):
    pass


def _measure(t, mu, slide, hold, t_reload, t_slide_end, scale) -> HoldMeasurement:
    """One hold: ``slide`` before it, the reload at ``t_reload``, the slide after it to
    ``t_slide_end`` (s)."""
    # the slide itself: not a deceleration ramp (a transition) between it and the hold
    in_slide = np.flatnonzero((t >= slide.t_start) & (t <= slide.t_end))
    in_hold = np.flatnonzero((t >= hold.t_start) & (t < t_reload))
    in_reload = np.flatnonzero((t >= t_reload) & (t < t_slide_end))
    if in_slide.size < MIN_SAMPLES or in_hold.size < MIN_SAMPLES:
        raise _NotMeasured(f"fewer than {MIN_SAMPLES} samples in the slide before or the hold")
    if in_reload.size < 2 * PEAK_HALF_WIDTH + 1:
        raise _NotMeasured("too few samples after the reload")
    # steady friction before the hold
    last = in_slide[-max(MIN_SAMPLES, int(STEADY_FRACTION * in_slide.size)) :]
    window = mu[last]
    centre = float(np.median(window))
    spread = 1.4826 * float(np.median(np.abs(window - centre)))
    kept = window if spread == 0 else window[np.abs(window - centre) <= CLIP * spread]
    mu_steady = float(np.mean(kept))
    steady_err = scale / math.sqrt(kept.size)

    # lowest friction: the end of the hold, to where the reload starts
    end = in_hold[-max(MIN_SAMPLES, int(STEADY_FRACTION * in_hold.size)) :]
    quad = _Poly(t[end], mu[end], 2, scale)
    first = in_reload[:RELOAD_SAMPLES]
    line = _Poly(t[first], mu[first], 1, scale)
    t_kink = _crossing(quad, line, float(t[end[-1]]), float(t[first[0]]))
    t_min, mu_min = quad.extreme(float(t[end[0]]), t_kink, "min")

    # peak on reload
    y = mu[in_reload]
    smooth = y if scale == 0 else _running_mean(y, SMOOTH_SAMPLES)
    j = int(np.argmax(smooth))
    band = smooth >= smooth[j] - PEAK_BAND * scale
    lo, hi = j, j
    while lo > 0 and band[lo - 1]:
        lo -= 1
    while hi < y.size - 1 and band[hi + 1]:
        hi += 1
    lo = max(0, min(lo, j - PEAK_HALF_WIDTH))
    hi = min(y.size - 1, max(hi, j + PEAK_HALF_WIDTH))
    idx = in_reload[lo : hi + 1]
    peak_fit = _Poly(t[idx], mu[idx], 2, scale)
    t_peak, mu_peak = peak_fit.extreme(float(t[idx[0]]), float(t[idx[-1]]), "max")

    return HoldMeasurement(
        t_start=float(hold.t_start),
        hold_time=float(hold.time_at_velocity),  # = t_reload - t_start
        v_slide=float(slide.velocity),
        mu_steady=mu_steady,
        mu_steady_err=steady_err,
        n_steady=int(kept.size),
        mu_min=mu_min,
        t_min=t_min,
        relaxation=mu_steady - mu_min,
        relaxation_err=math.hypot(steady_err, quad.error(t_min)),
        mu_peak=mu_peak,
        t_peak=t_peak,
        peak=mu_peak - mu_steady,
        peak_err=math.hypot(steady_err, peak_fit.error(t_peak)),
    )


class _Poly:
    """Least-squares polynomial of ``degree`` in (t - t[0]), with the covariance of its
    coefficients for sample noise ``scale``."""

    def __init__(self, t: np.ndarray, y: np.ndarray, degree: int, scale: float):
        self.t0 = float(t[0])
        A = np.vander(t - self.t0, degree + 1, increasing=True)
        self.coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        self.cov = np.linalg.inv(A.T @ A) * scale**2
        self.degree = degree

    def _row(self, x: float) -> np.ndarray:
        return (x - self.t0) ** np.arange(self.degree + 1)

    def __call__(self, x: float) -> float:
        return float(self._row(x) @ self.coef)

    def error(self, x: float) -> float:
        r = self._row(x)
        return float(math.sqrt(max(r @ self.cov @ r, 0.0)))

    def extreme(self, a: float, b: float, kind: str) -> tuple[float, float]:
        """(time, value) of the maximum or minimum of the polynomial over [a, b]."""
        candidates = [a, b]
        if self.degree == 2 and self.coef[2] != 0:
            vertex = self.t0 - self.coef[1] / (2 * self.coef[2])
            if a < vertex < b:
                candidates.append(float(vertex))
        values = [self(x) for x in candidates]
        i = int(np.argmax(values) if kind == "max" else np.argmin(values))
        return candidates[i], values[i]


def _crossing(left: _Poly, right: _Poly, a: float, b: float) -> float:
    """Where ``left`` (the hold) meets ``right`` (the reload) in [a, b] (s): the start of
    the reload; an end of the interval when they do not cross inside it."""
    f_a, f_b = left(a) - right(a), left(b) - right(b)
    if f_a <= 0:
        return a
    if f_b >= 0:
        return b
    for _ in range(80):  # bisection: f is a quadratic, any root in [a, b] will do
        m = 0.5 * (a + b)
        if left(m) - right(m) > 0:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def _running_mean(y: np.ndarray, width: int) -> np.ndarray:
    """Centred running mean of ``width`` samples (shorter at the ends)."""
    half = width // 2
    c = np.concatenate(([0.0], np.cumsum(y)))
    i = np.arange(y.size)
    lo = np.maximum(i - half, 0)
    hi = np.minimum(i + half + 1, y.size)
    return (c[hi] - c[lo]) / (hi - lo)
