"""Experimental protocols on the simulated slider block (Batista & Carlson 1998, Sec. IV).

* :func:`simulate` -- a drive history (steps or a table) from a given start, as an
  SFA run: the SI trace (time, spring force, slip speed, state, displacement,
  stick flag), with the dimensionless arrays beside it.
* :func:`ramp` -- the paper's protocol: V raised or lowered in steps with a dwell,
  state carried over (going down, a small perturbation of steady sliding at each
  step); with the adaptive integrator or the paper's fixed-step RK4.
* :func:`ramp_critical_velocities` -- V_c(up) and V_c(down) by ramps.
* :func:`stop_start` -- slide at V, stop for t_s, restart: the stiction spike.
* :func:`bifurcation_diagram` -- maximum spring force of the settled solution vs V.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from calib.errors import InputError
from calib.laws import Dimensionless, FrictionParameters, HealingMeltingLaw, get_law
from calib.simulation import kernel as _k
from calib.simulation.integrate import DEFAULT_ATOL, DEFAULT_RTOL, Orbit

#: the paper's ramp protocol (dimensionless)
PAPER_DV = 1e-3
PAPER_DWELL = 400.0
PAPER_H = 5e-5


class TrapWarning(UserWarning):
    """Model I above V = 1/(alpha tau): theta_ss = 0 is invariant, the film never heals."""


# ----------------------------------------------------------------------------------------
# drive histories


@dataclass(frozen=True)
class DriveHistory:
    """A piecewise-constant drive: V[i] (m/s) held for durations[i] (s), in order.

    Build it with :meth:`steps` (times at which V changes), :meth:`staircase`
    or :meth:`stop_start`. A stop is a segment with V = 0.
    """

    durations: tuple[float, ...]
    velocities: tuple[float, ...]

    def __post_init__(self):
        if len(self.durations) != len(self.velocities) or not self.durations:
            raise InputError("a drive history needs as many durations as velocities (>= 1)")
        bad = [d for d in self.durations if not (math.isfinite(d) and d > 0)]
        if bad:
            raise InputError(f"drive segment durations must be positive, got {bad[:3]}")
        neg = [v for v in self.velocities if not (math.isfinite(v) and v >= 0)]
        if neg:
            raise InputError(f"drive velocities must be finite and >= 0, got {neg[:3]}")

    @classmethod
    def constant(cls, V: float, duration: float) -> DriveHistory:
        return cls((float(duration),), (float(V),))

    @classmethod
    def steps(cls, times, velocities, t_end: float) -> DriveHistory:
        """V = velocities[i] from times[i] until times[i+1] (the last until t_end); times[0] = 0."""
        times = np.asarray(times, float)
        velocities = np.asarray(velocities, float)
        if times.size != velocities.size or times.size == 0:
            raise InputError("steps: times and velocities must have the same, non-zero length")
        if times[0] != 0 or np.any(np.diff(times) <= 0) or t_end <= times[-1]:
            raise InputError("steps: times must start at 0, increase, and end before t_end")
        edges = np.append(times, t_end)
        return cls(tuple(np.diff(edges).tolist()), tuple(velocities.tolist()))

    @classmethod
    def from_table(cls, t, V) -> DriveHistory:
        """A drive sampled in a trace (t, V): V[i] holds from t[i] to t[i+1]."""
        t = np.asarray(t, float)
        V = np.asarray(V, float)
        if t.size < 2:
            raise InputError("a drive table needs at least two rows")
        change = np.nonzero(np.diff(V) != 0)[0] + 1
        starts = np.concatenate(([0], change))
        times = t[starts] - t[0]
        return cls.steps(times, V[starts], t[-1] - t[0])

    @classmethod
    def staircase(cls, velocities, dwell: float) -> DriveHistory:
        """Each velocity held for ``dwell`` seconds (an SFA velocity staircase, Fig. 2a)."""
        velocities = [float(v) for v in velocities]
        return cls(tuple([float(dwell)] * len(velocities)), tuple(velocities))

    @classmethod
    def stop_start(cls, V: float, stop_time: float, before: float, after: float) -> DriveHistory:
        """Slide at V for ``before``, stop for ``stop_time``, slide at V for ``after`` (s)."""
        return cls((before, stop_time, after), (V, 0.0, V))

    @property
    def total_time(self) -> float:
        return float(sum(self.durations))

    @property
    def start_times(self) -> np.ndarray:
        return np.concatenate(([0.0], np.cumsum(self.durations)[:-1]))


# ----------------------------------------------------------------------------------------
# traces


@dataclass(frozen=True)
class Trajectory:
    """A simulated SFA trace. SI arrays, with the dimensionless ones in ``nd_*``.

    Attributes
    ----------
    t : s;  F : spring force, N;  slip_speed : block velocity, m/s;  theta : state;
    displacement : block displacement from its start, m;  drive_velocity : m/s;
    stuck : bool array; events : list of (t s, kind, F N, theta) with kind in
    {'stick', 'slip', 'peak'}; law, params, k: what was simulated.
    """

    t: np.ndarray
    F: np.ndarray
    slip_speed: np.ndarray
    theta: np.ndarray
    displacement: np.ndarray
    drive_velocity: np.ndarray
    stuck: np.ndarray
    nd_t: np.ndarray
    nd_f: np.ndarray
    nd_v: np.ndarray
    nd_theta: np.ndarray
    events: tuple = field(repr=False)
    law: str = ""
    params: FrictionParameters | None = None
    k: float = math.nan
    warnings: tuple[str, ...] = ()


def initial_state(
    law: HealingMeltingLaw, nd: Dimensionless, start, V0: float
) -> tuple[float, float]:
    """Dimensionless (f, theta) of a named start: 'rest' (frozen film, relaxed spring),
    'steady' (steady sliding at V0~), or a pair (f~, theta~)."""
    if isinstance(start, str):
        if start == "rest":
            return 0.0, 1.0
        if start == "steady":
            th = law.steady_state(nd.tau, nd.alpha, V0)
            return th + V0, th
        raise InputError(f"start must be 'rest', 'steady' or (F, theta), got {start!r}")
    f, th = start
    return float(f), float(th)


def simulate(
    law,
    params: FrictionParameters,
    k: float,
    drive: DriveHistory,
    *,
    start="rest",
    sample_interval: float | None = None,
    sample_times=None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> Trajectory:
    """Run a drive history on the block and sample the trace (SI in, SI out).

    Parameters
    ----------
    law : str or HealingMeltingLaw
    params : FrictionParameters
    k : float
        Stiffness, N/m.
    drive : DriveHistory
    start : 'rest', 'steady' or (F in N, theta)
        Frozen film at rest with a relaxed spring, steady sliding at the first
        drive velocity, or a given spring force and state.
    sample_interval, sample_times : float or array (s)
        Output times (default: 2000 points over the run).
    """
    law = get_law(law)
    nd = law.dimensionless(params, k)
    sc = law.scales(params, k)
    sample_times = _output_times(drive, sample_interval, sample_times)
    v_nd = np.asarray(drive.velocities) / sc.velocity
    f0, th0 = _start_nd(law, nd, sc, params, start, v_nd)
    u0 = f0 - th0 if (nd.mass > 0 and start == "steady") else 0.0
    orbit = Orbit(
        nd, f0, th0, u=u0, stuck=None if start != "steady" else False, rtol=rtol, atol=atol
    )
    ts_nd = sample_times / sc.time
    samples, events, notes = _run_drive(orbit, law, nd, sc, params, drive, v_nd, ts_nd)
    for note in dict.fromkeys(notes):
        warnings.warn(note, TrapWarning, stacklevel=2)
    f_nd, v_s, th_nd, stuck = samples.T
    F = f_nd * sc.force + sc.force_offset
    F0 = f0 * sc.force + sc.force_offset
    drive_v, U = _drive_and_displacement(drive, sample_times, F, F0, k)
    return Trajectory(
        t=sample_times,
        F=F,
        slip_speed=v_s * sc.velocity,
        theta=th_nd * params.delta_theta + params.theta_m,
        displacement=U,
        drive_velocity=drive_v,
        stuck=stuck > 0.5,
        nd_t=ts_nd,
        nd_f=f_nd,
        nd_v=v_s,
        nd_theta=th_nd,
        events=tuple(events),
        law=law.name,
        params=params,
        k=float(k),
        warnings=tuple(dict.fromkeys(notes)),
    )


def _output_times(drive: DriveHistory, sample_interval, sample_times) -> np.ndarray:
    """The output times of :func:`simulate` (s): as given, else every ``sample_interval``
    or 2000 points over the run; raises :class:`InputError` when they are not sorted."""
    if sample_times is None:
        dt = sample_interval if sample_interval else drive.total_time / 2000.0
        sample_times = np.arange(0.0, drive.total_time + 0.5 * dt, dt)
    sample_times = np.asarray(sample_times, float)
    if np.any(np.diff(sample_times) < 0):
        raise InputError("sample_times must be sorted")
    return sample_times


def _start_nd(law, nd: Dimensionless, sc, params: FrictionParameters, start, v_nd):
    """Dimensionless (f, theta) of :func:`simulate`'s ``start``: a named start at the first
    drive velocity ``v_nd[0]``, or (F in N, theta) scaled."""
    if isinstance(start, str):
        return initial_state(law, nd, start, float(v_nd[0]))
    f0 = (float(start[0]) - sc.force_offset) / sc.force
    th0 = (float(start[1]) - params.theta_m) / params.delta_theta
    return f0, th0


def _run_drive(orbit: Orbit, law, nd, sc, params, drive: DriveHistory, v_nd, ts_nd):
    """Drive ``orbit`` segment by segment, sampling at ``ts_nd`` (dimensionless).

    Returns the samples (n, 4) of (f, v, theta, stuck), the events in SI (:func:`_si_events`)
    and a note for each segment driven above model I's trap velocity.
    """
    samples = np.full((ts_nd.size, 4), np.nan)
    events = []
    notes = []
    trap = law.trap_velocity(nd.tau, nd.alpha)
    t_seg = 0.0
    j = 0
    for duration, v in zip(np.asarray(drive.durations) / sc.time, v_nd, strict=True):
        t_end = t_seg + duration
        j_end = int(np.searchsorted(ts_nd, t_end, side="right"))
        if v > trap:
            notes.append(
                f"drive {v * sc.velocity:.4g} m/s is above 1/(alpha tau) = "
                f"{trap * sc.velocity:.4g} m/s: model I's steady state is the melted theta = 0, "
                "which never heals"
            )
        res = orbit.run(v, t_end - orbit.t, sample_times=ts_nd[j:j_end])
        samples[j:j_end] = res.samples
        events += _si_events(res.events, sc, params)
        j = j_end
        t_seg = t_end
    return samples, events, notes


def _si_events(ev, sc, params: FrictionParameters) -> list[tuple]:
    """An orbit's events as (t s, 'stick' | 'slip' | 'peak', F N, theta)."""
    out = []
    for t_e, kind, f_e, th_e in zip(ev.t, ev.kind, ev.f, ev.theta, strict=True):
        name = {_k.STICK_EVENT: "stick", _k.SLIP_EVENT: "slip", _k.PEAK_EVENT: "peak"}[kind]
        out.append(
            (
                t_e * sc.time,
                name,
                f_e * sc.force + sc.force_offset,
                th_e * params.delta_theta + params.theta_m,
            )
        )
    return out


