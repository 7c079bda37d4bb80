"""Velocity steps and holds of a load-point record.

A velocity-step or slide-hold-slide test drives the load point at piecewise-constant
velocity: its displacement is piecewise linear in time (a hold has v = 0). From a
noisy displacement record (or a velocity record, piecewise constant), this module
finds the segments of constant velocity and fits each one.

Method (all steps work on the samples themselves, with gaps in time allowed):

1. **Noise.** sigma of the record from the median absolute deviation of the
   residual of each sample from the line through its two neighbours (displacement;
   the residual of a first difference, for a velocity), which a piecewise-linear
   signal does not disturb except at its few corners. Real records have correlated
   noise, so the variance used in the statistics below is the long-run variance:
   sigma^2 times the ratio of the scatter of means of 16 samples to what white
   noise would give (never less than 1).
2. **Candidates.** At window half-widths h = 4, 8, 16, ... samples, the slope
   (mean, for a velocity) of the h samples before each sample is compared with that
   of the h samples after it; local maxima of the difference over its standard
   error above :data:`CANDIDATE_Z` are candidate breakpoints. Short holds show at
   small h, small velocity changes at large h.
3. **Selection.** The exact optimal partition among the candidates minimises
   chi^2 (sum of squared residuals of a straight line per segment, over the
   long-run variance) + (d + 2) ln(n) per segment (BIC: slope, intercept and
   location; d = 0 for a velocity record), with segments of at least
   ``min_samples`` samples.

   Costs and window slopes come from prefix sums (pairwise, so their rounding grows
   as log n), whose differences lose the digits the record's values share: each has a
   first-order bound on its rounding. A candidate's change needs its standard error
   and that bound; a cost at or below its bound is recomputed from the samples. A
   noise-free record (whose variance is only the floor of its resolution) so gets
   neither spurious candidates nor spurious segments.
4. **Refinement.** Each breakpoint moves to the sample that minimises the
   squared residual of a continuous two-line (hinge) fit between its neighbouring
   breakpoints (a jump, for a velocity record).
5. **Fit and merge.** Each segment gets a least-squares slope (velocity) with a
   standard error from its own residuals, inflated by (1 + rho)/(1 - rho) for their
   lag-1 autocorrelation rho (AR(1)). Neighbours whose velocities differ by less
   than 3 combined standard errors, or by less than ``min_relative_change`` of the
   larger, are merged, and so are two neighbouring holds.

Each segment records ``t_next``, when the next one begins: ``time_at_velocity`` (for a
hold, the hold time) runs from its first sample to the next segment's, one sample
interval more than ``duration``, which spans its own samples.

A segment is a **hold** when its velocity is within 3 standard errors of zero or
below ``hold_velocity`` (default: 1e-3 of the largest |velocity| of the record);
otherwise the first segment is **initial** and the others are a **step up** or a
**step down** from the segment before.

All values SI (s, m, m/s).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from calib.errors import InputError

#: a candidate breakpoint needs a change of at least this many standard errors
CANDIDATE_Z = 4.0
#: candidates kept per window scale
CANDIDATES_PER_SCALE = 400
#: samples per block mean in the long-run-variance estimate
LONG_RUN_BLOCK = 16
#: default shortest segment, samples
MIN_SAMPLES = 5
#: neighbours closer than this many combined standard errors are merged
MERGE_Z = 3.0

KINDS = ("initial", "step_up", "step_down", "hold", "transition")


@dataclass(frozen=True)
class LoadPointSegment:
    """One segment of constant load-point velocity (SI).

    Attributes
    ----------
    index : int
        Position in the record, 0-based.
    kind : str
        ``"initial"`` (the first segment, when it is not a hold), ``"step_up"``,
        ``"step_down"`` (velocity higher / lower than the segment before, not counting
        transitions), ``"hold"``, or ``"transition"`` (a short segment between two
        velocities: the machine's ramp from one to the other).
    velocity : float
        Least-squares load-point velocity over the segment, m/s.
    velocity_err : float
        Its standard error, m/s (AR(1)-inflated; see the module notes).
    velocity_before : float
        Velocity of the segment before (before its transitions), m/s (NaN for the first).
    t_start, t_end : float
        Time of the first and of the last sample of the segment, s.
    displacement_start, displacement_end : float
        The segment's fitted load-point displacement at ``t_start`` and ``t_end``, m.
    i_start, i_end : int
        Sample range ``[i_start, i_end)`` of the segment.
    t_change : float
        When the velocity began to change towards this segment's, s: the start of the
        transition segments just before it, else ``t_start``.
    t_next : float
        When the next segment begins, s: the time of its first sample (for the last
        segment, ``t_end`` plus the segment's median sample interval).

    Notes
    -----
    :attr:`duration` spans the segment's own samples, one interval short of the time the
    load point kept this velocity; :attr:`time_at_velocity` is that time (for a hold:
    the hold time, e.g. 10 s for a 10 s hold sampled every 0.1 s, not 9.9 s).
    """

    index: int
    kind: str
    velocity: float
    velocity_err: float
    velocity_before: float
    t_start: float
    t_end: float
    displacement_start: float
    displacement_end: float
    i_start: int
    i_end: int
    t_change: float
    t_next: float

    @property
    def n_samples(self) -> int:
        return self.i_end - self.i_start

    @property
    def duration(self) -> float:
        """t_end - t_start: the time between the segment's first and last samples, s
        (one sample interval less than :attr:`time_at_velocity`)."""
        return self.t_end - self.t_start

    @property
    def time_at_velocity(self) -> float:
        """How long the load point kept this segment's velocity, s: from its first sample
        to the next segment's first sample (``t_next - t_start``; the velocity changes
        between the two samples at each end, so this is the time between the changes to
        within one sample interval). For a hold, the hold time."""
        return self.t_next - self.t_start

    @property
    def is_hold(self) -> bool:
        return self.kind == "hold"


@dataclass(frozen=True)
class LoadPointHistory:
    """The segments of a load-point record and how they were found (SI).

    Attributes
    ----------
    segments : tuple of LoadPointSegment
        In time order; they cover every sample.
    source : str
        ``"displacement"`` or ``"velocity"``: what the segments were fitted to.
    noise : float
        Sample-to-sample noise sigma of that record (m, or m/s for a velocity).
    long_run_factor : float
        Long-run variance over sigma^2 (1 for white noise).
    hold_velocity : float
        Velocities at or below this (m/s) count as holds.
    notes : tuple of str
    """

    segments: tuple[LoadPointSegment, ...]
    source: str
    noise: float
    long_run_factor: float
    hold_velocity: float
    notes: tuple[str, ...] = field(default=())

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times at which a segment starts (after the first), s."""
        return tuple(s.t_start for s in self.segments[1:])

    @property
    def steps(self) -> tuple[LoadPointSegment, ...]:
        """The segments that are velocity steps (up or down)."""
        return tuple(s for s in self.segments if s.kind in ("step_up", "step_down"))

    @property
    def holds(self) -> tuple[LoadPointSegment, ...]:
        return tuple(s for s in self.segments if s.kind == "hold")

    @property
    def hold_times(self) -> tuple[float, ...]:
        """How long each hold held the load point, s (:attr:`LoadPointSegment.time_at_velocity`
        of :attr:`holds`)."""
        return tuple(s.time_at_velocity for s in self.holds)

    def velocity_at(self, n: int) -> np.ndarray:
        """The fitted velocity (m/s) at each of the ``n`` samples (piecewise constant)."""
        out = np.empty(n)
        for s in self.segments:
            out[s.i_start : s.i_end] = s.velocity
        return out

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

        out = clean(asdict(self))
        for seg, d in zip(self.segments, out["segments"], strict=True):
            d["duration"] = seg.duration
            d["time_at_velocity"] = seg.time_at_velocity
            d["n_samples"] = seg.n_samples
        out["hold_times"] = list(self.hold_times)
        return out


# ----------------------------------------------------------------------------------------
# prefix sums and least-squares costs


def _prefix(x: np.ndarray) -> np.ndarray:
    """``[0, x0, x0 + x1, ...]``, summed pairwise: the rounding error of each prefix grows
    as log2(n) (a sequential ``cumsum``'s grows as n, and on an exact record it does)."""
    n = x.size
    if n <= 16:
        return np.concatenate([np.zeros(1), np.cumsum(x)])
    m = n // 2
    p = _prefix(x[0 : 2 * m : 2] + x[1 : 2 * m : 2])  # p[i]: the first 2 i samples
    out = np.empty(n + 1)
    out[0 : 2 * m + 1 : 2] = p
    out[1 : 2 * m : 2] = p[:-1] + x[0 : 2 * m : 2]
    if n % 2:
        out[n] = p[m] + x[n - 1]
    return out


class _Sums:
    """Prefix sums of 1, t, t^2, y, t y, y^2 (t and y centred) for O(1) segment fits.

    A cost from prefix sums is a difference of large numbers: its rounding error is of
    order eps times the sums up to the segment, not eps times the segment's own residual.
    :meth:`sse_resolution` bounds that error; below it, :meth:`accurate_sse` computes the
    residual from the samples (a noise-free record's residuals are far below it)."""

    def __init__(self, t: np.ndarray, y: np.ndarray):
        self.t0, self.y0 = float(t[0]), float(y[0])
        tc = t - self.t0
        yc = y - self.y0
        # scale t to O(1) so that t^2 sums keep their precision
        self.ts = float(np.max(np.abs(tc))) or 1.0
        tc = tc / self.ts
        self.tc, self.yc = tc, yc
        self.n = np.arange(t.size + 1, dtype=float)
        self.st = _prefix(tc)
        self.stt = _prefix(tc * tc)
        self.sy = _prefix(yc)
        self.sty = _prefix(tc * yc)
        self.syy = _prefix(yc * yc)
        # sums of the absolute terms (t >= 0 here), for the rounding-error bounds
        self.ay = _prefix(np.abs(yc))
        self.aty = _prefix(np.abs(tc * yc))
        # relative rounding error of a prefix: pairwise levels, the cumsum of <= 16 at
        # the bottom, and a factor 2 to spare
        self.acc = 2.0 * (2.0 * math.log2(max(t.size, 2)) + 17.0) * np.finfo(float).eps

    def sse_resolution(self, a, b, degree: int):
        """An upper bound (first order in eps) on the rounding error of :meth:`sse` for
        samples [a, b)."""
        eps, acc = np.finfo(float).eps, self.acc
        n = self.n[b] - self.n[a]
        sy = self.sy[b] - self.sy[a]
        syy = self.syy[b] - self.syy[a]
        dsy = acc * (self.ay[b] + self.ay[a])
        dsyy = acc * (self.syy[b] + self.syy[a])
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            out = dsyy + 2.0 * np.abs(sy) * dsy / n + 4.0 * eps * syy
            if degree == 1:
                st = self.st[b] - self.st[a]
                stt = self.stt[b] - self.stt[a]
                sty = self.sty[b] - self.sty[a]
                dst = acc * (self.st[b] + self.st[a])
                dstt = acc * (self.stt[b] + self.stt[a])
                dsty = acc * (self.aty[b] + self.aty[a])
                sxx = stt - st * st / n
                sxy = sty - st * sy / n
                dsxx = dstt + 2.0 * st * dst / n + 4.0 * eps * stt
                dsxy = dsty + (st * dsy + np.abs(sy) * dst) / n + 4.0 * eps * np.abs(sty)
                out = out + np.where(
                    sxx > dsxx,
                    2.0 * np.abs(sxy) * dsxy / sxx + sxy * sxy * dsxx / (sxx * sxx),
                    np.inf,
                )
        return np.nan_to_num(out, nan=np.inf)

    def sse(self, a, b, degree: int):
        """Sum of squared residuals of a polynomial of ``degree`` (0 or 1) fitted to
        samples [a, b) (arrays allowed)."""
        n = self.n[b] - self.n[a]
        sy = self.sy[b] - self.sy[a]
        syy = self.syy[b] - self.syy[a]
        with np.errstate(invalid="ignore", divide="ignore"):
            out = syy - sy * sy / n
            if degree == 1:
                st = self.st[b] - self.st[a]
                stt = self.stt[b] - self.stt[a]
                sty = self.sty[b] - self.sty[a]
                sxx = stt - st * st / n
                sxy = sty - st * sy / n
                out = out - np.where(sxx > 0, sxy * sxy / np.where(sxx > 0, sxx, 1.0), 0.0)
        return np.maximum(out, 0.0)

    def slope(self, a, b):
        """Slope (in y per unscaled t) and sxx (scaled) of the line fitted to [a, b)."""
        n = self.n[b] - self.n[a]
        st = self.st[b] - self.st[a]
        stt = self.stt[b] - self.stt[a]
        sy = self.sy[b] - self.sy[a]
        sty = self.sty[b] - self.sty[a]
        with np.errstate(invalid="ignore", divide="ignore"):
            sxx = stt - st * st / n
            slope = (sty - st * sy / n) / sxx
        return slope / self.ts, sxx * self.ts * self.ts

    def mean(self, a, b):
        n = self.n[b] - self.n[a]
        return (self.sy[b] - self.sy[a]) / n

    def window_slopes(self, h: int):
        """Slope and sxx of the lines fitted to the h samples before and after each
        sample i = h .. n - h (slices, not gathers: this runs over the whole record)."""
        n = self.n.size - 1

        def fit(a0, a1, b0, b1):
            cnt = self.n[b0:b1] - self.n[a0:a1]
            st = self.st[b0:b1] - self.st[a0:a1]
            stt = self.stt[b0:b1] - self.stt[a0:a1]
            sy = self.sy[b0:b1] - self.sy[a0:a1]
            sty = self.sty[b0:b1] - self.sty[a0:a1]
            with np.errstate(invalid="ignore", divide="ignore"):
                sxx = stt - st * st / cnt
                slope = (sty - st * sy / cnt) / sxx
            return slope / self.ts, sxx * self.ts * self.ts

        left = fit(0, n - 2 * h + 1, h, n - h + 1)  # samples [i - h, i)
        right = fit(h, n - h + 1, 2 * h, n + 1)  # samples [i, i + h)
        return left, right

    def slope_resolution(self, a, b):
        """An upper bound (first order in eps) on the rounding error of :meth:`slope` for
        samples [a, b), in y per unscaled t (arrays)."""
        eps, acc = np.finfo(float).eps, self.acc
        n = self.n[b] - self.n[a]
        st = self.st[b] - self.st[a]
        stt = self.stt[b] - self.stt[a]
        sy = self.sy[b] - self.sy[a]
        sty = self.sty[b] - self.sty[a]
        dst = acc * (self.st[b] + self.st[a])
        dsy = acc * (self.ay[b] + self.ay[a])
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            sxx = stt - st * st / n
            slope = (sty - st * sy / n) / sxx
            dsxx = acc * (self.stt[b] + self.stt[a]) + 2.0 * st * dst / n + 4.0 * eps * stt
            dsxy = acc * (self.aty[b] + self.aty[a])
            dsxy = dsxy + (st * dsy + np.abs(sy) * dst) / n + 4.0 * eps * np.abs(sty)
            err = np.where(sxx > dsxx, (dsxy + np.abs(slope) * dsxx) / sxx, np.inf)
        return np.nan_to_num(err, nan=np.inf) / self.ts

    def mean_resolution(self, a, b):
        """An upper bound on the rounding error of :meth:`mean` for samples [a, b)."""
        return self.acc * (self.ay[b] + self.ay[a]) / (self.n[b] - self.n[a])

    def accurate_sse(self, a, b, degree: int):
        """:meth:`sse`, recomputed from the samples where the prefix sums cannot resolve it
        (a noise-free record's lines, short segments of a long record)."""
        a, b = np.broadcast_arrays(np.atleast_1d(a), np.atleast_1d(b))
        out = np.array(self.sse(a, b, degree), dtype=float)
        for k in np.flatnonzero(out <= self.sse_resolution(a, b, degree)):
            out[k] = _segment_sse(self.tc, self.yc, int(a[k]), int(b[k]), degree)
        return out


def _segment_sse(t: np.ndarray, y: np.ndarray, a: int, b: int, degree: int) -> float:
    """Sum of squared residuals of a polynomial of ``degree`` fitted to samples [a, b),
    from the samples about their own means."""
    yy = y[a:b] - y[a:b].mean()
    if degree == 1 and b - a > 1:
        tt = t[a:b] - t[a:b].mean()
        sxx = float(np.dot(tt, tt))
        if sxx > 0:
            yy = yy - (float(np.dot(tt, yy)) / sxx) * tt
    return float(np.dot(yy, yy))


def _noise(t: np.ndarray, y: np.ndarray, degree: int) -> float:
    """Robust sample noise sigma of a piecewise-linear (degree 1) or piecewise-constant
    (degree 0) signal."""
    if degree == 0:
        if y.size < 3:
            return 0.0
        r = np.diff(y) / math.sqrt(2.0)
    else:
        if y.size < 4:
            return 0.0
        dt0 = t[1:-1] - t[:-2]
        dt1 = t[2:] - t[1:-1]
        w = dt0 / (dt0 + dt1)  # weight of the right neighbour in the interpolation
        r = y[1:-1] - ((1 - w) * y[:-2] + w * y[2:])
        r = r / np.sqrt(1.0 + (1 - w) ** 2 + w**2)
    return float(1.4826 * np.median(np.abs(r - np.median(r))))


def _long_run_factor(t: np.ndarray, y: np.ndarray, degree: int, sigma: float) -> float:
    """Variance of block means of :data:`LONG_RUN_BLOCK` samples over sigma^2/m (>= 1)."""
    m = LONG_RUN_BLOCK
    nb = y.size // m
    if nb < 8 or sigma <= 0:
        return 1.0
    tb = t[: nb * m].reshape(nb, m).mean(axis=1)
    yb = y[: nb * m].reshape(nb, m).mean(axis=1)
    sigma_b = _noise(tb, yb, degree)
    return max(1.0, m * sigma_b**2 / sigma**2)


def sample_noise(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(sigma, long-run factor) of a signal that is smooth on the sampling scale (a
    friction record, a load-point displacement): sigma from the residual of each sample
    from the line through its neighbours (median absolute deviation), the factor as in
    the module notes (the variance of means of m samples is factor sigma^2 / m)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    sigma = _noise(t, y, 1)
    return sigma, _long_run_factor(t, y, 1, sigma)


def _candidates(sums: _Sums, n: int, degree: int, var: float, min_samples: int) -> np.ndarray:
    """Candidate breakpoints (sample indices) from windowed comparisons at many scales."""
    found: list[np.ndarray] = []
    h = max(2, min_samples // 2 + 1) if degree == 0 else max(3, min_samples // 2 + 1)
    while 2 * h <= n:
        i = np.arange(h, n - h + 1)
        if degree == 1:
            (s_left, sxx_l), (s_right, sxx_r) = sums.window_slopes(h)
            with np.errstate(invalid="ignore", divide="ignore"):
                change = np.abs(s_right - s_left)
                noise = var / sxx_l + var / sxx_r
        else:
            change = np.abs(sums.mean(i, i + h) - sums.mean(i - h, i))
            noise = np.full(i.size, 2.0 * var / h)
        with np.errstate(invalid="ignore", divide="ignore"):
            z = change / np.sqrt(noise)
        z = np.nan_to_num(z, nan=0.0, posinf=1e300)
        # where it would count, the change's rounding bound joins its standard error (a
        # noise-free record's changes below it are the prefix sums' rounding)
        big = np.flatnonzero(z > CANDIDATE_Z)
        if big.size:
            at = i[big]
            if degree == 1:
                rounding = sums.slope_resolution(at - h, at) + sums.slope_resolution(at, at + h)
            else:
                rounding = sums.mean_resolution(at - h, at) + sums.mean_resolution(at, at + h)
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                zb = change[big] / np.sqrt(noise[big] + rounding**2)
            z[big] = np.nan_to_num(zb, nan=0.0, posinf=1e300)
        # local maxima within +-h/2, above the threshold
        if z.size:
            from scipy.ndimage import maximum_filter1d

            peak = (z >= maximum_filter1d(z, size=max(3, h | 1), mode="nearest")) & (
                z > CANDIDATE_Z
            )
            idx = np.flatnonzero(peak)
            if idx.size > CANDIDATES_PER_SCALE:
                idx = idx[np.argsort(z[idx])[-CANDIDATES_PER_SCALE:]]
            found.append(i[idx])
        h *= 2
    if not found:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.concatenate(found)).astype(np.int64)


def _select(
    sums: _Sums, n: int, cands: np.ndarray, degree: int, var: float, min_samples: int
) -> list[int]:
    """Exact optimal partition among candidate breakpoints (penalised chi^2)."""
    cands = cands[(cands >= min_samples) & (cands <= n - min_samples)]
    pos = np.concatenate([[0], cands, [n]]).astype(np.int64)
    penalty = (degree + 2) * math.log(max(n, 2))
    best = np.full(pos.size, np.inf)
    prev = np.zeros(pos.size, dtype=np.int64)
    best[0] = 0.0
    for j in range(1, pos.size):
        i = np.arange(j)
        ok = (pos[j] - pos[i] >= min_samples) & np.isfinite(best[i])
        if not ok.any():
            continue
        i = i[ok]
        cost = best[i] + sums.accurate_sse(pos[i], pos[j], degree) / var + penalty
        k = int(np.argmin(cost))
        best[j], prev[j] = cost[k], i[k]
    cuts = []
    j = pos.size - 1
    while j > 0:
        j = int(prev[j])
        if j > 0:
            cuts.append(int(pos[j]))
    return sorted(cuts)


def _hinge_sse(t: np.ndarray, y: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Squared residual of the continuous two-line fit with its corner at each of
    ``knots`` (times), over all of ``t``, ``y``."""
    tm, ym = t.mean(), y.mean()
    tc, yc = t - tm, y - ym
    scale = float(np.max(np.abs(tc))) or 1.0
    tc = tc / scale
    c = (knots - tm) / scale
    order = np.argsort(tc)
    tc, yc = tc[order], yc[order]
    n = tc.size
    zero = np.zeros(1)
    s1 = np.concatenate([zero, np.cumsum(tc)])
    s2 = np.concatenate([zero, np.cumsum(tc * tc)])
    sy = np.concatenate([zero, np.cumsum(yc)])
    sty = np.concatenate([zero, np.cumsum(tc * yc)])
    k = np.searchsorted(tc, c, side="left")  # samples before the corner
    nl = k.astype(float)
    # left part: u = t - c < 0; right part: u = t - c >= 0
    l1 = s1[k] - c * nl
    l2 = s2[k] - 2 * c * s1[k] + c * c * nl
    r1 = (s1[n] - s1[k]) - c * (n - nl)
    r2 = (s2[n] - s2[k]) - 2 * c * (s1[n] - s1[k]) + c * c * (n - nl)
    ly = sty[k] - c * sy[k]
    ry = (sty[n] - sty[k]) - c * (sy[n] - sy[k])
    syy = float(np.dot(yc, yc))
    a = np.zeros((c.size, 3, 3))
    a[:, 0, 0] = n
    a[:, 0, 1] = a[:, 1, 0] = l1
    a[:, 0, 2] = a[:, 2, 0] = r1
    a[:, 1, 1] = l2
    a[:, 2, 2] = r2
    rhs = np.stack([np.full(c.size, sy[n]), ly, ry], axis=1)
    # a corner at an end degenerates to one line: keep it solvable
    a[:, 1, 1] += 1e-300 + (l2 == 0)
    a[:, 2, 2] += 1e-300 + (r2 == 0)
    coef = np.linalg.solve(a, rhs[..., None])[..., 0]
    return syy - np.einsum("ij,ij->i", coef, rhs)


def _refine(t: np.ndarray, y: np.ndarray, cuts: list[int], degree: int, min_samples: int):
    """Move each breakpoint to the best corner (degree 1) or jump (degree 0) between its
    neighbours."""
    cuts = list(cuts)
    n = t.size
    for _ in range(2):
        for j in range(len(cuts)):
            lo = cuts[j - 1] if j > 0 else 0
            hi = cuts[j + 1] if j + 1 < len(cuts) else n
            cand = np.arange(lo + min_samples, hi - min_samples + 1)
            if cand.size == 0:
                continue
            if degree == 1:
                # the corner at a sample time: a coarse pass over the window, then every
                # sample near the best coarse one
                stride = max(1, cand.size // 2000)
                coarse = cand[::stride]
                best = int(coarse[np.argmin(_hinge_sse(t[lo:hi], y[lo:hi], t[coarse]))])
                if stride > 1:
                    cand = cand[(cand >= best - 2 * stride) & (cand <= best + 2 * stride)]
                sse_at = _hinge_sse(t[lo:hi], y[lo:hi], t[cand])
                k = int(np.argmin(sse_at))
            else:
                seg = _Sums(t[lo:hi], y[lo:hi])
                rel = cand - lo
                sse_at = seg.sse(np.zeros_like(rel), rel, 0) + seg.sse(
                    rel, np.full_like(rel, hi - lo), 0
                )
                k = int(np.argmin(sse_at))
            cuts[j] = int(cand[k])
    return cuts


class _Scale:
    """The long-run factor F(b): variance of the mean of b consecutive noise samples over
    sigma^2/b, measured on the record from block means (1 for white noise)."""

    def __init__(self, t: np.ndarray, y: np.ndarray, degree: int, sigma: float, floor=0.0):
        self.sigma = sigma
        # the resolution of the record's numbers: a noise-free record is not infinitely
        # precise, and an expected error of exactly 0 would make every fit look bad
        self.floor = float(floor)
        sizes, factors = [1.0], [1.0]
        b = 2
        while y.size // b >= 64 and sigma > 0:
            nb = y.size // b
            tb = t[: nb * b].reshape(nb, b).mean(axis=1)
            yb = y[: nb * b].reshape(nb, b).mean(axis=1)
            sizes.append(float(b))
            factors.append(b * _noise(tb, yb, degree) ** 2 / sigma**2)
            b *= 2
        self.log_sizes = np.log(sizes)
        self.factors = np.maximum.accumulate(np.maximum(factors, 1.0))

    def __call__(self, b: float) -> float:
        return float(np.interp(math.log(max(b, 1.0)), self.log_sizes, self.factors))

    def variance(self, b: float) -> float:
        """Long-run variance at scale b: b times the variance of a mean of b samples
        (never below the square of the record's resolution)."""
        return max(self.sigma**2 * self(b), self.floor**2)


@dataclass
class _Seg:
    """A segment being built: sample range [a, b) and the groups of sample ranges fitted,
    each group with its own intercept (a jump of the sensor between groups); glitches
    are left out of every group."""

    a: int
    b: int
    groups: list
    transition: bool = False
    v: float = math.nan
    err: float = math.nan
    y0: float = math.nan
    y1: float = math.nan
    expected_err: float = math.nan  # the error the record's noise alone would give


def _fit(seg: _Seg, t: np.ndarray, y: np.ndarray, degree: int, scale: _Scale) -> _Seg:
    """Velocity (common slope, or mean, over the groups), its standard error and the
    fitted ends; each group has its own intercept, so a jump of the sensor cannot bias
    the slope."""
    resid = []
    ranges = [r for g in seg.groups for r in g]
    n = sum(b - a for a, b in ranges)
    if degree == 0:
        vals = np.concatenate([y[a:b] for a, b in ranges])
        v = float(np.mean(vals))
        r = vals - v
        var_res = float(np.dot(r, r)) / max(n - 1, 1) if n > 1 else math.nan
        resid = [r]
        white = 1.0 / n
    else:
        sxx = sxy = 0.0
        stats = []
        for g in seg.groups:
            tt = np.concatenate([t[a:b] for a, b in g])
            yy = np.concatenate([y[a:b] for a, b in g])
            tm, ym = tt.mean(), yy.mean()
            dt = tt - tm
            stats.append((tm, ym, dt, yy - ym))
            sxx += float(np.dot(dt, dt))
            sxy += float(np.dot(dt, yy - ym))
        v = sxy / sxx if sxx > 0 else math.nan
        for _tm, _ym, dt, dy in stats:
            resid.append(dy - v * dt)
        sse = sum(float(np.dot(r, r)) for r in resid)
        var_res = sse / max(n - len(seg.groups) - 1, 1)
        tm0, ym0 = stats[0][0], stats[0][1]
        tm1, ym1 = stats[-1][0], stats[-1][1]
        # the ends of the segment, not of its groups: a glitch left out at an end of the
        # segment is covered by the line of the group next to it
        seg.y0 = float(ym0 + v * (t[seg.a] - tm0))
        seg.y1 = float(ym1 + v * (t[seg.b - 1] - tm1))
        white = 1.0 / sxx if sxx > 0 else math.nan
    # correlated noise: the long-run variance is the larger of the residuals' variance
    # times their AR(1) factor and the record's long-run variance at a third of the
    # segment (the scale that sets a slope)
    num = sum(float(np.dot(r[1:], r[:-1])) for r in resid if r.size > 1)
    den = sum(float(np.dot(r, r)) for r in resid)
    rho = min(max(num / den, 0.0), 0.99) if den > 0 and n > 4 else 0.0
    record = scale.variance(n / 3.0)
    seg.v = float(v)
    if n > 2 and math.isfinite(var_res) and math.isfinite(white):
        seg.err = math.sqrt(white * max(var_res * (1 + rho) / (1 - rho), record))
    seg.expected_err = math.sqrt(white * record) if math.isfinite(white) else math.nan
    return seg


def _jumps(left: _Seg, right: _Seg, t, y, v: float, scale: _Scale) -> bool:
    """Whether the record jumps between ``left`` and ``right`` (a glitch between them left
    out): the mean residuals of up to 50 samples on either side, about a common line of
    slope ``v``, differ by more than 4 of their long-run errors."""
    (la, lb), (ra, rb) = left.groups[-1][-1], right.groups[0][0]
    m = min(50, lb - la, rb - ra)
    if m < 2 or not math.isfinite(v):
        return False
    tl, yl = t[lb - m : lb], y[lb - m : lb]
    tr, yr = t[ra : ra + m], y[ra : ra + m]
    ref = t[lb - 1]
    jump = float(np.mean(yr - v * (tr - ref)) - np.mean(yl - v * (tl - ref)))
    # the long-run variance, never below the record's resolution (a noise-free record's
    # rounding is no jump)
    err = math.sqrt(2.0 * scale.variance(m) / m)
    return abs(jump) > 4.0 * err


def _record_problems(t: np.ndarray, displacement, velocity):
    """The record of :func:`detect_segments` as floats, its degree (1 for a displacement,
    0 for a velocity), its name, and the problems of its shape and values."""
    if (displacement is None) == (velocity is None):
        raise InputError("detect_segments: give displacement or velocity (one of them)")
    y = np.asarray(displacement if displacement is not None else velocity, dtype=float)
    degree = 1 if displacement is not None else 0
    what = "displacement" if degree == 1 else "velocity"
    problems = []
    if t.ndim != 1 or y.shape != t.shape:
        problems.append(f"t and {what} must be 1-D and equally long, got {t.shape}, {y.shape}")
    elif t.size < 2:
        problems.append(f"need at least 2 samples, got {t.size}")
    else:
        if not (np.isfinite(t).all() and np.isfinite(y).all()):
            problems.append(f"t and {what} must be finite")
        elif not (np.diff(t) > 0).all():
            problems.append("t must increase strictly")
    return y, degree, what, problems


def _option_problems(min_samples, min_relative_change, hold_velocity, glitch_fraction):
    """The problems of the options of :func:`detect_segments`, one message each."""
    problems = []
    if not (isinstance(min_samples, int | np.integer) and min_samples >= 3):
        problems.append(f"min_samples must be an integer >= 3, got {min_samples!r}")
    if not (math.isfinite(min_relative_change) and 0 <= min_relative_change < 1):
        problems.append(f"min_relative_change must be in [0, 1), got {min_relative_change!r}")
    if hold_velocity is not None and not (math.isfinite(hold_velocity) and hold_velocity >= 0):
        problems.append(f"hold_velocity must be >= 0 (m/s), got {hold_velocity!r}")
    if not (math.isfinite(glitch_fraction) and 0 <= glitch_fraction < 1):
        problems.append(f"glitch_fraction must be in [0, 1), got {glitch_fraction!r}")
    return problems


def _breakpoints(t: np.ndarray, y: np.ndarray, degree: int, var: float, min_samples: int):
    """Breakpoints of the record (steps 2 to 4 of the module notes): candidates, the
    optimal partition among them, each refined on a hinge (or jump) fit."""
    n = t.size
    sums = _Sums(t, y)
    cands = _candidates(sums, n, degree, var, min_samples)
    cuts = _select(sums, n, cands, degree, var, min_samples)
    return _refine(t, y, cuts, degree, min_samples)


def _is_clean(s: _Seg) -> bool:
    """Its residuals look like the record's noise (a glitch's do not)."""
    return math.isfinite(s.err) and s.err <= 2.0 * s.expected_err


def _hold_velocity(segs: list[_Seg], hold_velocity: float | None) -> float:
    """|velocity| (m/s) at or below which a segment is a hold: ``hold_velocity``, or 1e-3
    of the largest velocity of the segments that are not glitches."""
    trusted = [abs(s.v) for s in segs if math.isfinite(s.v) and _is_clean(s)]
    vmax = max(trusted or [abs(s.v) for s in segs if math.isfinite(s.v)] or [0.0])
    return 1e-3 * vmax if hold_velocity is None else float(hold_velocity)


def _neighbours(segs: list[_Seg], j: int) -> tuple[_Seg | None, _Seg | None]:
    """The segments before and after ``segs[j]`` (None at an end)."""
    left = segs[j - 1] if j > 0 else None
    right = segs[j + 1] if j + 1 < len(segs) else None
    return left, right


@dataclass(frozen=True, eq=False)
class _Merger:
    """Step 5 of the module notes on one record: which neighbouring segments are one,
    which short ones are transitions and which are glitches left out.

    ``hold_v`` is the hold velocity, m/s; the other thresholds are those of
    :func:`detect_segments`.
    """

    t: np.ndarray
    y: np.ndarray
    degree: int
    scale: _Scale
    hold_v: float
    min_relative_change: float
    glitch_fraction: float

    def is_hold(self, s: _Seg) -> bool:
        """Whether ``s`` is a hold: at most the hold velocity, or within 3 standard
        errors of 0 when its error can be trusted."""
        if abs(s.v) <= self.hold_v:
            return True
        return _is_clean(s) and abs(s.v) <= MERGE_Z * s.err

    def distinctness(self, s1: _Seg, s2: _Seg) -> float:
        """|v1 - v2| over what counts as a real change (< 1: one segment)."""
        if self.is_hold(s1) and self.is_hold(s2):
            return 0.0
        e1 = s1.err if math.isfinite(s1.err) else 0.0
        e2 = s2.err if math.isfinite(s2.err) else 0.0
        limit = max(
            MERGE_Z * math.hypot(e1, e2), self.min_relative_change * max(abs(s1.v), abs(s2.v))
        )
        diff = abs(s1.v - s2.v)
        return diff / limit if limit > 0 else (0.0 if diff == 0 else math.inf)

    def join(self, group: list[_Seg], skip: _Seg | None = None) -> _Seg:
        """One segment of neighbours; with a glitch ``skip`` left out between two of them,
        the two sides share an intercept unless the record jumps across the glitch."""
        t, y, degree, scale = self.t, self.y, self.degree, self.scale
        kept = [s for s in group if s is not skip]
        groups = [list(g) for g in kept[0].groups]
        for s in kept[1:]:
            first = [list(g) for g in s.groups]
            if skip is not None and degree == 1 and len(kept) == 2:
                trial = _fit(_Seg(kept[0].a, s.b, groups + first), t, y, degree, scale)
                separate = _jumps(kept[0], s, t, y, trial.v, scale)
            else:
                separate = False
            if separate:
                groups += first
            else:
                groups[-1] += first[0]
                groups += first[1:]
        return _fit(_Seg(group[0].a, group[-1].b, groups), t, y, degree, scale)

    def extent(self, s: _Seg) -> tuple[float, float]:
        """(duration, distance slid) of a segment."""
        duration = float(self.t[s.b - 1] - self.t[s.a])
        return duration, abs(s.v) * duration

    def is_short(self, segs: list[_Seg], j: int) -> bool:
        """Lasts less than glitch_fraction of a sliding neighbour, and slides less than
        glitch_fraction of what it slides (velocity-step protocols keep either the time
        or the distance of their steps comparable)."""
        s, fraction = segs[j], self.glitch_fraction
        if s.transition or self.is_hold(s) or fraction <= 0:
            return False
        duration, distance = self.extent(s)
        for i in (j - 1, j + 1):
            if 0 <= i < len(segs) and not self.is_hold(segs[i]):
                nb_duration, nb_distance = self.extent(segs[i])
                if duration < fraction * nb_duration and distance < fraction * nb_distance:
                    return True
        return False

    def merge(self, segs: list[_Seg]) -> int:
        """Merge ``segs`` in place until every neighbour is distinct and no short segment
        is left but transitions; returns the number of glitches left out."""
        n_glitches = 0
        while len(segs) > 1:
            short = [self.is_short(segs, j) for j in range(len(segs))]
            # 1. neighbours that are not distinct become one segment
            if self._join_least_distinct(segs, short):
                continue
            # 2. the shortest short segment: a transition, or a glitch left out and joined
            # to its neighbours
            shorts = [j for j in range(len(segs)) if short[j]]
            if not shorts:
                break
            j = min(shorts, key=lambda i: self.extent(segs[i])[1])
            if self._is_transition(segs, j):
                segs[j].transition = True
                continue
            n_glitches += 1
            self._leave_out(segs, j)
        return n_glitches

    def _join_least_distinct(self, segs: list[_Seg], short: list[bool]) -> bool:
        """Join the least distinct pair of neighbours, when it is not distinct; whether
        one was joined. Short segments and transitions are not joined here: a short
        segment's own error is too uncertain to merge it by velocity."""
        usable = [not sh for sh in short]
        scores = [
            self.distinctness(a, b)
            if usable[j] and usable[j + 1] and not (a.transition or b.transition)
            else math.inf
            for j, (a, b) in enumerate(itertools.pairwise(segs))
        ]
        j = int(np.argmin(scores))
        if scores[j] < 1.0:
            segs[j : j + 2] = [self.join(segs[j : j + 2])]
            return True
        return False

    def _is_transition(self, segs: list[_Seg], j: int) -> bool:
        """Whether short ``segs[j]`` is the machine's ramp: its velocity lies between its
        sliding neighbours', distinct from both."""
        left, right = _neighbours(segs, j)
        s = segs[j]
        return (
            left is not None
            and right is not None
            and not (self.is_hold(left) or self.is_hold(right))
            and (left.v < s.v < right.v or left.v > s.v > right.v)
            and self.distinctness(left, s) >= 1.0
            and self.distinctness(s, right) >= 1.0
        )

    def _leave_out(self, segs: list[_Seg], j: int) -> None:
        """Leave glitch ``segs[j]`` out, joined to both neighbours when they are one
        segment, else to the one whose velocity is closer to its own."""
        left, right = _neighbours(segs, j)
        s = segs[j]
        if left is not None and right is not None and self.distinctness(left, right) < 1.0:
            segs[j - 1 : j + 2] = [self.join([left, s, right], skip=s)]
        elif left is None or (right is not None and abs(right.v - s.v) < abs(left.v - s.v)):
            segs[j : j + 2] = [self.join([s, right], skip=s)]
        else:
            segs[j - 1 : j + 1] = [self.join([left, s], skip=s)]


def _t_next(segs: list[_Seg], index: int, t: np.ndarray) -> float:
    """When the segment after ``segs[index]`` begins, s (for the last one: its last
    sample plus its median sample interval)."""
    if index + 1 < len(segs):
        return float(t[segs[index + 1].a])
    s = segs[index]
    interval = float(np.median(np.diff(t[s.a : s.b]))) if s.b - s.a > 1 else 0.0
    return float(t[s.b - 1]) + interval


def _kind(s: _Seg, index: int, previous: float, is_hold) -> str:
    """The kind of segment ``s`` (see :data:`KINDS`), ``previous`` the velocity before it
    (m/s, transitions not counted)."""
    if is_hold(s):
        return "hold"
    if s.transition:
        return "transition"
    if index == 0:
        return "initial"
    return "step_up" if s.v > previous else "step_down"


def _history_segments(segs: list[_Seg], t, y, degree: int, is_hold) -> list[LoadPointSegment]:
    """The :class:`LoadPointSegment` of each merged segment: its kind, the velocity before
    it and when the change towards it began (transitions not counted)."""
    if degree == 0:
        # displacement of a velocity record: its trapezoid integral from 0
        disp = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    out = []
    previous = math.nan  # velocity before, not counting transitions
    t_change = None
    for index, s in enumerate(segs):
        y0, y1 = s.y0, s.y1
        if degree == 0:
            y0, y1 = float(disp[s.a]), float(disp[s.b - 1])
        kind = _kind(s, index, previous, is_hold)
        out.append(
            LoadPointSegment(
                index=index,
                kind=kind,
                velocity=float(s.v),
                velocity_err=float(s.err),
                velocity_before=float(previous),
                t_start=float(t[s.a]),
                t_end=float(t[s.b - 1]),
                displacement_start=float(y0),
                displacement_end=float(y1),
                i_start=int(s.a),
                i_end=int(s.b),
                t_change=float(t[s.a]) if t_change is None else t_change,
                t_next=_t_next(segs, index, t),
            )
        )
        if kind == "transition":
            t_change = float(t[s.a]) if t_change is None else t_change
        else:
            previous, t_change = float(s.v), None
    return out


def detect_segments(
    t,
    displacement=None,
    velocity=None,
    *,
    min_samples: int = MIN_SAMPLES,
    min_relative_change: float = 0.05,
    hold_velocity: float | None = None,
    glitch_fraction: float = 0.1,
) -> LoadPointHistory:
    """Segments of constant load-point velocity: velocity steps and holds.

    Parameters
    ----------
    t : array_like
        Time, s (strictly increasing; gaps allowed).
    displacement : array_like, optional
        Load-point displacement, m (piecewise linear, with noise). Preferred when given.
    velocity : array_like, optional
        Load-point velocity, m/s (piecewise constant, with noise), when there is no
        displacement.
    min_samples : int
        Shortest segment, samples (>= 3).
    min_relative_change : float
        Neighbours whose velocities differ by less than this fraction of the larger are
        one segment (default 5 %).
    hold_velocity : float, optional
        |velocity| (m/s) at or below which a segment is a hold (default: 1e-3 of the
        largest |velocity|; a segment within 3 standard errors of 0 is a hold too).
    glitch_fraction : float
        A segment that is not a hold, and lasts and slides less than this fraction of
        what a sliding neighbour does, is short: a **transition** (the ramp of the machine
        between two velocities) when its velocity lies between its neighbours', else a
        glitch of the record (a jump of the sensor), which is left out of the fits and
        joined to its neighbours. 0 keeps every segment.

    Returns
    -------
    LoadPointHistory

    Raises
    ------
    InputError
        For arrays of different lengths, non-finite values, a time that does not
        increase, or fewer than 2 samples.
    """
    t = np.asarray(t, dtype=float)
    y, degree, what, problems = _record_problems(t, displacement, velocity)
    problems += _option_problems(min_samples, min_relative_change, hold_velocity, glitch_fraction)
    if problems:
        raise InputError("detect_segments: " + "; ".join(problems))
    n = t.size
    notes: list[str] = []
    sigma = _noise(t, y, degree)
    span = float(np.ptp(y)) or 1.0
    floor = 1e-9 * span + 1e-300
    scale = _Scale(t, y, degree, sigma, floor)
    factor = scale(LONG_RUN_BLOCK)
    var = max(sigma * sigma * factor, floor * floor)
    if n >= 2 * min_samples:
        cuts = _breakpoints(t, y, degree, var, min_samples)
    else:
        cuts = []
        notes.append(f"{n} samples: too few to look for steps; one segment")
    bounds = [0, *cuts, n]
    segs = [
        _fit(_Seg(a, b, [[(a, b)]]), t, y, degree, scale) for a, b in itertools.pairwise(bounds)
    ]
    hold_v = _hold_velocity(segs, hold_velocity)
    merger = _Merger(t, y, degree, scale, hold_v, min_relative_change, glitch_fraction)
    n_glitches = merger.merge(segs)
    if n_glitches:
        notes.append(
            f"{n_glitches} short excursion(s) of the record (sensor jumps or noise) left out "
            "of the velocity fits and joined to their neighbours"
        )
    return LoadPointHistory(
        segments=tuple(_history_segments(segs, t, y, degree, merger.is_hold)),
        source=what,
        noise=sigma,
        long_run_factor=factor,
        hold_velocity=hold_v,
        notes=tuple(notes),
    )


def record_segments(record, **kwargs) -> LoadPointHistory:
    """The segments of a :class:`calib.io.FrictionRecord`: on its displacement column when
    the file has one, those of the whole-run segmentation
    (:func:`calib.io.runs.run_history`: per sampling regime, resets removed, every segment
    persisting over a displacement well above the noise); else :func:`detect_segments`
    on its velocity column. ``kwargs`` (options of :func:`detect_segments`) select
    :func:`detect_segments` on the displacement instead."""
    source = record.info.column_sources.get("load_point_displacement")
    if source is not None and source.how != "derived":
        if kwargs:
            return detect_segments(record.t, displacement=record.load_point_displacement, **kwargs)
        from calib.io.runs import run_history

        return run_history(record.t, record.load_point_displacement)[0]
    return detect_segments(record.t, velocity=record.load_point_velocity, **kwargs)


def numbered_changes(history: LoadPointHistory) -> list[int]:
    """The segments (indices into ``history.segments``) that ``calib fit --steps``
    numbers 1, 2, ...: each velocity step and each hold after a slide (a slide that
    follows a hold belongs to the hold's slide-hold-slide, and a change with no slide
    before it is not numbered)."""
    segs = history.segments
    slides = [i for i, s in enumerate(segs) if s.kind not in ("transition", "hold")]
    changes = []
    for i, s in enumerate(segs):
        if i == 0 or s.kind not in ("step_up", "step_down", "hold"):
            continue
        previous = [j for j in range(i) if segs[j].kind != "transition"]
        if s.kind != "hold" and previous and segs[previous[-1]].kind == "hold":
            continue  # the slide after a hold belongs to the hold's window
        if not any(j < i for j in slides):
            continue  # nothing steady before it
        changes.append(i)
    return changes
