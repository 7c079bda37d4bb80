"""The compiled integrator of the slider block (the only hot loop in calib).

Dimensionless equations (``calib.laws.healing_melting``), spring force f, state theta,
block velocity u, drive V (constant within one call):

    overdamped (m = 0):  v = max(f - theta, 0)
    with mass  (m > 0):  v = u,  m u' = f - theta - u   while sliding
    always:              f' = V - v,   theta' = theta [(1 - theta)/tau - alpha theta^p v]

Stick phases (v = 0) are solved in closed form: f rises linearly and theta heals
along the logistic curve, so a stick phase costs one safeguarded Newton solve
for the slip-onset time, however long it lasts. Slip phases are integrated by
the Dormand-Prince 5(4) pair with error control; the switch to stick (v = 0
crossed downwards) and force maxima (f' = 0 crossed downwards) are located by
an Illinois iteration on the step size of a single DP step from the start of
the step, so event states are as accurate as the integration.

A fixed-step RK4 integrator of the same equations (:func:`rk4_advance`), the
paper's scheme, is kept for reproduction and as the benchmark baseline.

All functions are compiled with ``cache=True``: the machine code is stored
beside this file and a command-line run does not pay compilation again.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

STICK_EVENT = 1.0  # slip -> stick
SLIP_EVENT = 2.0  # stick -> slip
PEAK_EVENT = 3.0  # maximum of the spring force during slip

STATUS_DONE = 0
STATUS_STOPPED = 1  # stopped after the requested number of stick events
STATUS_ESCAPED = 2  # two force maxima in one slip phase, the second lower: spiralling in
STATUS_STEP_FAILURE = -1
STATUS_MAX_STEPS = -2

# state vector layout (float64 array, updated in place)
T, F, TH, U, STUCK, H = 0, 1, 2, 3, 4, 5
STATE_SIZE = 6
# counters layout (int64 array, updated in place)
N_EVENTS, N_STICKS, N_SLIPS, N_STEPS, N_REJECTED, N_SAMPLES = 0, 1, 2, 3, 4, 5
COUNTER_SIZE = 6

# Dormand-Prince 5(4) coefficients
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = (
    9017.0 / 3168.0,
    -355.0 / 33.0,
    46732.0 / 5247.0,
    49.0 / 176.0,
    -5103.0 / 18656.0,
)
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_E1, _E3, _E4, _E5, _E6, _E7 = (
    71.0 / 57600.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
)


@njit(cache=True, inline="always")
def _melt_factor(theta, p):
    if p == 0.0:
        return 1.0
    if p == 1.0:
        return theta
    return theta**p if theta > 0.0 else 0.0


@njit(cache=True, inline="always")
def _rates(f, th, u, V, tau, alpha, p, m):
    """(f', theta', u') while sliding."""
    if m > 0.0:
        v = u if u > 0.0 else 0.0
        du = (f - th - u) / m
    else:
        v = f - th
        if v < 0.0:
            v = 0.0
        du = 0.0
    dth = th * ((1.0 - th) / tau - alpha * _melt_factor(th, p) * v)
    return V - v, dth, du


@njit(cache=True, inline="always")
def _slip_speed(f, th, u, m):
    return u if m > 0.0 else f - th


@njit(cache=True)
def _dp_step(f, th, u, k1f, k1t, k1u, h, V, tau, alpha, p, m):
    """One Dormand-Prince step: new state, error estimate and the FSAL derivative."""
    k2f, k2t, k2u = _rates(
        f + h * _A21 * k1f, th + h * _A21 * k1t, u + h * _A21 * k1u, V, tau, alpha, p, m
    )
    k3f, k3t, k3u = _rates(
        f + h * (_A31 * k1f + _A32 * k2f),
        th + h * (_A31 * k1t + _A32 * k2t),
        u + h * (_A31 * k1u + _A32 * k2u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    k4f, k4t, k4u = _rates(
        f + h * (_A41 * k1f + _A42 * k2f + _A43 * k3f),
        th + h * (_A41 * k1t + _A42 * k2t + _A43 * k3t),
        u + h * (_A41 * k1u + _A42 * k2u + _A43 * k3u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    k5f, k5t, k5u = _rates(
        f + h * (_A51 * k1f + _A52 * k2f + _A53 * k3f + _A54 * k4f),
        th + h * (_A51 * k1t + _A52 * k2t + _A53 * k3t + _A54 * k4t),
        u + h * (_A51 * k1u + _A52 * k2u + _A53 * k3u + _A54 * k4u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    k6f, k6t, k6u = _rates(
        f + h * (_A61 * k1f + _A62 * k2f + _A63 * k3f + _A64 * k4f + _A65 * k5f),
        th + h * (_A61 * k1t + _A62 * k2t + _A63 * k3t + _A64 * k4t + _A65 * k5t),
        u + h * (_A61 * k1u + _A62 * k2u + _A63 * k3u + _A64 * k4u + _A65 * k5u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    f5 = f + h * (_B1 * k1f + _B3 * k3f + _B4 * k4f + _B5 * k5f + _B6 * k6f)
    t5 = th + h * (_B1 * k1t + _B3 * k3t + _B4 * k4t + _B5 * k5t + _B6 * k6t)
    u5 = u + h * (_B1 * k1u + _B3 * k3u + _B4 * k4u + _B5 * k5u + _B6 * k6u)
    k7f, k7t, k7u = _rates(f5, t5, u5, V, tau, alpha, p, m)
    ef = h * (_E1 * k1f + _E3 * k3f + _E4 * k4f + _E5 * k5f + _E6 * k6f + _E7 * k7f)
    et = h * (_E1 * k1t + _E3 * k3t + _E4 * k4t + _E5 * k5t + _E6 * k6t + _E7 * k7t)
    eu = h * (_E1 * k1u + _E3 * k3u + _E4 * k4u + _E5 * k5u + _E6 * k6u + _E7 * k7u)
    return f5, t5, u5, ef, et, eu, k7f, k7t, k7u


@njit(cache=True)
def logistic_theta(theta0, s, tau):
    """theta~ after healing at rest for time s from theta0: theta' = theta (1 - theta)/tau."""
    if theta0 <= 0.0:
        return 0.0
    if theta0 >= 1.0:
        return 1.0
    c = (1.0 - theta0) / theta0
    return 1.0 / (1.0 + c * math.exp(-s / tau))


@njit(cache=True)
def stick_duration(f0, theta0, V, tau):
    """Time until a stuck block slips: first s >= 0 with f0 + V s = theta(s).

    Returns 0 if it slips at once and inf if it never does (V <= 0). The gap
    g(s) = f0 + V s - theta(s) falls while theta(1 - theta)/tau > V and rises
    after, so the root is bracketed in [s_b, (1 - f0)/V] and found by Newton
    steps safeguarded by bisection.
    """
    g0 = f0 - theta0
    if g0 > 0.0:
        return 0.0
    if V <= 0.0:
        # no drive: the spring cannot load, a block at or below threshold stays stuck
        # (also when theta has healed to exactly 1 and would not grow any more)
        return math.inf
    rate0 = theta0 * (1.0 - theta0) / tau
    if g0 == 0.0 and rate0 <= V:
        return 0.0
    lo = 0.0
    disc = 1.0 - 4.0 * V * tau
    if disc > 0.0 and 0.0 < theta0 < 1.0:
        theta_b = 0.5 * (1.0 + math.sqrt(disc))
        if theta0 < theta_b:
            c = (1.0 - theta0) / theta0
            lo = tau * math.log(c * theta_b / (1.0 - theta_b))
            if lo < 0.0:
                lo = 0.0
    hi = (1.0 - f0) / V if f0 < 1.0 else 0.0
    if hi < lo:
        hi = lo
    # make sure g(hi) >= 0
    while f0 + V * hi - logistic_theta(theta0, hi, tau) < 0.0:
        hi = 2.0 * hi + 1.0
    s = hi
    for _ in range(200):
        th = logistic_theta(theta0, s, tau)
        g = f0 + V * s - th
        if g >= 0.0:
            hi = s
        else:
            lo = s
        dg = V - th * (1.0 - th) / tau
        s_new = s - g / dg if dg > 0.0 else 0.5 * (lo + hi)
        if not (lo < s_new < hi):
            s_new = 0.5 * (lo + hi)
        if abs(s_new - s) <= 1e-15 * (1.0 + s) or hi - lo <= 1e-15 * (1.0 + hi):
            s = s_new
            break
        s = s_new
    th = logistic_theta(theta0, s, tau)
    if f0 + V * s - th < 0.0:
        s = hi
    return s


@njit(cache=True)
def _locate(f, th, u, k1f, k1t, k1u, h_hi, g_lo, g_hi, kind, V, tau, alpha, p, m):
    """Step size h* in (0, h_hi] at which an event function crosses zero (Illinois).

    kind 0: slip speed v (stick event); kind 1: V - v (force maximum).
    g_lo is the value at h = 0 (> 0) and g_hi at h_hi (<= 0).
    """
    a, b = 0.0, h_hi
    ga, gb = g_lo, g_hi
    side = 0
    x = b
    for _ in range(60):
        x = (a * gb - b * ga) / (gb - ga)
        if not (a < x < b):
            x = 0.5 * (a + b)
        f5, t5, u5, _, _, _, _, _, _ = _dp_step(f, th, u, k1f, k1t, k1u, x, V, tau, alpha, p, m)
        v = _slip_speed(f5, t5, u5, m)
        gx = v if kind == 0 else V - v
        if gx > 0.0:
            a, ga = x, gx
            if side == -1:
                gb *= 0.5
            side = -1
        else:
            b, gb = x, gx
            if side == 1:
                ga *= 0.5
            side = 1
        if abs(gx) < 1e-14 or (b - a) <= 1e-15 * (1.0 + abs(b)):
            break
    return b  # the side where the event has happened (g <= 0)


@njit(cache=True)
def advance(
    state,
    V,
    tau,
    alpha,
    p,
    m,
    t_end,
    rtol,
    atol,
    sample_times,
    samples,
    events,
    counters,
    window_start,
    stop_after_sticks,
    max_steps,
    stop_on_decay,
    stop_after_peaks=0,
):
    """Integrate at constant drive V~ from ``state`` up to time ``t_end``.

    Parameters
    ----------
    state : float64[6]
        [t, f, theta, u, stuck, h] -- updated in place; h is the step size to try next.
    V, tau, alpha, p, m : float
        Drive, parameters and law exponent (dimensionless).
    t_end : float
        End time (dimensionless, absolute).
    rtol, atol : float
        Error control of the slip phases.
    sample_times : float64[n]
        Sorted output times; ``samples[i] = (f, v, theta, stuck)`` at sample_times[i].
        counters[N_SAMPLES] is the index of the next sample to write.
    events : float64[n_max, 4]
        Rows (t, type, f, theta) of stick, slip and force-maximum events; once full,
        further events are counted but not stored.
    counters : int64[6]
        Events stored, sticks, slips, steps, rejected steps, samples written.
    window_start : float
        Force maxima and stick/slip counts in ``counters`` include all events, but
        ``events`` stores events only at t >= window_start.
    stop_after_sticks : int
        Return as soon as this many stick events happened in this call (0: never).
    max_steps : int
        Safety cap on accepted plus rejected steps.
    stop_on_decay : bool
        Return STATUS_ESCAPED when a slip phase shows two force maxima with the second
        lower: the orbit spirals into steady sliding (in the plane, between cycles the
        amplitude changes monotonically) and will not stick again; likewise when theta
        reaches the invariant theta = 0 (model I's melted trap).
    stop_after_peaks : int
        Return STATUS_STOPPED at the force maximum that makes this many in this call
        (0: never); the state is then exactly at that maximum.

    Returns
    -------
    status : int
        STATUS_DONE, STATUS_STOPPED, STATUS_STEP_FAILURE or STATUS_MAX_STEPS.
    """
    t = state[T]
    f = state[F]
    th = state[TH]
    u = state[U]
    stuck = state[STUCK] > 0.5
    h = state[H]
    if not h > 0.0:
        h = 1e-3 * min(1.0, tau)
    n_samples = sample_times.shape[0]
    n_ev_max = events.shape[0]
    sticks_here = 0
    peaks_here = 0
    steps = 0
    status = STATUS_DONE
    if not stuck and m == 0.0 and f - th <= 0.0:
        stuck = stick_duration(f, th, V, tau) > 0.0
        if not stuck:
            f = max(f, th)

    while t < t_end:
        if stuck:
            dur = stick_duration(f, th, V, tau)
            t_next = t + dur
            if t_next > t_end:
                t_next = t_end
            j = counters[N_SAMPLES]
            while j < n_samples and sample_times[j] <= t_next:
                s = sample_times[j] - t
                if s < 0.0:
                    s = 0.0
                samples[j, 0] = f + V * s
                samples[j, 1] = 0.0
                samples[j, 2] = logistic_theta(th, s, tau)
                samples[j, 3] = 1.0
                j += 1
            counters[N_SAMPLES] = j
            th = logistic_theta(th, t_next - t, tau)
            f = f + V * (t_next - t)
            t = t_next
            if t_next < t_end or dur == 0.0:
                # slip onset: f = theta exactly
                f = th if V > 0.0 else f
                stuck = False
                u = 0.0
                counters[N_SLIPS] += 1
                if t >= window_start:
                    k = counters[N_EVENTS]
                    if k < n_ev_max:
                        events[k, 0] = t
                        events[k, 1] = SLIP_EVENT
                        events[k, 2] = f
                        events[k, 3] = th
                    counters[N_EVENTS] = k + 1
            continue

        # ---- slip phase -----------------------------------------------------------
        k1f, k1t, k1u = _rates(f, th, u, V, tau, alpha, p, m)
        last_peak = math.inf
        while True:
            if steps >= max_steps:
                status = STATUS_MAX_STEPS
                break
            steps += 1
            j = counters[N_SAMPLES]
            t_target = t_end
            if j < n_samples and sample_times[j] < t_target:
                t_target = sample_times[j]
            h_try = h
            hit_target = False
            if t + h_try >= t_target:
                h_try = t_target - t
                hit_target = True
            if h_try <= 0.0:
                hit_target = True
                h_try = 0.0
            if h_try > 0.0:
                f5, t5, u5, ef, et, eu, k7f, k7t, k7u = _dp_step(
                    f, th, u, k1f, k1t, k1u, h_try, V, tau, alpha, p, m
                )
                sf = atol + rtol * max(abs(f), abs(f5))
                st = atol + rtol * max(abs(th), abs(t5))
                err = (ef / sf) ** 2 + (et / st) ** 2
                if m > 0.0:
                    su = atol + rtol * max(abs(u), abs(u5))
                    err = (err + (eu / su) ** 2) / 3.0
                else:
                    err = err / 2.0
                err = math.sqrt(err)
                # theta cannot leave [0, 1]. Near the healed fixed point theta = 1 an
                # explicit step at its stability limit (stiff healing, tau~ << 1) overshoots
                # by about the error tolerance: that is clamped; a real overshoot is rejected
                if 1.0 < t5 <= 1.0 + 10.0 * st:
                    t5 = 1.0
                elif -10.0 * atol <= t5 < 0.0:
                    t5 = 0.0
                if not (err <= 1.0) or t5 < 0.0 or t5 > 1.0:
                    counters[N_REJECTED] += 1
                    factor = 0.2 if not err < 1e300 else max(0.2, 0.9 * err**-0.2)
                    h = h_try * factor
                    if h < 1e-14 * (1.0 + abs(t)):
                        status = STATUS_STEP_FAILURE
                        break
                    continue
                v0 = _slip_speed(f, th, u, m)
                v1 = _slip_speed(f5, t5, u5, m)
                if v1 < 0.0 and v0 > 0.0:
                    # stick event inside this step
                    hs = _locate(f, th, u, k1f, k1t, k1u, h_try, v0, v1, 0, V, tau, alpha, p, m)
                    f5, t5, u5, _, _, _, _, _, _ = _dp_step(
                        f, th, u, k1f, k1t, k1u, hs, V, tau, alpha, p, m
                    )
                    t = t + hs
                    th = min(max(t5, 0.0), 1.0)
                    f = th if m == 0.0 else f5
                    u = 0.0
                    if m > 0.0 and f > th:
                        # the spring still pulls harder than static friction holds: no stick
                        k1f, k1t, k1u = _rates(f, th, u, V, tau, alpha, p, m)
                        continue
                    stuck = True
                    counters[N_STICKS] += 1
                    sticks_here += 1
                    if t >= window_start:
                        k = counters[N_EVENTS]
                        if k < n_ev_max:
                            events[k, 0] = t
                            events[k, 1] = STICK_EVENT
                            events[k, 2] = f
                            events[k, 3] = th
                        counters[N_EVENTS] = k + 1
                    break
                if V - v0 > 0.0 and V - v1 <= 0.0 and (t + h_try >= window_start or stop_on_decay):
                    hp = _locate(
                        f, th, u, k1f, k1t, k1u, h_try, V - v0, V - v1, 1, V, tau, alpha, p, m
                    )
                    fp, tp, _, _, _, _, _, _, _ = _dp_step(
                        f, th, u, k1f, k1t, k1u, hp, V, tau, alpha, p, m
                    )
                    if t + hp >= window_start:
                        k = counters[N_EVENTS]
                        if k < n_ev_max:
                            events[k, 0] = t + hp
                            events[k, 1] = PEAK_EVENT
                            events[k, 2] = fp
                            events[k, 3] = tp
                        counters[N_EVENTS] = k + 1
                    peaks_here += 1
                    if stop_after_peaks > 0 and peaks_here >= stop_after_peaks:
                        fp, tp, up, _, _, _, _, _, _ = _dp_step(
                            f, th, u, k1f, k1t, k1u, hp, V, tau, alpha, p, m
                        )
                        t = t + hp
                        f, th, u = fp, tp, up
                        status = STATUS_STOPPED
                        break
                    if stop_on_decay and fp < last_peak and last_peak < math.inf:
                        t = t + h_try
                        f, th, u = f5, t5, u5
                        status = STATUS_ESCAPED
                        break
                    last_peak = fp
                t = t_target if hit_target else t + h_try
                f, th, u = f5, t5, u5
                k1f, k1t, k1u = k7f, k7t, k7u
                if th < 1e-200:
                    th = 0.0  # theta = 0 is invariant; avoid crawling through subnormals
                    if stop_on_decay:
                        # model I's melted trap: the film can never heal, the block never sticks
                        status = STATUS_ESCAPED
                        break
                grow = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err**-0.2))
                if not hit_target:
                    h = h_try * grow
                else:
                    h = max(h, h_try * grow) if h_try < h else h_try * grow
            if hit_target:
                j = counters[N_SAMPLES]
                while j < n_samples and sample_times[j] <= t:
                    samples[j, 0] = f
                    samples[j, 1] = max(_slip_speed(f, th, u, m), 0.0)
                    samples[j, 2] = th
                    samples[j, 3] = 0.0
                    j += 1
                counters[N_SAMPLES] = j
                if t >= t_end:
                    break
        if status != STATUS_DONE:
            break
        if stop_after_sticks > 0 and sticks_here >= stop_after_sticks:
            status = STATUS_STOPPED
            break

    counters[N_STEPS] += steps
    state[T] = t
    state[F] = f
    state[TH] = th
    state[U] = u
    state[STUCK] = 1.0 if stuck else 0.0
    state[H] = h
    return status


@njit(cache=True)
def rk4_advance(f, th, V, tau, alpha, p, h, n_steps, window_from):
    """The paper's scheme: fixed-step RK4 of the overdamped equations with v = max(f - theta, 0).

    Returns (f, theta, max f over steps >= window_from, number of steps >= window_from
    that end stuck (v = 0), number of stick onsets at steps >= window_from).
    """
    fmax = -math.inf
    n_stuck = 0
    n_onsets = 0
    was_stuck = f - th <= 0.0
    for i in range(n_steps):
        k1f, k1t, _ = _rates(f, th, 0.0, V, tau, alpha, p, 0.0)
        k2f, k2t, _ = _rates(f + 0.5 * h * k1f, th + 0.5 * h * k1t, 0.0, V, tau, alpha, p, 0.0)
        k3f, k3t, _ = _rates(f + 0.5 * h * k2f, th + 0.5 * h * k2t, 0.0, V, tau, alpha, p, 0.0)
        k4f, k4t, _ = _rates(f + h * k3f, th + h * k3t, 0.0, V, tau, alpha, p, 0.0)
        f += h * (k1f + 2.0 * k2f + 2.0 * k3f + k4f) / 6.0
        th += h * (k1t + 2.0 * k2t + 2.0 * k3t + k4t) / 6.0
        if i >= window_from:
            if f > fmax:
                fmax = f
            is_stuck = f - th <= 0.0
            if is_stuck:
                n_stuck += 1
                if not was_stuck:
                    n_onsets += 1
            was_stuck = is_stuck
    return f, th, fmax, n_stuck, n_onsets


def new_state(f: float, theta: float, u: float = 0.0, t: float = 0.0, stuck: bool | None = None):
    """A kernel state vector; ``stuck`` defaults to f <= theta with u = 0."""
    if stuck is None:
        stuck = u <= 0.0 and f <= theta
    return np.array([t, f, theta, u, 1.0 if stuck else 0.0, 0.0])


@njit(cache=True)
def return_map(theta_stick, V, tau, alpha, p, rtol, atol, t_max):
    """Stick-to-stick return map of the overdamped block (the Poincare map of stick slip).

    Starting stuck at f = theta = ``theta_stick`` (a stick onset), heal and load in
    closed form, slip, and integrate until the next stick onset. Returns
    (theta at the next stick onset, time taken, status), with NaN for theta when
    the orbit does not stick again (it spirals into steady sliding, or t_max passed).
    """
    state = np.empty(STATE_SIZE)
    state[T] = 0.0
    state[F] = theta_stick
    state[TH] = theta_stick
    state[U] = 0.0
    state[STUCK] = 1.0
    state[H] = 0.0
    events = np.empty((1, 4))
    counters = np.zeros(COUNTER_SIZE, dtype=np.int64)
    no_times = np.empty(0)
    no_samples = np.empty((0, 4))
    status = advance(
        state,
        V,
        tau,
        alpha,
        p,
        0.0,
        t_max,
        rtol,
        atol,
        no_times,
        no_samples,
        events,
        counters,
        math.inf,
        1,
        10_000_000,
        True,
    )
    if status == STATUS_STOPPED:
        return state[TH], state[T], status
    return math.nan, state[T], status