def _drive_and_displacement(drive: DriveHistory, sample_times, F, F0, k):
    """Drive velocity (m/s) at each sample time, and the block's displacement (m) from
    its start: the drive position X(t) = int V dt less the spring's stretch (F - F0)/k."""
    drive_v = np.empty_like(sample_times)
    starts = drive.start_times
    idx = np.clip(np.searchsorted(starts, sample_times, side="right") - 1, 0, len(starts) - 1)
    drive_v[:] = np.asarray(drive.velocities)[idx]
    seg_start_x = np.concatenate(([0.0], np.cumsum(np.asarray(drive.durations) * drive.velocities)))
    X = seg_start_x[idx] + drive_v * (sample_times - starts[idx])
    return drive_v, X - (F - F0) / k


# ----------------------------------------------------------------------------------------
# ramps (dimensionless)


@dataclass(frozen=True)
class RampResult:
    """Outcome of a ramp (dimensionless). Per velocity step: the maximum and minimum
    spring force over the second half of the dwell, the number of stick onsets in
    it, and whether the block was in stick slip at the end of the dwell."""

    velocities: np.ndarray
    max_force: np.ndarray
    min_force: np.ndarray
    sticks: np.ndarray
    stick_slip: np.ndarray
    direction: str
    dwell: float
    method: str
    transition: float  # first V at which the state changed (NaN if none)


