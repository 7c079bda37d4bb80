"""Friction records: mu(t) in velocity steps and slide-hold-slide tests, fitted sample by sample.

A window of a record (one velocity step with the steady sliding before it, or the whole
record) is simulated with the law's compiled forward model
(:class:`calib.simulation.rate_state.ForwardModel`): steady sliding at the velocity
before the window, then the load-point velocities of the record's segments
(:func:`calib.io.segments.record_segments`), transitions and holds included. The
prediction is what the load cell measures: the spring force over the normal stress
(mu plus radiation damping and inertia when the law has them). ``v0`` is held at the
window's first velocity, so ``mu0`` is the steady friction before the step.

Options per window: a linear trend in load-point displacement, fitted, never removed
beforehand (xlook's lin_term; off by default); and the noise model:

* ``white`` -- independent Gaussian errors of scale ``sigma_mu`` (a nuisance parameter
  with the proper N ln sigma term, so its scale is constrained);
* ``ar1`` -- Gaussian AR(1) errors: lag-1 correlation ``phi`` and marginal scale
  ``sigma_mu`` (the exact likelihood of a stationary AR(1), sample to sample). Real
  residuals are correlated: 10^4 samples are not 10^4 independent points.

Least squares (the point estimates calib compares with xlook and RSFit3000) are
ordinary least squares whatever the noise model.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from calib.errors import InputError
from calib.laws.base import ParameterSpec, PriorSpec
from calib.likelihood import LOG_2PI, gaussian_log_likelihood
from calib.observables.base import Observable

NOISE_MODELS = ("white", "ar1")

#: the noise of mu, absolute (a nuisance parameter)
SIGMA = ParameterSpec(
    "sigma_mu",
    "dimensionless",
    "noise of the friction coefficient (marginal standard deviation)",
    bounds=(0.0, math.inf),
    scale="log",
    prior=PriorSpec("log-uniform", 1e-6, 0.1),
    symbol="sigma_mu",
)
#: lag-1 autocorrelation of the noise (AR(1) model)
PHI = ParameterSpec(
    "phi",
    "dimensionless",
    "lag-1 autocorrelation of the noise of mu (AR(1), sample to sample)",
    bounds=(0.0, 0.999),
    prior=PriorSpec("uniform", 0.0, 0.999),
    symbol="phi",
)
#: a linear trend of mu in load-point displacement (fitted when asked)
TREND = ParameterSpec(
    "trend",
    "inverse_length",
    "linear trend of mu per unit load-point displacement",
    bounds=(-math.inf, math.inf),
    prior=PriorSpec("uniform", -1e3, 1e3),
    search=(-10.0, 10.0),
    symbol="d mu/d x",
)
#: every nuisance parameter an observable of this module may estimate
NUISANCES = (SIGMA, PHI, TREND)

#: lag-1 autocorrelation of least-squares residuals above which the AR(1) model is chosen
AR1_THRESHOLD = 0.2


@dataclass(frozen=True, eq=False)
class FrictionRecordWindow(Observable):
    """A window of a friction record, with its load-point drive (SI).

    Attributes
    ----------
    t : ndarray
        Sample times from the window's start (record time ``t_offset``), s.
    mu : ndarray
        Measured friction coefficient.
    load_point : ndarray
        Measured load-point displacement from the window's start, m.
    drive : DriveHistory
        The load-point velocity the simulation follows (the record's fitted segments).
    v_init : float
        Steady sliding velocity before the window, m/s (v0 of the fit).
    path, window : str
        The file and which part of it ('step 1 (3 -> 10 um/s)', 'whole record').
    trend : bool
        Fit a linear trend in load-point displacement.
    noise_model : {'white', 'ar1'}
    """

    t: np.ndarray
    mu: np.ndarray
    load_point: np.ndarray
    drive: object
    v_init: float
    path: str = ""
    window: str = ""
    trend: bool = False
    noise_model: str = "white"
    residual_correlation: float = math.nan
    residual_sum_of_squares: float = math.nan
    #: the change the window is about: 'step_up', 'step_down', 'hold', or 'record'
    kind: str = "record"
    #: load-point velocity after the change (0 for a hold), m/s
    v_after: float = math.nan
    #: record time of the change, and how long the segment after it lasts (from the
    #: change to the next segment's first sample: for a hold, the hold time), s
    t_change: float = math.nan
    duration: float = math.nan
    #: record time of the window's first sample (t is counted from it), s
    t_offset: float = 0.0
    #: the record's row (0-based) of the window's first sample
    first_row: int = 0
    #: the change's number, what ``calib fit --steps`` takes (0: the whole record)
    number: int = 0
    #: normal stress before the change, Pa, as the run's segmentation gives it
    #: (:mod:`calib.io.runs`; NaN when the record has no normal-stress column)
    sigma_n: float = math.nan

    name: ClassVar[str] = "friction_record"
    label: ClassVar[str] = "friction record"
    simulates: ClassVar[bool] = True

    def __post_init__(self):
        if self.noise_model not in NOISE_MODELS:
            raise ValueError(f"noise_model must be one of {NOISE_MODELS}, got {self.noise_model!r}")
        for a in (self.t, self.mu, self.load_point):
            a.setflags(write=False)

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def description(self) -> str:
        noise = "AR(1) noise" if self.noise_model == "ar1" else "white noise"
        trend = ", linear trend" if self.trend else ""
        where = f"{self.path}: " if self.path else ""
        rows = f"rows {self.first_row}-{self.first_row + self.n - 1}"
        return f"{where}{self.window} ({self.n} samples, {rows}, {noise}{trend})"

    def nuisance(self) -> tuple[ParameterSpec, ...]:
        specs = [SIGMA]
        if self.noise_model == "ar1":
            specs.append(PHI)
        if self.trend:
            specs.append(TREND)
        return tuple(specs)

    def model_nuisance(self) -> tuple[ParameterSpec, ...]:
        return (TREND,) if self.trend else ()

    def fixed_values(self, law) -> dict[str, float]:
        """v0 is the window's first velocity: mu0 is then the steady friction before it."""
        return {"v0": float(self.v_init)} if any(s.name == "v0" for s in law.specs) else {}

    def identifiability(self, law) -> list[str]:
        velocities = {round(v, 15) for v in self.drive.velocities} | {round(self.v_init, 15)}
        if len(velocities) < 2:
            return [
                f"{self.window}: the load point never changes velocity; a rate-and-state "
                "law is not identifiable from steady sliding alone"
            ]
        return []

    # ----- predictions ------------------------------------------------------------------
    def _model(self, law):
        return _forward_model(law, self)

    def predict(self, law, values: Mapping[str, np.ndarray], stage: str) -> np.ndarray:
        """The spring force over the normal stress at the samples, shape (n_sets, n)."""
        model = self._model(law)
        names = {s.name for s in law.specs}
        run = model.run(
            {k: np.asarray(v, float) for k, v in values.items() if k in names}, v_init=self.v_init
        )
        pred = np.where(run.ok[:, None], run.spring, np.nan)
        if self.trend:
            pred = pred + np.asarray(values["trend"], float)[:, None] * self.load_point[None, :]
        return pred

    # ----- likelihood -------------------------------------------------------------------
    def log_likelihood(self, law, values, stage: str) -> np.ndarray:
        pred = self.predict(law, values, stage)
        sigma = np.asarray(values["sigma_mu"], float)[:, None]
        if self.noise_model == "white":
            ll = gaussian_log_likelihood(self.mu[None, :], pred, sigma)
        else:
            ll = ar1_log_likelihood(
                self.mu[None, :] - pred, sigma[:, 0], np.asarray(values["phi"], float)
            )
        return np.where(np.isfinite(ll), ll, -np.inf)

    noise_label = "noise of mu fitted from the residuals (their rms)"

    def nominal_cost(self) -> float:
        # the compiled forward model: measured 1.5e-4 s per set over 5408 samples
        return 3e-8 * self.n + 1e-5

    def noise_scale(self):
        return np.ones(self.n), False

    def residuals(self, law, values, stage: str):
        pred = self.predict(law, values, stage)
        r = self.mu[None, :] - pred
        return np.where(np.isfinite(r), r, 1e3), np.ones(self.n), False

    def residual_jacobian(self, law, values, stage: str, coordinates):
        """The residuals mu - f at one set and their exact derivatives: the engine's
        forward sensitivities d f/dp (:meth:`ForwardModel.run_sensitivities`), times
        dp/dx (p ln 10 for a coordinate in log10), and -load_point for the trend."""
        model = self._model(law)
        names = {s.name for s in law.specs}
        wrt = [c.spec.name for c in coordinates if c.spec.name in names]
        given = {k: np.asarray(v, float) for k, v in values.items() if k in names}
        sens = model.run_sensitivities(given, wrt, v_init=self.v_init)
        J = np.zeros((self.n, len(coordinates)))
        if not sens.run.ok[0]:
            return np.full(self.n, 1e3), J
        pred = sens.run.spring[0]
        if self.trend:
            pred = pred + float(np.ravel(values["trend"])[0]) * self.load_point
        for col, c in enumerate(coordinates):
            name = c.spec.name
            if name == "trend":
                J[:, col] = -self.load_point
            elif name in names:
                d = sens.d_spring[0, wrt.index(name)]
                if c.spec.scale == "log":
                    d = d * float(np.ravel(values[name])[0]) * math.log(10.0)
                J[:, col] = -d
            else:
                raise InputError(f"{self.window}: no derivative with respect to {name}")
        r = self.mu - pred
        bad = ~np.isfinite(r)
        if bad.any():
            r = np.where(bad, 1e3, r)
            J[bad] = 0.0
        return r, J

    def data_noise(self) -> float:
        """The noise the data show sample to sample: 1.4826 median |d mu|/sqrt(2) of
        successive differences (robust to the few large ones of a transient; for
        correlated noise it is below the marginal noise, by sqrt(1 - phi) for AR(1))."""
        d = np.diff(self.mu)
        return float(1.4826 * np.median(np.abs(d)) / math.sqrt(2.0)) if d.size > 2 else math.nan

    def initial_guess(self, law) -> dict[str, float]:
        """Closed-form guesses at the window's first change between two sliding velocities
        v0 -> v1 (none for a window without one: a hold's window, say).

        * mu0: the median friction of the steady sliding before the change;
        * a: the direct effect, the extreme of mu after the change over ln(v1/v0) (a
          stiff machine's peak; a softer one shows less, so it errs low);
        * a - b: the new steady state, mu at the end of the segment after the change;
        * Dc: the evolution distance, the load-point slip from the extreme to where
          mu - mu_ss has fallen by 1/e;
        * k (used only when k is fitted): the loading slope right after the change,
          d mu/dt = k (v1 - v0).
        Further state variables and law parameters keep their defaults."""
        v = [self.v_init, *self.drive.velocities]
        edges = np.concatenate(([0.0], np.cumsum(self.drive.durations)))
        change = next(
            (i for i in range(1, len(v)) if v[i] > 0 and v[i - 1] > 0 and v[i] != v[i - 1]),
            None,
        )
        if change is None or change - 1 >= edges.size - 1:
            return {}
        v0, v1 = v[change - 1], v[change]
        t_change, t_end = edges[change - 1], edges[min(change, edges.size - 1)]
        before = self.mu[self.t < t_change]
        after = np.nonzero((self.t >= t_change) & (self.t <= t_end))[0]
        if before.size < 3 or after.size < 10:
            return {}
        mu0 = float(np.median(before))
        seg = self.mu[after]
        log_ratio = math.log(v1 / v0)
        tail = float(np.median(seg[-max(3, seg.size // 10) :]))
        peak_at = int(np.argmax(seg) if v1 > v0 else np.argmin(seg))
        a = abs(float(seg[peak_at]) - mu0) / abs(log_ratio)
        a_minus_b = (tail - mu0) / log_ratio
        b = a - a_minus_b if a - a_minus_b > 0 else 0.5 * a
        excess = (seg[peak_at:] - tail) / (seg[peak_at] - tail) if seg[peak_at] != tail else None
        dc = math.nan
        if excess is not None:
            fallen = np.nonzero(excess < math.exp(-1.0))[0]
            if fallen.size:
                lp = self.load_point[after]
                dc = float(lp[peak_at + fallen[0]] - lp[peak_at])
        out = {"mu0": mu0, "a": a, "b": b}
        if math.isfinite(dc) and dc > 0:
            out["Dc"] = dc
        dt = np.diff(self.t[after[:4]])
        if dt.size and np.all(dt > 0):
            slope = float(np.median(np.diff(seg[:4]) / dt))
            if slope * (v1 - v0) > 0:
                out["k"] = slope / (v1 - v0)
        return {k: val for k, val in out.items() if math.isfinite(val) and val != 0}

    def chi2(self, law, values, stage: str) -> float:
        r = self.mu - self.predict(law, values, stage)[0]
        sigma = float(np.asarray(values["sigma_mu"], float).ravel()[0])
        return float(np.sum((r / sigma) ** 2))

    # ----- what the report draws ---------------------------------------------------------
    def predictive(self, law, best: Mapping[str, float], draws: Mapping[str, np.ndarray]):
        """Columns for the report: the data, the prediction at ``best`` and its residuals,
        and the 2.5/50/97.5 % band of the predicted curve over posterior ``draws`` (the
        model's uncertainty; the noise, sigma_mu, is not added)."""
        at_best = self.predict(law, {k: np.atleast_1d(v) for k, v in best.items()}, "simulation")[0]
        curves = self.predict(law, draws, "simulation")
        curves = curves[np.all(np.isfinite(curves), axis=1)]
        cols = {
            "t [s]": self.t,
            "load_point [m]": self.load_point,
            "mu": self.mu,
            "best": at_best,
            "residual": self.mu - at_best,
        }
        if curves.shape[0]:
            lo, mid, hi = np.quantile(curves, [0.025, 0.5, 0.975], axis=0)
            cols |= {"q025": lo, "median": mid, "q975": hi}
        return cols

    # ----- the noise model from the residuals -------------------------------------------
    def with_noise_model(self, residuals: np.ndarray, requested: str = "auto"):
        """A copy with the noise model chosen: AR(1) when ``requested`` says so, or, for
        'auto', when the lag-1 autocorrelation of the least-squares residuals exceeds
        :data:`AR1_THRESHOLD` (and its noise, 2/sqrt(n))."""
        r = np.asarray(residuals, float)
        r = r - np.mean(r)
        rho = float(np.sum(r[1:] * r[:-1]) / np.sum(r * r)) if r.size > 2 else 0.0
        if requested == "auto":
            chosen = "ar1" if rho > max(AR1_THRESHOLD, 2.0 / math.sqrt(max(r.size, 1))) else "white"
        else:
            chosen = requested
        return replace(
            self,
            noise_model=chosen,
            residual_correlation=rho,
            residual_sum_of_squares=float(np.sum(np.asarray(residuals, float) ** 2)),
        )

    def with_trend(self, trend: bool) -> FrictionRecordWindow:
        return replace(self, trend=bool(trend))

    # ----- predictions at other times ---------------------------------------------------
    def prediction_setup(self) -> dict:
        """The window's drive, start and options (JSON), for :meth:`at_times`."""
        return {
            "observable": self.name,
            "path": self.path,
            "window": self.window,
            "durations": list(self.drive.durations),
            "velocities": list(self.drive.velocities),
            "v_init": float(self.v_init),
            "t_offset": float(self.t_offset),
            "t_end": float(self.t[-1]) if self.n else 0.0,
            "trend": bool(self.trend),
        }

    @classmethod
    def at_times(cls, setup: Mapping, t) -> FrictionRecordWindow:
        """The window of ``setup`` (:meth:`prediction_setup`) sampled at times ``t`` (s from
        the window's first sample, within the window), with no data; the load point (for
        a trend) follows the drive."""
        from calib.simulation.protocols import DriveHistory

        t = np.asarray(t, float).ravel()
        t_end = float(setup["t_end"])
        if t.size == 0 or not np.all(np.isfinite(t)) or t.min() < 0 or t.max() > t_end:
            raise InputError(
                f"times must lie in the window {setup['window']!r}: 0 to {t_end:.6g} s from its "
                "first sample"
            )
        if np.any(np.diff(t) <= 0):
            raise InputError("times must increase")
        durations = np.asarray(setup["durations"], float)
        velocities = np.asarray(setup["velocities"], float)
        edges = np.concatenate([[0.0], np.cumsum(durations)])
        displacement = np.concatenate([[0.0], np.cumsum(durations * velocities)])
        return cls(
            t=t,
            mu=np.zeros(t.size),
            load_point=np.interp(t, edges, displacement),
            drive=DriveHistory(tuple(durations), tuple(velocities)),
            v_init=float(setup["v_init"]),
            path=str(setup.get("path", "")),
            window=str(setup.get("window", "")),
            trend=bool(setup.get("trend", False)),
            t_offset=float(setup.get("t_offset", 0.0)),
        )


def ar1_log_likelihood(residuals: np.ndarray, sigma: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Exact ln L of stationary Gaussian AR(1) residuals, per row.

    r_1 ~ N(0, sigma^2), r_t | r_{t-1} ~ N(phi r_{t-1}, sigma^2 (1 - phi^2)): sigma is the
    marginal standard deviation, phi the lag-1 correlation (0 <= phi < 1).
    """
    r = np.asarray(residuals, float)
    sigma = np.asarray(sigma, float)[:, None]
    phi = np.asarray(phi, float)[:, None]
    n = r.shape[-1]
    innovation = r[:, 1:] - phi * r[:, :-1]
    s2 = sigma**2
    one_minus = 1.0 - phi**2
    quad = r[:, :1] ** 2 / s2 + np.sum(innovation**2, axis=1, keepdims=True) / (s2 * one_minus)
    log_det = n * np.log(s2) + (n - 1) * np.log(one_minus)
    return (-0.5 * (n * LOG_2PI + log_det + quad))[:, 0]


@functools.lru_cache(maxsize=64)
def _forward_model(law, window: FrictionRecordWindow):
    """The compiled forward model of a law over a window (built once per process)."""
    from calib.simulation.rate_state import ForwardModel

    return ForwardModel(law, window.drive, window.t)


# ----------------------------------------------------------------------------------------
# windows of a record


def record_windows(
    record,
    *,
    steps="all",
    trend: bool = False,
    joint: bool = False,
    history=None,
    rows=None,
    displacement=None,
) -> list[FrictionRecordWindow]:
    """The windows of a friction record to fit.

    A window is one change of the load-point velocity: a velocity step, or a hold with
    the slide that follows it (slide-hold-slide). It starts halfway through the slide
    before the change, where sliding is taken to be steady (as xlook's and RSFit3000's
    users pick a window that starts in steady state), and ends where the next change
    begins. The whole record (``joint``) starts at its first sample, in steady sliding at
    the first velocity.

    Parameters
    ----------
    record : calib.io.FrictionRecord
    steps : 'all' or sequence of int
        Which changes (1-based, in the order of the record: steps and holds) to fit.
    trend : bool
        Fit a linear trend in load-point displacement.
    joint : bool
        One window over the whole record instead (all steps and holds in one
        simulation, sharing the law's parameters).
    history : LoadPointHistory, optional
        The record's segments (default: detected, :func:`calib.io.segments.record_segments`).
    rows : mapping of int to (int, int), optional
        Step number -> (first row, end row) of its window, instead of the default (the
        fit windows of :mod:`calib.io.runs`, which ``calib fit`` passes).
    displacement : array, optional
        The load-point displacement to use (default the record's): the record's with
        its transducer resets removed (:mod:`calib.io.runs`), which ``calib fit`` passes.
    """
    from calib.io.segments import numbered_changes, record_segments

    _check_fittable(record)
    history = history if history is not None else record_segments(record)
    segs = list(history.segments)
    slides = [i for i, s in enumerate(segs) if s.kind not in ("transition", "hold")]
    changes = numbered_changes(history)
    if joint or not changes:
        return [_window(record, segs, 0, len(segs) - 1, "whole record", trend, lp=displacement)]
    numbered = list(enumerate(changes, 1))
    if steps != "all":
        wanted = {int(s) for s in steps}
        unknown = sorted(wanted - {n for n, _ in numbered})
        if unknown:
            raise InputError(
                f"{record.path}: no step {', '.join(map(str, unknown))}; the record has "
                f"{len(changes)} (velocity steps and holds, numbered from 1)"
            )
        numbered = [(n, i) for n, i in numbered if n in wanted]
    out = []
    for n, i in numbered:
        before = max(j for j in slides if j < i)
        hold = segs[i].kind == "hold"
        last = i
        if hold:  # the hold and the slide after it
            after = [j for j in slides if j > i]
            last = after[0] if after else i
        following = [j for j in range(last + 1, len(segs)) if segs[j].kind != "transition"]
        end = following[0] - 1 if following else len(segs) - 1
        v0, v1 = segs[before].velocity, segs[i].velocity
        label = f"step {n} ({v0 * 1e6:.3g} -> {v1 * 1e6:.3g} um/s)"
        if hold:
            held = segs[i].time_at_velocity
            label = f"step {n} (hold of {held:.3g} s at {v0 * 1e6:.3g} um/s)"
        start = segs[before].i_start + (segs[before].i_end - segs[before].i_start) // 2
        stop = None
        if rows is not None and n in rows:
            start, stop = (int(x) for x in rows[n])
            end = max(j for j in range(len(segs)) if segs[j].i_start < stop)
        window = _window(
            record, segs, before, end, label, trend, i_first=start, i_last=stop, lp=displacement
        )
        out.append(
            replace(
                window,
                kind=segs[i].kind,
                number=int(n),
                v_after=0.0 if hold else float(v1),
                t_change=float(segs[i].t_change),
                duration=float(
                    segs[i].time_at_velocity if hold else segs[i].t_next - segs[i].t_change
                ),
            )
        )
    return out


def _check_fittable(record) -> None:
    """Refuse, before any fitting, a record whose friction does not change (a channel
    never recorded, a column of zeros): no law's parameters can be told from it."""
    from calib.io.plausible import constant_mu, describe_source

    flat = constant_mu(record.mu)
    if flat:
        raise InputError(
            f"{record.path}: cannot be fitted: {flat} (from "
            f"{describe_source(record.sources.get('mu'), 'mu')}); no friction law can be "
            "fitted to a friction that never changes. Is that column the recorded friction "
            "coefficient? (map another with --columns 'mu=NAME')"
        )


def _window(
    record,
    segs,
    first: int,
    last: int,
    label: str,
    trend: bool,
    i_first=None,
    i_last=None,
    lp=None,
):
    """Samples from the start of segment ``first`` (or sample ``i_first`` inside it) to
    the end of segment ``last`` (or to sample ``i_last`` inside it, exclusive).

    The simulation starts in steady sliding, so a window starts in a slide: leading
    holds and transitions are left out (an error when nothing else is left). Each
    segment drives the load point from its own first sample, transitions (the
    machine's ramps, at their fitted mean velocity) included."""
    from calib.simulation.protocols import DriveHistory

    while first < last and segs[first].kind in ("hold", "transition"):
        first, i_first = first + 1, None
    if segs[first].kind == "hold" or segs[first].velocity <= 0:
        raise InputError(
            f"{record.path}: {label}: no sliding in this window, and the simulation "
            "starts in steady sliding; choose the steps to fit with --steps"
        )
    i0 = segs[first].i_start if i_first is None else int(i_first)
    i1 = segs[last].i_end if i_last is None else int(i_last)
    t = np.asarray(record.t[i0:i1], float)
    t0 = t[0]
    edges = [t0] + [max(s.t_start, t0) for s in segs[first + 1 : last + 1]] + [t[-1]]
    velocities = [0.0 if s.kind == "hold" else max(s.velocity, 0.0) for s in segs[first : last + 1]]
    durations = np.diff(edges)
    keep = durations > 0
    drive = DriveHistory(
        tuple(float(d) for d in durations[keep]),
        tuple(float(v) for v, k in zip(velocities, keep, strict=True) if k),
    )
    lp = np.asarray((record.load_point_displacement if lp is None else lp)[i0:i1], float)
    return FrictionRecordWindow(
        t=t - t0,
        mu=np.asarray(record.mu[i0:i1], float),
        load_point=lp - lp[0],
        drive=drive,
        v_init=float(velocities[0]),
        path=str(record.path),
        window=label,
        trend=trend,
        t_offset=float(t0),
        first_row=int(i0),
    )
