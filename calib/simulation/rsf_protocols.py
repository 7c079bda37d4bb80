"""Laboratory protocols on the dry rate-and-state laws (SI units throughout).

* :func:`velocity_steps` -- a sequence of load-point velocity steps, up and down:
  the direct effect and the new steady state of each (:class:`VelocityStepResult`).
* :func:`slide_hold_slide` -- slide, hold for a time, slide again: the relaxation
  during the hold (Delta mu_min), the peak on reload above the steady value
  (Delta mu_peak) and the states at the end of the hold (:class:`SlideHoldSlide`).
* :func:`healing_curve` -- slide-hold-slide at several hold times and the healing
  rate beta_heal = d(Delta mu_peak)/d(log10 t_hold) (:class:`HealingCurve`).
* :func:`healing_rate` -- that slope from any hold times and peaks (weighted when the
  peaks have errors); :mod:`calib.analysis.healing` uses it on measured records.

Each run starts in steady sliding (:func:`calib.simulation.rate_state.simulate`) and
samples the friction densely where extremes occur (geometric spacing after each change
of drive). Each extreme is then refined: the run is repeated with
:data:`REFINE_SAMPLES` samples between the neighbours of the extreme sample, and the
extreme of those is refined by a parabola through its three nearest samples (a
parabola on the first samples alone was off by 2e-7 in one peak: measured).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from calib.errors import InputError
from calib.simulation.protocols import DriveHistory
from calib.simulation.rate_state import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    RateStateTrajectory,
    as_rate_state_law,
    simulate,
)

#: samples per drive segment (geometric from the start of the segment, then linear)
SEGMENT_SAMPLES = 800
#: samples of the second run across the bracket of each extreme
REFINE_SAMPLES = 401


def _segment_times(t0: float, duration: float, n: int, first: float) -> np.ndarray:
    """Sample times in [t0, t0 + duration]: dense just after t0, where transients start."""
    first = min(first, duration / n)
    geo = t0 + np.geomspace(first, duration, n // 2)
    lin = t0 + np.linspace(0.0, duration, n - n // 2)
    return np.unique(np.concatenate(([t0], geo, lin)))


def _times(drive: DriveHistory, first: float, n: int = SEGMENT_SAMPLES) -> np.ndarray:
    starts = drive.start_times
    parts = [_segment_times(s, d, n, first) for s, d in zip(starts, drive.durations, strict=True)]
    t = np.unique(np.concatenate(parts))
    return t[t <= drive.total_time]


def _extreme(t: np.ndarray, x: np.ndarray, i: int, kinks=()) -> tuple[float, float]:
    """(time, value) of the extreme at sample i, refined by a parabola through i-1, i, i+1
    (not at a kink: a change of drive velocity, where the friction rate jumps)."""
    if 0 < i < x.size - 1 and t[i] not in kinks:
        t3, x3 = t[i - 1 : i + 2], x[i - 1 : i + 2]
        denom = (t3[0] - t3[1]) * (t3[0] - t3[2]) * (t3[1] - t3[2])
        if denom != 0:
            A = (
                t3[2] * (x3[1] - x3[0]) + t3[1] * (x3[0] - x3[2]) + t3[0] * (x3[2] - x3[1])
            ) / denom
            B = (
                t3[2] ** 2 * (x3[0] - x3[1])
                + t3[1] ** 2 * (x3[2] - x3[0])
                + t3[0] ** 2 * (x3[1] - x3[2])
            ) / denom
            if A != 0:
                tv = -B / (2 * A)
                if t3[0] <= tv <= t3[2]:
                    C = x3[0] - A * t3[0] ** 2 - B * t3[0]
                    return float(tv), float(A * tv * tv + B * tv + C)
    return float(t[i]), float(x[i])


def _refine(law, values, drive, v_init, traj, indices, kinds, rtol, atol):
    """[(time, value)] of each extreme (kind 'max' or 'min') near traj.t[index]."""
    kinks = set(drive.start_times.tolist()) | {drive.total_time}
    edges = np.array(sorted(kinks))
    brackets = []
    for i in indices:
        lo = traj.t[max(i - 1, 0)]
        hi = traj.t[min(i + 1, traj.t.size - 1)]
        inside = edges[(edges > lo) & (edges < hi)]
        brackets.append(np.unique(np.concatenate((np.linspace(lo, hi, REFINE_SAMPLES), inside))))
    t = np.unique(np.concatenate(brackets))
    fine = simulate(law, values, drive, t, v_init=v_init, rtol=rtol, atol=atol)
    out = []
    for b, kind in zip(brackets, kinds, strict=True):
        sel = (fine.t >= b[0]) & (fine.t <= b[-1])
        ft, fm = fine.t[sel], fine.mu[sel]
        j = int(np.argmax(fm) if kind == "max" else np.argmin(fm))
        out.append(_extreme(ft, fm, j, kinks))
    return out


def _first_time_scale(law, values, velocities) -> float:
    """A time short enough to sample the start of a transient: a/(k v) and Dc/v."""
    vmax = max(max(velocities), 1e-300)
    d = {**law.defaults(), **values}
    dc = min(float(d[law.state_name("Dc", i)]) for i in range(law.states))
    scales = [dc / vmax]
    k = float(d.get("k", math.inf))
    if math.isfinite(k):
        scales.append(float(d["a"]) / (k * vmax))
    return 1e-3 * min(scales)


# ----------------------------------------------------------------------------------------
# velocity steps


@dataclass(frozen=True)
class VelocityStep:
    """One step of the load-point velocity from ``v_before`` to ``v_after`` (m/s) at
    ``t_step`` (s).

    Attributes
    ----------
    mu_before : friction just before the step
    mu_peak, t_peak : the extreme friction after the step (a maximum for a step up,
        a minimum for a step down) and its time (s)
    mu_end : friction at the end of the segment
    direct_effect : mu_peak - mu_before (a ln(v_after/v_before) for a stiff machine)
    steady_change : mu_ss(v_after) - mu_ss(v_before), closed form ((a - sum b) ln ratio)
    """

    t_step: float
    v_before: float
    v_after: float
    mu_before: float
    mu_peak: float
    t_peak: float
    mu_end: float
    direct_effect: float
    steady_change: float


@dataclass(frozen=True)
class VelocityStepResult:
    """A velocity-step sequence: the trajectory and one :class:`VelocityStep` per step."""

    trajectory: RateStateTrajectory
    steps: tuple[VelocityStep, ...]


def velocity_steps(
    law,
    values: Mapping[str, float],
    velocities: Sequence[float],
    durations: Sequence[float] | float,
    *,
    v_init: float | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> VelocityStepResult:
    """Run load-point velocities ``velocities`` (m/s), each for its duration (s).

    The run starts in steady sliding at ``v_init`` (default: the first velocity, so
    the first segment is the reference); every change of velocity, including one from
    ``v_init`` to the first velocity, is a step. Velocities must be > 0.
    """
    law = as_rate_state_law(law)
    velocities = [float(v) for v in velocities]
    if isinstance(durations, int | float):
        durations = [float(durations)] * len(velocities)
    durations = [float(d) for d in durations]
    problems = []
    if not velocities or len(durations) != len(velocities):
        problems.append(
            f"give one duration per velocity (or one for all), got {len(velocities)} "
            f"velocities and {len(durations)} durations"
        )
    if any(not (math.isfinite(v) and v > 0) for v in velocities):
        problems.append(f"velocities must be > 0 (a hold is slide_hold_slide), got {velocities}")
    if problems:
        raise InputError("velocity_steps: " + "; ".join(problems))
    drive = DriveHistory(tuple(durations), tuple(velocities))
    v0 = velocities[0] if v_init is None else float(v_init)
    t = _times(drive, _first_time_scale(law, values, velocities))
    traj = simulate(law, values, drive, t, v_init=v0, rtol=rtol, atol=atol)
    checked = traj.values
    found = []  # (start, v_before, v_after, i0, i1, index of the extreme)
    previous = v0
    for start, d, v in zip(drive.start_times, drive.durations, velocities, strict=True):
        if v != previous:
            i0 = int(np.searchsorted(traj.t, start))
            i1 = int(np.searchsorted(traj.t, start + d, side="right"))
            seg = traj.mu[i0:i1]
            j = int(np.argmax(seg) if v > previous else np.argmin(seg))
            found.append((float(start), previous, v, i0, i1, i0 + j))
        previous = v
    extremes = (
        _refine(
            law,
            values,
            drive,
            v0,
            traj,
            [f[5] for f in found],
            ["max" if f[2] > f[1] else "min" for f in found],
            rtol,
            atol,
        )
        if found
        else []
    )
    steps = []
    for (start, before, after, i0, i1, _), (t_peak, mu_peak) in zip(found, extremes, strict=True):
        mu_before = float(traj.mu[i0])
        steps.append(
            VelocityStep(
                t_step=start,
                v_before=before,
                v_after=after,
                mu_before=mu_before,
                mu_peak=mu_peak,
                t_peak=t_peak,
                mu_end=float(traj.mu[i1 - 1]),
                direct_effect=mu_peak - mu_before,
                steady_change=float(
                    law.steady_friction(checked, after) - law.steady_friction(checked, before)
                ),
            )
        )
    return VelocityStepResult(trajectory=traj, steps=tuple(steps))


# ----------------------------------------------------------------------------------------
# slide-hold-slide


@dataclass(frozen=True)
class SlideHoldSlide:
    """One slide-hold-slide: slide at ``v_slide``, hold (load point at ``v_hold``, 0 for
    a true hold) for ``hold_time``, slide again at ``v_slide`` (m/s, s).

    Attributes
    ----------
    mu_steady : friction when the hold starts (the steady value at v_slide, since the
        run starts in steady sliding)
    mu_min, t_min : the lowest friction from the start of the hold to the peak on
        reload, and its time (s)
    relaxation : Delta mu_min = mu_steady - mu_min (>= 0)
    mu_peak, t_peak : the highest friction on reload and its time (s)
    peak : Delta mu_peak = mu_peak - mu_steady
    theta_end_of_hold : each state variable when the hold ends (s)
    trajectory : the simulated record
    """

    hold_time: float
    v_slide: float
    v_hold: float
    mu_steady: float
    mu_min: float
    t_min: float
    relaxation: float
    mu_peak: float
    t_peak: float
    peak: float
    theta_end_of_hold: tuple[float, ...]
    trajectory: RateStateTrajectory


def slide_hold_slide(
    law,
    values: Mapping[str, float],
    hold_time: float,
    *,
    v_slide: float | None = None,
    v_hold: float = 0.0,
    slide_before: float = 0.0,
    slide_after: float | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> SlideHoldSlide:
    """Simulate one slide-hold-slide and measure it (:class:`SlideHoldSlide`).

    Parameters
    ----------
    hold_time : s
    v_slide : m/s, default v0
    v_hold : load-point velocity during the hold, m/s (0: a true hold)
    slide_before : s of sliding at v_slide before the hold (0: the hold starts from
        steady sliding at t = 0)
    slide_after : s of sliding after the hold (default 20 Dc_max/v_slide, which passes
        the peak and most of the return to steady sliding)
    """
    law = as_rate_state_law(law)
    d = {**law.defaults(), **values}
    v_slide = float(d["v0"] if v_slide is None else v_slide)
    problems = []
    if not (math.isfinite(hold_time) and hold_time > 0):
        problems.append(f"hold_time must be > 0 s, got {hold_time!r}")
    if not (math.isfinite(v_slide) and v_slide > 0):
        problems.append(f"v_slide must be > 0 m/s, got {v_slide!r}")
    if not (math.isfinite(v_hold) and 0 <= v_hold < v_slide):
        problems.append(f"v_hold must be >= 0 and below v_slide, got {v_hold!r}")
    if not (math.isfinite(slide_before) and slide_before >= 0):
        problems.append(f"slide_before must be >= 0 s, got {slide_before!r}")
    if problems:
        raise InputError("slide_hold_slide: " + "; ".join(problems))
    dc = max(float(d[law.state_name("Dc", i)]) for i in range(law.states))
    after = 20.0 * dc / v_slide if slide_after is None else float(slide_after)
    segments = [(slide_before, v_slide)] if slide_before > 0 else []
    segments += [(float(hold_time), float(v_hold)), (after, v_slide)]
    drive = DriveHistory(tuple(s for s, _ in segments), tuple(v for _, v in segments))
    t = _times(drive, _first_time_scale(law, values, [v_slide]))
    traj = simulate(law, values, drive, t, v_init=v_slide, rtol=rtol, atol=atol)
    t_hold, t_reload = slide_before, slide_before + hold_time
    i_hold = int(np.searchsorted(traj.t, t_hold))
    i_reload = int(np.searchsorted(traj.t, t_reload))
    mu_steady = float(traj.mu[i_hold])
    ip = i_reload + int(np.argmax(traj.mu[i_reload:]))
    im = i_hold + int(np.argmin(traj.mu[i_hold : ip + 1]))
    (t_peak, mu_peak), (t_min, mu_min) = _refine(
        law, values, drive, v_slide, traj, [ip, im], ["max", "min"], rtol, atol
    )
    return SlideHoldSlide(
        hold_time=float(hold_time),
        v_slide=v_slide,
        v_hold=float(v_hold),
        mu_steady=mu_steady,
        mu_min=mu_min,
        t_min=t_min,
        relaxation=mu_steady - mu_min,
        mu_peak=mu_peak,
        t_peak=t_peak,
        peak=mu_peak - mu_steady,
        theta_end_of_hold=tuple(float(x) for x in traj.theta[:, i_reload]),
        trajectory=traj,
    )


@dataclass(frozen=True)
class HealingCurve:
    """Delta mu_peak against hold time, and the healing rate.

    Attributes
    ----------
    hold_times : (n,) s
    peak : (n,) Delta mu_peak;  relaxation : (n,) Delta mu_min
    theta_end_of_hold : (n, states) s
    beta_heal : slope of Delta mu_peak against log10(hold time), per decade (least
        squares over the holds with fit=True)
    beta_heal_error : its standard error (0 for two points)
    fit : (n,) bool, the holds the slope uses
    holds : the individual runs
    """

    hold_times: np.ndarray
    peak: np.ndarray
    relaxation: np.ndarray
    theta_end_of_hold: np.ndarray
    beta_heal: float
    beta_heal_error: float
    fit: np.ndarray
    holds: tuple[SlideHoldSlide, ...]


def healing_curve(
    law,
    values: Mapping[str, float],
    hold_times: Sequence[float],
    *,
    v_slide: float | None = None,
    fit_range: tuple[float, float] | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    **options,
) -> HealingCurve:
    """Slide-hold-slide at each hold time; beta_heal over the holds in ``fit_range``
    (s, inclusive; default: all). ``options`` go to :func:`slide_hold_slide`."""
    holds = tuple(
        slide_hold_slide(law, values, th, v_slide=v_slide, rtol=rtol, atol=atol, **options)
        for th in hold_times
    )
    th = np.array([h.hold_time for h in holds])
    peak = np.array([h.peak for h in holds])
    lo, hi = fit_range if fit_range is not None else (-np.inf, np.inf)
    fit = (th >= lo) & (th <= hi)
    if fit.sum() < 2:
        raise InputError(f"healing_curve: the fit needs at least two holds in {fit_range}")
    beta, err = healing_rate(th[fit], peak[fit])
    return HealingCurve(
        hold_times=th,
        peak=peak,
        relaxation=np.array([h.relaxation for h in holds]),
        theta_end_of_hold=np.array([h.theta_end_of_hold for h in holds]),
        beta_heal=beta,
        beta_heal_error=err,
        fit=fit,
        holds=holds,
    )


#: hold times must span at least this many decades for a healing rate (holds of one
#: length, up to the rounding of their sample times, give none)
HEALING_MIN_SPREAD = 0.01


def has_healing_rate(hold_times: Sequence[float]) -> bool:
    """Whether these hold times (s) span enough decades for a healing rate."""
    th = np.asarray(hold_times, float)
    th = th[np.isfinite(th) & (th > 0)]
    return th.size >= 2 and float(np.ptp(np.log10(th))) >= HEALING_MIN_SPREAD


def healing_rate(
    hold_times: Sequence[float], peak: Sequence[float], peak_err: Sequence[float] | None = None
) -> tuple[float, float]:
    """The healing rate beta = d(Delta mu_peak)/d(log10 t_hold) and its standard error.

    A straight line in log10(hold time) by least squares: weighted by 1/peak_err^2 when
    every error is given and > 0 (the error is then that of the stated errors), else
    unweighted, with the error from the scatter of the residuals (NaN for two holds:
    a line through two points has no scatter to measure its error by).

    Parameters
    ----------
    hold_times : (n,) s, > 0, n >= 2
    peak : (n,) Delta mu_peak of each hold
    peak_err : (n,) their standard errors, optional
    """
    th = np.asarray(hold_times, float)
    y = np.asarray(peak, float)
    problems = []
    if th.shape != y.shape or th.ndim != 1:
        problems.append(f"give one peak per hold time, got shapes {th.shape} and {y.shape}")
    elif not has_healing_rate(th):
        problems.append(
            f"the slope needs hold times spanning at least {HEALING_MIN_SPREAD} decades, "
            f"got {th.tolist()}"
        )
    if not np.all(np.isfinite(th) & (th > 0)):
        problems.append(f"hold times must be > 0 s, got {th.tolist()}")
    if problems:
        raise InputError("healing_rate: " + "; ".join(problems))
    x = np.log10(th)
    A = np.vstack([x, np.ones_like(x)]).T
    sd = None if peak_err is None else np.asarray(peak_err, float)
    if sd is not None and sd.shape == y.shape and np.all(np.isfinite(sd) & (sd > 0)):
        w = 1.0 / sd
        coef, *_ = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)
        cov = np.linalg.inv((A * (w**2)[:, None]).T @ A)
        return float(coef[0]), float(math.sqrt(cov[0, 0]))
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    dof = x.size - 2
    err = math.nan
    if dof > 0:
        cov = np.linalg.inv(A.T @ A) * float(resid @ resid) / dof
        err = float(math.sqrt(cov[0, 0]))
    return float(coef[0]), err