def ramp(
    law,
    nd: Dimensionless,
    velocities,
    *,
    dwell: float = PAPER_DWELL,
    direction: str = "up",
    method: str = "adaptive",
    h: float = PAPER_H,
    perturbation: float = 1e-3,
    start=None,
    stop_at_transition: bool = False,
    rtol: float = DEFAULT_RTOL,
) -> RampResult:
    """The paper's ramp: velocities in order, ``dwell`` at each, state carried over.

    Going up (``direction='up'``) the run starts in stick slip (from a frozen film at
    rest, settled at the first velocity, or ``start``) and the transition is the
    first V at which the block does not stick during the second half of the dwell
    (nor, for cycles longer than that, within 1.5 stick intervals of the end).
    Going down, each step starts from steady sliding perturbed by ``perturbation``
    in f~, and the transition is the first V at which the perturbation grows (the
    block sticks, or the last force maximum of the dwell exceeds the first).
    ``method='rk4'`` is the paper's fixed-step scheme (h~ = 5e-5).
    """
    law = get_law(law)
    if direction not in ("up", "down"):
        raise InputError(f"direction must be 'up' or 'down', got {direction!r}")
    if method not in ("adaptive", "rk4"):
        raise InputError(f"method must be 'adaptive' or 'rk4', got {method!r}")
    velocities = np.asarray(velocities, float)
    n = velocities.size
    fmax = np.full(n, np.nan)
    fmin = np.full(n, np.nan)
    sticks = np.zeros(n, dtype=int)
    stick_slip = np.zeros(n, dtype=bool)
    transition = math.nan
    if start is None:
        f, th = (0.0, 1.0) if direction == "up" else initial_state(law, nd, "steady", velocities[0])
    else:
        f, th = start
    p = float(nd.exponent)
    n_steps = round(dwell / h)
    orbit = None
    recent_sticks = np.zeros(0)
    if direction == "up" and start is None and n:
        f, th, recent_sticks = _settle_stick_slip(nd, f, th, velocities[0], rtol)
    for i, v in enumerate(velocities):
        f_ss = law.steady_state(nd.tau, nd.alpha, v) + v
        if direction == "down":
            th_ss = f_ss - v
            f, th = f_ss + perturbation, th_ss
            orbit = None
        if method == "rk4":
            f, th, fmax[i], sticks[i], growing = _rk4_dwell(nd, f, th, v, p, h, n_steps, f_ss)
        else:
            orbit = _dwell_orbit(orbit, nd, f, th, direction, rtol)
            fmax[i], sticks[i], growing, recent_sticks = _adaptive_dwell(
                orbit, v, dwell, direction, recent_sticks, f_ss, perturbation
            )
            f, th = orbit.f, orbit.theta
        stick_slip[i], changed = _verdict(direction, sticks[i], growing)
        fmin[i] = f
        if changed and math.isnan(transition):
            transition = float(v)
            if stop_at_transition:
                break
    return RampResult(
        velocities=velocities,
        max_force=fmax,
        min_force=fmin,
        sticks=sticks,
        stick_slip=stick_slip,
        direction=direction,
        dwell=float(dwell),
        method=method,
        transition=transition,
    )


def _settle_stick_slip(nd: Dimensionless, f, th, v, rtol):
    """Settle into stick slip at drive ``v`` (three sticks) before an upward ramp.

    Returns the settled (f, theta) and the times of the last two sticks with the clock
    restarted at 0, so that the ramp keeps their rhythm.
    """
    warm = Orbit(nd, f, th, rtol=rtol, atol=rtol * 1e-3)
    res = warm.run(v, 1e4 * (1.0 + nd.tau), stop_after_sticks=3)
    recent_sticks = res.events.t[res.events.kind == _k.STICK_EVENT][-2:] - warm.t
    return warm.f, warm.theta, recent_sticks


def _rk4_dwell(nd: Dimensionless, f, th, v, p, h, n_steps, f_ss):
    """One dwell of the ramp by the paper's fixed-step RK4, in two halves: the first for
    the initial amplitude, the second for the verdict.

    Returns the final (f, theta), the largest force of the second half, its stick count
    (onsets, or 1 if stuck throughout) and whether the oscillation grew.
    """
    half = n_steps // 2
    f, th, fmax_first, _, _ = _k.rk4_advance(f, th, v, nd.tau, nd.alpha, p, h, half, 0)
    f, th, fm, n_stuck, onsets = _k.rk4_advance(f, th, v, nd.tau, nd.alpha, p, h, n_steps - half, 0)
    sticks = onsets if onsets else (1 if n_stuck else 0)
    growing = fm - f_ss > fmax_first - f_ss
    return f, th, fm, sticks, growing


def _dwell_orbit(orbit: Orbit | None, nd: Dimensionless, f, th, direction: str, rtol) -> Orbit:
    """The adaptive orbit a dwell runs on: the one carried over from the last dwell, or
    a new one at (f, theta) (going down, sliding: every step starts afresh)."""
    if orbit is not None:
        return orbit
    return Orbit(
        nd, f, th, stuck=False if direction == "down" else None, rtol=rtol, atol=rtol * 1e-3
    )


def _adaptive_dwell(orbit: Orbit, v, dwell, direction, recent_sticks, f_ss, perturbation):
    """One dwell of the ramp on the adaptive ``orbit`` (advanced in place).

    Returns the largest force of the second half of the dwell, the sticks in it (going
    up, a cycle longer than half the dwell counts while it keeps the rhythm of the last
    two sticks), whether the oscillation grew, and the updated last two stick times.
    """
    t0 = orbit.t
    res = orbit.run(v, dwell, window_start=t0)
    ev = res.events
    late = ev.t >= t0 + 0.5 * dwell
    stick_times = ev.t[ev.kind == _k.STICK_EVENT]
    sticks = int(np.count_nonzero(stick_times >= t0 + 0.5 * dwell))
    if direction == "up":
        history = np.concatenate((recent_sticks, stick_times))[-2:]
        recent_sticks = history
        if sticks == 0 and history.size == 2:
            # a cycle longer than half the dwell counts while it keeps its rhythm
            interval = history[1] - history[0]
            if orbit.t - history[1] < 1.5 * interval:
                sticks = 1
    late_peaks = ev.f[late & (ev.kind != _k.STICK_EVENT)]
    fmax = max(late_peaks.max() if late_peaks.size else -np.inf, orbit.f)
    peaks = ev.peaks
    growing = peaks[-1] > peaks[0] if peaks.size >= 2 else abs(orbit.f - f_ss) > perturbation
    return fmax, sticks, growing, recent_sticks


def _verdict(direction: str, sticks, growing) -> tuple[bool, bool]:
    """Whether the block was in stick slip at the end of a dwell, and whether that is the
    change the ramp looks for: going up, no sticks; going down, sticks or a growing
    oscillation."""
    if direction == "up":
        stick_slip = sticks > 0
        return stick_slip, not stick_slip
    stick_slip = sticks > 0 or growing
    return stick_slip, stick_slip


def ramp_grid(v_from: float, v_to: float, dv: float = PAPER_DV) -> np.ndarray:
    """Velocities on the grid of multiples of dv from v_from to v_to (either direction)."""
    step = dv if v_to >= v_from else -dv
    a = math.floor(v_from / dv + 1e-9) if step > 0 else math.ceil(v_from / dv - 1e-9)
    b = math.ceil(v_to / dv - 1e-9) if step > 0 else math.floor(v_to / dv + 1e-9)
    return np.arange(a, b + (1 if step > 0 else -1), 1 if step > 0 else -1) * dv


def ramp_critical_velocities(
    law,
    nd: Dimensionless,
    *,
    dv: float = PAPER_DV,
    dwell: float = PAPER_DWELL,
    method: str = "adaptive",
    v_start: float | None = None,
    v_top: float | None = None,
) -> tuple[float, float]:
    """(V~_c(up), V~_c(down)) by the paper's ramps (first transition velocity on the grid).

    The up ramp starts at ``v_start`` (default: half of V~_H) from a frozen film at
    rest; the down ramp starts at ``v_top`` (default: the up transition + 10 dv).
    """
    law = get_law(law)
    vh = law.hopf_velocity(nd.tau, nd.alpha)
    if not vh > 0:
        return math.nan, math.nan
    v_start = 0.5 * vh if v_start is None else v_start
    ceiling = 1.0 / (4.0 * nd.tau)
    up = ramp(
        law,
        nd,
        ramp_grid(v_start, ceiling),
        dwell=dwell,
        direction="up",
        method=method,
        stop_at_transition=True,
    ).transition
    top = (up if not math.isnan(up) else vh) + 10 * dv if v_top is None else v_top
    down = ramp(
        law,
        nd,
        ramp_grid(top, dv),
        dwell=dwell,
        direction="down",
        method=method,
        stop_at_transition=True,
    ).transition
    return up, down


# ----------------------------------------------------------------------------------------
# bifurcation diagram


@dataclass(frozen=True)
class BifurcationDiagram:
    """Maximum settled spring force vs V~ going up and down (dimensionless)."""

    up: RampResult
    down: RampResult
    steady_force: np.ndarray  # f~_ss on the down grid


def bifurcation_diagram(
    law, nd: Dimensionless, v_low: float, v_high: float, *, dv=PAPER_DV, dwell=PAPER_DWELL
) -> BifurcationDiagram:
    """Ramps up from v_low to v_high and back down: maximum spring force of the settled
    solution (second half of each dwell) against V~, as in Figs. 5 and 6."""
    law = get_law(law)
    grid = ramp_grid(v_low, v_high, dv)
    up = ramp(law, nd, grid, dwell=dwell, direction="up")
    down = ramp(law, nd, grid[::-1], dwell=dwell, direction="down")
    f_ss = np.array([law.steady_state(nd.tau, nd.alpha, v) + v for v in grid[::-1]])
    return BifurcationDiagram(up=up, down=down, steady_force=f_ss)


# ----------------------------------------------------------------------------------------
# stop-start


@dataclass(frozen=True)
class StopStartResult:
    """Stiction spikes after stops (SI): spike = peak spring force after restart minus
    the steady force at V, for each stop time."""

    stop_time: np.ndarray
    spike: np.ndarray
    steady_force: float
    theta_at_stop: float
    V: float
    k: float


def _restart_window(tau, V, th_ss):
    """How long (dimensionless) a restart may take to reach its first force maximum
    (numpy-vectorised over parameter sets)."""
    return 50.0 * (1.0 + tau) + 20.0 * (1.0 - th_ss + 1.0) / np.maximum(V, 1e-12)


def _stop_start_window(nd: Dimensionless, V: float, th_ss: float) -> float:
    """:func:`_restart_window` of one parameter set."""
    return float(_restart_window(nd.tau, V, th_ss))


def _stop_start_status(status, what: str, nd: Dimensionless) -> None:
    bad = np.asarray(status) < 0
    if np.any(bad):
        from calib.simulation.integrate import IntegrationError

        code = int(np.asarray(status)[bad][0])
        why = "step size underflow" if code == _k.STATUS_STEP_FAILURE else "step cap"
        raise IntegrationError(
            f"{what}: integration failed ({why}) at tau~={nd.tau:.6g}, alpha~={nd.alpha:.6g}"
        )


#: below this many parameter sets a batch runs on one thread (a parallel region costs
#: more than a few sets save)
PARALLEL_MIN_SETS = 4


def _run_rows(serial, parallel, n_rows: int, args):
    """A compiled row loop, on this process's threads (:mod:`calib.simulation.threads`)
    when there are enough rows to share."""
    from calib.simulation import threads as _threads

    n_threads = _threads.threads() if n_rows >= PARALLEL_MIN_SETS else 1
    if n_threads == 1:
        return serial(*args)
    import numba

    with _threads.LOCK:
        numba.set_num_threads(n_threads)
        return parallel(*args)


def _batch_state(law, tau, alpha, V, mass):
    """The compiled row loops' inputs: steady sliding (f~, theta~, block speed), mass,
    restart window, per row."""
    law = get_law(law)
    tau, alpha, V = (np.ascontiguousarray(a, dtype=float) for a in (tau, alpha, V))
    m = np.zeros_like(V) if mass is None else np.ascontiguousarray(mass, dtype=float)
    th_ss = np.asarray(law.steady_state(tau, alpha, V), float)
    u_ss = np.where(m > 0, V, 0.0)
    window = _restart_window(tau, V, th_ss)
    return law, (th_ss + V, th_ss, u_ss, V, tau, alpha, float(law.exponent), m), window


def _batch_status(status, what: str, state) -> None:
    if np.min(status) < 0:
        i = int(np.flatnonzero(status < 0)[0])  # the first set that failed
        _, _, _, _, tau, alpha, p, m = state
        nd = Dimensionless(float(tau[i]), float(alpha[i]), float(m[i]), p)
        _stop_start_status(status[i : i + 1], what, nd)


def stop_start_peaks_batch(law, tau, alpha, V, stop_times, *, rtol, mass=None) -> np.ndarray:
    """Spike heights f~_peak - f~_ss (dimensionless) of many parameter sets: row i at
    tau~[i], alpha~[i], drive V~[i], mass m~[i] (default 0) and dimensionless
    ``stop_times[i]``, in one compiled call, the rows shared among threads
    (:mod:`calib.simulation.threads`). Each row is :func:`stop_start_branches`'s
    computation; the result is the same."""
    law, state, window = _batch_state(law, tau, alpha, V, mass)
    stop_times = np.ascontiguousarray(stop_times, dtype=float)
    args = (*state, stop_times, window, float(rtol), float(rtol) * 1e-3)
    rows = (_k.stop_start_peaks_rows, _k.stop_start_peaks_rows_parallel)
    peaks, status = _run_rows(*rows, state[3].size, args)
    _batch_status(status, "stop-start protocol", state)
    return peaks - state[0][:, None]


def stop_start_onset_batch(law, tau, alpha, V, *, rtol=DEFAULT_RTOL, mass=None) -> np.ndarray:
    """:func:`stop_start_onset_dimensionless` of many parameter sets (arrays), in one
    compiled call shared among threads; the result is the same."""
    law, state, window = _batch_state(law, tau, alpha, V, mass)
    t_max = 1e6 * (1.0 + state[4])
    args = (*state, t_max, window, float(rtol), float(rtol) * 1e-3, 1e-13)
    rows = (_k.stop_start_onset_rows, _k.stop_start_onset_rows_parallel)
    onset, status = _run_rows(*rows, state[3].size, args)
    _batch_status(status, "stop-start onset", state)
    return onset


def stop_start_branches(law, nd: Dimensionless, V: float, stop_times, *, rtol=DEFAULT_RTOL):
    """Spike heights f~_peak - f~_ss (dimensionless) after stops of given durations, and
    for each whether the block stuck before its first force maximum after the restart
    (the stiction branch, see :func:`stop_start_onset_dimensionless`).

    One compiled call (:func:`calib.simulation.kernel.stop_start_peaks`): the stopped
    phase is integrated once through the sorted stop times; each restart runs to the
    first maximum of the spring force (or, if there is none, to the end of a window of
    many relaxation times).
    """
    law = get_law(law)
    th_ss = float(law.steady_state(nd.tau, nd.alpha, V))
    f_ss = th_ss + V
    stop_times = np.ascontiguousarray(stop_times, dtype=float)
    peaks, restuck, status = _k.stop_start_peaks(
        f_ss,
        th_ss,
        V if nd.mass > 0 else 0.0,
        float(V),
        nd.tau,
        nd.alpha,
        float(nd.exponent),
        nd.mass,
        stop_times,
        _stop_start_window(nd, V, th_ss),
        float(rtol),
        float(rtol) * 1e-3,
        10_000_000,
        True,
    )
    _stop_start_status(status, "stop-start protocol", nd)
    return peaks - f_ss, restuck, f_ss, th_ss


def stop_start_dimensionless(law, nd: Dimensionless, V: float, stop_times, *, rtol=DEFAULT_RTOL):
    """Spike heights f~_peak - f~_ss (dimensionless) after stops of given durations;
    returns (spikes, f~_ss, theta~_ss)."""
    spikes, _, f_ss, th_ss = stop_start_branches(law, nd, V, stop_times, rtol=rtol)
    return spikes, f_ss, th_ss


def stop_start_onset_dimensionless(
    law, nd: Dimensionless, V: float, *, t_max: float | None = None, rtol=DEFAULT_RTOL
) -> float:
    """The stop time t~_c (dimensionless) where the spike curve changes branch.

    Shorter stops: the restarted block slides on to its first force maximum (the spike
    grows with the stop time, steeply -- about logarithmically in t~_c - t~_s -- close
    to t~_c). From t~_c on: the block sticks again before that maximum and the static
    friction of the healed film makes the stiction spike. The spike is continuous there
    but its slope is not bounded, so any interpolation in the stop time must follow
    t~_c. Found by bisection to ~1e-13 relative (:func:`calib.simulation.kernel.
    stop_start_onset`); ``inf`` when the block does not stick within a stop of
    ``t_max`` (default 1e6 (1 + tau~)).
    """
    law = get_law(law)
    th_ss = float(law.steady_state(nd.tau, nd.alpha, V))
    t_max = 1e6 * (1.0 + nd.tau) if t_max is None else float(t_max)
    onset, status = _k.stop_start_onset(
        th_ss + V,
        th_ss,
        V if nd.mass > 0 else 0.0,
        float(V),
        nd.tau,
        nd.alpha,
        float(nd.exponent),
        nd.mass,
        t_max,
        _stop_start_window(nd, V, th_ss),
        float(rtol),
        float(rtol) * 1e-3,
        10_000_000,
        True,
        1e-13,
    )
    _stop_start_status([status], "stop-start onset", nd)
    return float(onset)


def stop_start_onset(law, params: FrictionParameters, k: float, V: float) -> float:
    """The stop time (s) where the spike curve changes branch
    (:func:`stop_start_onset_dimensionless`); ``inf`` if the film does not stick."""
    law = get_law(law)
    nd = law.dimensionless(params, k)
    sc = law.scales(params, k)
    return stop_start_onset_dimensionless(law, nd, V / sc.velocity) * sc.time


def stop_start(law, params: FrictionParameters, k: float, V: float, stop_times) -> StopStartResult:
    """Stop-start protocol (SI): slide steadily at V (m/s), stop for each t_s (s), restart.

    Returns the stiction spike heights (N) above the steady sliding force.
    """
    law = get_law(law)
    nd = law.dimensionless(params, k)
    sc = law.scales(params, k)
    spikes, f_ss, th_ss = stop_start_dimensionless(
        law, nd, V / sc.velocity, np.asarray(stop_times, float) / sc.time
    )
    return StopStartResult(
        stop_time=np.asarray(stop_times, float),
        spike=spikes * sc.force,
        steady_force=f_ss * sc.force + sc.force_offset,
        theta_at_stop=th_ss * params.delta_theta + params.theta_m,
        V=float(V),
        k=float(k),
    )
