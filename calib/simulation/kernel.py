"""The compiled integrator of the healing-melting slider block (boundary lubrication).

Dimensionless equations (``calib.laws.healing_melting``), spring force f, state theta,
block velocity u, drive V (constant within one call):

    overdamped (m = 0):  v = max(f - theta, 0)
    with mass  (m > 0):  v = u,  m u' = f - theta - u   while sliding
    always:              f' = V - v,   theta' = theta [(1 - theta)/tau - alpha theta^p v]

Stick phases (v = 0) are solved in closed form: f rises linearly and theta heals
along the logistic curve, so a stick phase costs one safeguarded Newton solve
for the slip-onset time, however long it lasts. Slip phases are integrated in
(f, theta), and in (f, ln theta) once theta falls below THETA_LOG (back above
THETA_LIN; the variable is chosen at step boundaries): (ln theta)' = (1 - theta)/tau
- alpha theta^p v is smooth however deep the film melts (model I at tau~ = 6e-4,
alpha~ = 5000 reaches ln theta = -2829, far below the smallest double, and heals back
in a time ~ tau~ |ln theta|), and an error in ln theta is a relative error in theta,
so that healing time is as accurate as the tolerance. They are integrated by the
Dormand-Prince 5(4) pair with error control; the switch to stick (v = 0
crossed downwards) and force maxima (f' = 0 crossed downwards) are located by
an Illinois iteration on the step size of a single step from the start of
the step, so event states are as accurate as the integration. A stick that a step
would step over (v dips below zero and back within the step, an orbit grazing the
stick line, as near V_c(up)) is found from the minimum of v, located the same way.

Stiff slip (overdamped block): where healing is fast (tau~ << 1, the term
(1 - theta)/tau~ near theta = 1) or the orbit sits near a stable steady state for
a long time, an explicit step is limited by stability, not accuracy: h |lambda|
<= ~3.3 for the Jacobian's decaying eigenvalues lambda, and the error control
then takes millions of steps that all stay at that limit. There the kernel
switches to the L-stable Rosenbrock method RODAS4 (order 4, embedded order 3,
6 stages, analytic 2x2 Jacobian; Hairer & Wanner, Solving ODEs II, 2nd ed.,
Sect. IV.7), with the same error control, clamping and event location. The
switch is made per step from the exact eigenvalues of the Jacobian at the step
start: to RODAS4 when the proposed step h has h |lambda| > STIFF_ON for a
decaying eigenvalue (past the explicit pair's stability interval, so DP could not
take that step anyway), back to DP when h |lambda| < STIFF_OFF. Where no step
reaches that limit -- the paper's parameters -- the explicit pair alone runs.
The block with mass (m > 0) always uses the explicit pair.

A fixed-step RK4 integrator of the same equations (:func:`rk4_advance`), the
paper's scheme, is kept for reproduction and as the benchmark baseline.

All functions are compiled with ``cache=True``: the machine code is stored
beside this file and a command-line run does not pay compilation again.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

STICK_EVENT = 1.0  # slip -> stick
SLIP_EVENT = 2.0  # stick -> slip
PEAK_EVENT = 3.0  # maximum of the spring force during slip

STATUS_DONE = 0
STATUS_STOPPED = 1  # stopped after the requested number of stick events
STATUS_ESCAPED = 2  # two force maxima in one slip phase, the second lower: spiralling in
STATUS_STEP_FAILURE = -1
STATUS_MAX_STEPS = -2

# state vector layout (float64 array, updated in place); LOG_TH = ln theta, which
# carries the state when theta underflows (deep melting) and is ignored otherwise
T, F, TH, U, STUCK, H, LOG_TH = 0, 1, 2, 3, 4, 5, 6
STATE_SIZE = 7
# counters layout (int64 array, updated in place); N_STIFF_STEPS counts the steps
# (accepted and rejected) taken by the Rosenbrock method, included in N_STEPS
N_EVENTS, N_STICKS, N_SLIPS, N_STEPS, N_REJECTED, N_SAMPLES, N_STIFF_STEPS = 0, 1, 2, 3, 4, 5, 6
COUNTER_SIZE = 7

#: switch to the Rosenbrock step when h |lambda| exceeds STIFF_ON for a decaying
#: eigenvalue lambda of the slip Jacobian (Dormand-Prince is stable on the negative
#: real axis up to h |lambda| = 3.31), back to Dormand-Prince below STIFF_OFF
STIFF_ON = 3.0
STIFF_OFF = 1.0
#: slip phases integrate ln theta below THETA_LOG and theta above THETA_LIN
THETA_LOG = 1e-3
THETA_LIN = 1e-2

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

# RODAS4 (Hairer & Wanner, Solving ODEs II, Sect. IV.7; the coefficient set of their code
# rodas.f, METH = 1), for the autonomous system y' = F(y) with W = I - h gamma J:
#   W K_i = h gamma [F(y0 + sum_j a_ij K_j) + sum_j (c_ij/h) K_j],  i = 1..6
#   y1 = y0 + sum_j a_5j K_j + K_5 + K_6 (stiffly accurate), error estimate K_6
_RG = 0.25
_RA21 = 1.544
_RA31, _RA32 = 0.9466785280815826, 0.2557011698983284
_RA41, _RA42, _RA43 = 3.314825187068521, 2.896124015972201, 0.9986419139977817
_RA51, _RA52, _RA53, _RA54 = (
    1.221224509226641,
    6.019134481288629,
    12.53708332932087,
    -0.6878860361058950,
)
_RC21 = -5.6688
_RC31, _RC32 = -2.430093356833875, -0.2063599157091915
_RC41, _RC42, _RC43 = -0.1073529058151375, -9.594562251023355, -20.47028614809616
_RC51, _RC52, _RC53, _RC54 = (
    7.496443313967647,
    -10.24680431464352,
    -33.99990352819905,
    11.70890893206160,
)
_RC61, _RC62, _RC63, _RC64, _RC65 = (
    8.083246795921522,
    -7.981132988064893,
    -31.52159432874371,
    16.31930543123136,
    -6.058818238834054,
)


@njit(cache=True, inline="always")
def _melt_factor(theta, p):
    if p == 0.0:
        return 1.0
    if p == 1.0:
        return theta
    return theta**p if theta > 0.0 else 0.0


@njit(cache=True, inline="always")
def _theta_rates(f, th, u, V, tau, alpha, p, m):
    """(f', theta', u') while sliding, in theta itself (the paper's RK4 scheme)."""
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
def _log_rates(f, lt, u, V, tau, alpha, p, m):
    """(f', (ln theta)', u') while sliding; lt = ln theta (-inf: theta = 0)."""
    th = math.exp(lt)
    if m > 0.0:
        v = u if u > 0.0 else 0.0
        du = (f - th - u) / m
    else:
        v = f - th
        if v < 0.0:
            v = 0.0
        du = 0.0
    return V - v, (1.0 - th) / tau - alpha * _melt_factor(th, p) * v, du


@njit(cache=True, inline="always")
def _rates(f, y, u, V, tau, alpha, p, m, lv):
    """(f', y', u') while sliding, with y = ln theta if ``lv`` (-inf: theta = 0), else theta."""
    if lv:
        return _log_rates(f, y, u, V, tau, alpha, p, m)
    return _theta_rates(f, y, u, V, tau, alpha, p, m)


@njit(cache=True, inline="always")
def _slip_speed(f, y, u, m, lv):
    if m > 0.0:
        return u
    return f - (math.exp(y) if lv else y)


@njit(cache=True)
def _dp_step_theta(f, lt, u, k1f, k1t, k1u, h, V, tau, alpha, p, m):
    """One Dormand-Prince step in (f, theta, u): state, error estimate, FSAL derivative."""
    k2f, k2t, k2u = _theta_rates(
        f + h * _A21 * k1f, lt + h * _A21 * k1t, u + h * _A21 * k1u, V, tau, alpha, p, m
    )
    k3f, k3t, k3u = _theta_rates(
        f + h * (_A31 * k1f + _A32 * k2f),
        lt + h * (_A31 * k1t + _A32 * k2t),
        u + h * (_A31 * k1u + _A32 * k2u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    k4f, k4t, k4u = _theta_rates(
        f + h * (_A41 * k1f + _A42 * k2f + _A43 * k3f),
        lt + h * (_A41 * k1t + _A42 * k2t + _A43 * k3t),
        u + h * (_A41 * k1u + _A42 * k2u + _A43 * k3u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    k5f, k5t, k5u = _theta_rates(
        f + h * (_A51 * k1f + _A52 * k2f + _A53 * k3f + _A54 * k4f),
        lt + h * (_A51 * k1t + _A52 * k2t + _A53 * k3t + _A54 * k4t),
        u + h * (_A51 * k1u + _A52 * k2u + _A53 * k3u + _A54 * k4u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    k6f, k6t, k6u = _theta_rates(
        f + h * (_A61 * k1f + _A62 * k2f + _A63 * k3f + _A64 * k4f + _A65 * k5f),
        lt + h * (_A61 * k1t + _A62 * k2t + _A63 * k3t + _A64 * k4t + _A65 * k5t),
        u + h * (_A61 * k1u + _A62 * k2u + _A63 * k3u + _A64 * k4u + _A65 * k5u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    f5 = f + h * (_B1 * k1f + _B3 * k3f + _B4 * k4f + _B5 * k5f + _B6 * k6f)
    t5 = lt + h * (_B1 * k1t + _B3 * k3t + _B4 * k4t + _B5 * k5t + _B6 * k6t)
    u5 = u + h * (_B1 * k1u + _B3 * k3u + _B4 * k4u + _B5 * k5u + _B6 * k6u)
    k7f, k7t, k7u = _theta_rates(f5, t5, u5, V, tau, alpha, p, m)
    ef = h * (_E1 * k1f + _E3 * k3f + _E4 * k4f + _E5 * k5f + _E6 * k6f + _E7 * k7f)
    et = h * (_E1 * k1t + _E3 * k3t + _E4 * k4t + _E5 * k5t + _E6 * k6t + _E7 * k7t)
    eu = h * (_E1 * k1u + _E3 * k3u + _E4 * k4u + _E5 * k5u + _E6 * k6u + _E7 * k7u)
    return f5, t5, u5, ef, et, eu, k7f, k7t, k7u


@njit(cache=True)
def _dp_step_log(f, lt, u, k1f, k1t, k1u, h, V, tau, alpha, p, m):
    """The same step in (f, ln theta, u) (two copies: a branch in the rates costs ~50 %)."""
    k2f, k2t, k2u = _log_rates(
        f + h * _A21 * k1f, lt + h * _A21 * k1t, u + h * _A21 * k1u, V, tau, alpha, p, m
    )
    k3f, k3t, k3u = _log_rates(
        f + h * (_A31 * k1f + _A32 * k2f),
        lt + h * (_A31 * k1t + _A32 * k2t),
        u + h * (_A31 * k1u + _A32 * k2u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    k4f, k4t, k4u = _log_rates(
        f + h * (_A41 * k1f + _A42 * k2f + _A43 * k3f),
        lt + h * (_A41 * k1t + _A42 * k2t + _A43 * k3t),
        u + h * (_A41 * k1u + _A42 * k2u + _A43 * k3u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    k5f, k5t, k5u = _log_rates(
        f + h * (_A51 * k1f + _A52 * k2f + _A53 * k3f + _A54 * k4f),
        lt + h * (_A51 * k1t + _A52 * k2t + _A53 * k3t + _A54 * k4t),
        u + h * (_A51 * k1u + _A52 * k2u + _A53 * k3u + _A54 * k4u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    k6f, k6t, k6u = _log_rates(
        f + h * (_A61 * k1f + _A62 * k2f + _A63 * k3f + _A64 * k4f + _A65 * k5f),
        lt + h * (_A61 * k1t + _A62 * k2t + _A63 * k3t + _A64 * k4t + _A65 * k5t),
        u + h * (_A61 * k1u + _A62 * k2u + _A63 * k3u + _A64 * k4u + _A65 * k5u),
        V,
        tau,
        alpha,
        p,
        m,
    )
    f5 = f + h * (_B1 * k1f + _B3 * k3f + _B4 * k4f + _B5 * k5f + _B6 * k6f)
    t5 = lt + h * (_B1 * k1t + _B3 * k3t + _B4 * k4t + _B5 * k5t + _B6 * k6t)
    u5 = u + h * (_B1 * k1u + _B3 * k3u + _B4 * k4u + _B5 * k5u + _B6 * k6u)
    k7f, k7t, k7u = _log_rates(f5, t5, u5, V, tau, alpha, p, m)
    ef = h * (_E1 * k1f + _E3 * k3f + _E4 * k4f + _E5 * k5f + _E6 * k6f + _E7 * k7f)
    et = h * (_E1 * k1t + _E3 * k3t + _E4 * k4t + _E5 * k5t + _E6 * k6t + _E7 * k7t)
    eu = h * (_E1 * k1u + _E3 * k3u + _E4 * k4u + _E5 * k5u + _E6 * k6u + _E7 * k7u)
    return f5, t5, u5, ef, et, eu, k7f, k7t, k7u


@njit(cache=True)
def _dp_step(f, y, u, k1f, k1t, k1u, h, V, tau, alpha, p, m, lv):
    """One Dormand-Prince step: new state, error estimate and the FSAL derivative."""
    if lv:
        return _dp_step_log(f, y, u, k1f, k1t, k1u, h, V, tau, alpha, p, m)
    return _dp_step_theta(f, y, u, k1f, k1t, k1u, h, V, tau, alpha, p, m)


@njit(cache=True, inline="always")
def _slip_jacobian(f, th, tau, alpha, p, lv):
    """Jacobian of (f', y') of the sliding overdamped block, v = f - theta > 0.

    f' = V - v and (ln theta)' = (1 - theta)/tau - alpha theta^p v, so with y = ln theta
    d(ln theta)'/d(ln theta) = -theta/tau - p alpha theta^p v + alpha theta^(1+p); with
    y = theta, d theta'/d theta = (1 - 2 theta)/tau - (1 + p) alpha theta^p v + alpha theta^(1+p).
    """
    v = f - th
    if v < 0.0:
        v = 0.0
    mf = _melt_factor(th, p)
    if not lv:
        j22 = (1.0 - 2.0 * th) / tau - (1.0 + p) * alpha * mf * v + alpha * th * mf
        return -1.0, 1.0, -alpha * th * mf, j22
    j22 = -th / tau - p * alpha * mf * v + alpha * th * mf
    return -1.0, th, -alpha * mf, j22


@njit(cache=True, inline="always")
def _decay_rate(j11, j12, j21, j22):
    """Largest |lambda| over the eigenvalues of a 2x2 Jacobian with Re lambda < 0 (else 0).

    Growing modes do not limit an explicit step's stability (accuracy does), so only
    decaying ones count as stiffness.
    """
    tr = j11 + j22
    det = j11 * j22 - j12 * j21
    disc = 0.25 * tr * tr - det
    if disc >= 0.0:
        r = math.sqrt(disc)
        lo = 0.5 * tr - r  # the smaller real eigenvalue
        return -lo if lo < 0.0 else 0.0
    # complex pair 0.5 tr +- i sqrt(-disc), |lambda| = sqrt(det)
    return math.sqrt(det) if tr < 0.0 else 0.0


@njit(cache=True)
def _ros_step(f, lt, k1f, k1t, j11, j12, j21, j22, h, V, tau, alpha, p, lv):
    """One RODAS4 step of the overdamped slip equations with the Jacobian at the start.

    Returns the new (f, ln theta), the error estimate (K_6) and F at the new point
    (for the next step), and False if I - h gamma J is numerically singular.
    """
    hg = h * _RG
    w11, w12 = 1.0 - hg * j11, -hg * j12
    w21, w22 = -hg * j21, 1.0 - hg * j22
    det = w11 * w22 - w12 * w21
    if not abs(det) > 1e-12 * (abs(w11 * w22) + abs(w12 * w21)):
        return f, lt, math.inf, math.inf, k1f, k1t, False
    sc = hg / det  # K = h gamma W^-1 r
    ih = 1.0 / h
    # stage 1
    r1, r2 = k1f, k1t
    a1 = sc * (w22 * r1 - w12 * r2)
    b1 = sc * (w11 * r2 - w21 * r1)
    # stage 2
    r1, r2, _ = _rates(f + _RA21 * a1, lt + _RA21 * b1, 0.0, V, tau, alpha, p, 0.0, lv)
    r1 += ih * _RC21 * a1
    r2 += ih * _RC21 * b1
    a2 = sc * (w22 * r1 - w12 * r2)
    b2 = sc * (w11 * r2 - w21 * r1)
    # stage 3
    r1, r2, _ = _rates(
        f + _RA31 * a1 + _RA32 * a2, lt + _RA31 * b1 + _RA32 * b2, 0.0, V, tau, alpha, p, 0.0, lv
    )
    r1 += ih * (_RC31 * a1 + _RC32 * a2)
    r2 += ih * (_RC31 * b1 + _RC32 * b2)
    a3 = sc * (w22 * r1 - w12 * r2)
    b3 = sc * (w11 * r2 - w21 * r1)
    # stage 4
    r1, r2, _ = _rates(
        f + _RA41 * a1 + _RA42 * a2 + _RA43 * a3,
        lt + _RA41 * b1 + _RA42 * b2 + _RA43 * b3,
        0.0,
        V,
        tau,
        alpha,
        p,
        0.0,
        lv,
    )
    r1 += ih * (_RC41 * a1 + _RC42 * a2 + _RC43 * a3)
    r2 += ih * (_RC41 * b1 + _RC42 * b2 + _RC43 * b3)
    a4 = sc * (w22 * r1 - w12 * r2)
    b4 = sc * (w11 * r2 - w21 * r1)
    # stage 5
    f5 = f + _RA51 * a1 + _RA52 * a2 + _RA53 * a3 + _RA54 * a4
    t5 = lt + _RA51 * b1 + _RA52 * b2 + _RA53 * b3 + _RA54 * b4
    r1, r2, _ = _rates(f5, t5, 0.0, V, tau, alpha, p, 0.0, lv)
    r1 += ih * (_RC51 * a1 + _RC52 * a2 + _RC53 * a3 + _RC54 * a4)
    r2 += ih * (_RC51 * b1 + _RC52 * b2 + _RC53 * b3 + _RC54 * b4)
    a5 = sc * (w22 * r1 - w12 * r2)
    b5 = sc * (w11 * r2 - w21 * r1)
    # stage 6
    f6 = f5 + a5
    t6 = t5 + b5
    r1, r2, _ = _rates(f6, t6, 0.0, V, tau, alpha, p, 0.0, lv)
    r1 += ih * (_RC61 * a1 + _RC62 * a2 + _RC63 * a3 + _RC64 * a4 + _RC65 * a5)
    r2 += ih * (_RC61 * b1 + _RC62 * b2 + _RC63 * b3 + _RC64 * b4 + _RC65 * b5)
    a6 = sc * (w22 * r1 - w12 * r2)
    b6 = sc * (w11 * r2 - w21 * r1)
    f1 = f6 + a6
    t1 = t6 + b6
    k7f, k7t, _ = _rates(f1, t1, 0.0, V, tau, alpha, p, 0.0, lv)
    return f1, t1, a6, b6, k7f, k7t, True


@njit(cache=True)
def _step(f, lt, u, k1f, k1t, k1u, h, V, tau, alpha, p, m, stiff, j11, j12, j21, j22, lv):
    """One step of the explicit pair or, if ``stiff`` (overdamped only), of RODAS4.

    Same returns as :func:`_dp_step`; a singular Rosenbrock matrix gives an infinite error.
    """
    if stiff:
        f1, t1, ef, et, k7f, k7t, _ = _ros_step(
            f, lt, k1f, k1t, j11, j12, j21, j22, h, V, tau, alpha, p, lv
        )
        return f1, t1, 0.0, ef, et, 0.0, k7f, k7t, 0.0
    return _dp_step(f, lt, u, k1f, k1t, k1u, h, V, tau, alpha, p, m, lv)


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


@njit(cache=True, inline="always")
def _melted_for_good(th, y, lv, v, V, tau, alpha, p):
    """True when a sliding film can never heal again, so the block never resticks.

    theta = 0 exactly (y = ln theta = -inf; not a theta that merely underflows) is
    invariant for either law. For model I (p = 0) at V >= 1/(alpha tau) (theta_ss = 0,
    eq. 10 of Batista & Carlson 1998) sliding at v >= V: then d(v - V)/dt = -(v - V) - theta' and
    (ln theta)' = (1 - theta)/tau - alpha v <= 0 keep v >= V and theta falling for ever.
    """
    if (y == -math.inf) if lv else (th == 0.0):
        return True
    return p == 0.0 and alpha * tau * V >= 1.0 and v >= V


@njit(cache=True, inline="always")
def _slip_acceleration(th, kf, kt, ku, m, lv):
    """v' from the rates (f', y', u'): u' with mass, f' - theta' without."""
    if m > 0.0:
        return ku
    return kf - th * kt if lv else kf - kt


@njit(cache=True)
def _stick_inside(
    f,
    lt,
    th,
    u,
    k1f,
    k1t,
    k1u,
    h,
    f5,
    l5,
    th5,
    u5,
    k7f,
    k7t,
    k7u,
    V,
    tau,
    alpha,
    p,
    m,
    stiff,
    j11,
    j12,
    j21,
    j22,
    lv,
):
    """Step size in (0, h] at which a step from v > 0 first reaches v = 0, or -1 if none.

    Besides v < 0 at the step's end, v can dip below zero and back within one step (an
    orbit grazing the stick line, as near V_c(up)): with v' < 0 at the start and > 0 at
    the end the minimum of v is located and, if v <= 0 there, the stick before it.

    Why it is one long function: its length is argument lists, not logic. The compiled
    step passes its state as scalars, so the signature (26 parameters) and two calls of
    :func:`_locate` (21 arguments each), one a line, take 74 of its 94 code lines; the
    logic is 20 lines with one job. Moving the grazing case into a helper would add a
    signature as long and still leave this function over 80 lines; passing the state as
    tuples would change the calling convention of :func:`_locate` and :func:`_step`,
    which :func:`advance` shares.
    """
    v0 = u if m > 0.0 else f - th
    if not v0 > 0.0:
        return -1.0
    v1 = u5 if m > 0.0 else f5 - th5
    if v1 < 0.0:
        return _locate(
            f,
            lt,
            u,
            k1f,
            k1t,
            k1u,
            h,
            v0,
            v1,
            0,
            V,
            tau,
            alpha,
            p,
            m,
            stiff,
            j11,
            j12,
            j21,
            j22,
            lv,
        )
    dv0 = _slip_acceleration(th, k1f, k1t, k1u, m, lv)
    dv1 = _slip_acceleration(th5, k7f, k7t, k7u, m, lv)
    if not (dv0 < 0.0 < dv1):
        return -1.0
    hm = _locate(
        f,
        lt,
        u,
        k1f,
        k1t,
        k1u,
        h,
        -dv0,
        -dv1,
        2,
        V,
        tau,
        alpha,
        p,
        m,
        stiff,
        j11,
        j12,
        j21,
        j22,
        lv,
    )
    fm, lm, um, _, _, _, _, _, _ = _step(
        f, lt, u, k1f, k1t, k1u, hm, V, tau, alpha, p, m, stiff, j11, j12, j21, j22, lv
    )
    vm = _slip_speed(fm, lm, um, m, lv)
    if vm > 0.0:
        return -1.0
    if vm == 0.0:
        return hm
    return _locate(
        f, lt, u, k1f, k1t, k1u, hm, v0, vm, 0, V, tau, alpha, p, m, stiff, j11, j12, j21, j22, lv
    )


@njit(cache=True)
def _locate(
    f,
    lt,
    u,
    k1f,
    k1t,
    k1u,
    h_hi,
    g_lo,
    g_hi,
    kind,
    V,
    tau,
    alpha,
    p,
    m,
    stiff,
    j11,
    j12,
    j21,
    j22,
    lv,
):
    """Step size h* in (0, h_hi] at which an event function crosses zero (Illinois).

    kind 0: slip speed v (stick event); kind 1: V - v (force maximum); kind 2: -v'
    (a minimum of v). g_lo is the value at h = 0 (> 0) and g_hi at h_hi (<= 0). Each trial is one
    step of the method (``stiff``: RODAS4 with the Jacobian j) from the step start.
    """
    a, b = 0.0, h_hi
    ga, gb = g_lo, g_hi
    side = 0
    x = b
    for _ in range(60):
        x = (a * gb - b * ga) / (gb - ga)
        if not (a < x < b):
            x = 0.5 * (a + b)
        f5, t5, u5, _, _, _, _, _, _ = _step(
            f, lt, u, k1f, k1t, k1u, x, V, tau, alpha, p, m, stiff, j11, j12, j21, j22, lv
        )
        if kind == 2:
            kf, kt, ku = _rates(f5, t5, u5, V, tau, alpha, p, m, lv)
            gx = -_slip_acceleration(math.exp(t5) if lv else t5, kf, kt, ku, m, lv)
        else:
            v = _slip_speed(f5, t5, u5, m, lv)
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
    allow_stiff=True,
):
    """Integrate at constant drive V~ from ``state`` up to time ``t_end``.

    Why it is one long function: it is the compiled event loop of the stick-slip
    integrator (slip steps, stick phases, event detection, sampling, stopping rules),
    and splitting the loop across numba calls would pass its state through arrays on
    every step; the separable pieces (the stages, the stick closed forms, the event
    roots) are helpers already.

    Parameters
    ----------
    state : float64[7]
        [t, f, theta, u, stuck, h, ln theta] -- updated in place; h is the step size to
        try next; ln theta is used only where theta < 1e-300 (it may have underflowed).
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
    counters : int64[7]
        Events stored, sticks, slips, steps, rejected steps, samples written, and of
        the steps those taken by the Rosenbrock method.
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
        amplitude changes monotonically) and will not stick again; likewise when the
        film can never heal again (theta = 0, or model I's melted trap, see
        :func:`_melted_for_good`).
    stop_after_peaks : int
        Return STATUS_STOPPED at the force maximum that makes this many in this call
        (0: never); the state is then exactly at that maximum.
    allow_stiff : bool
        Let stiff slip phases of the overdamped block switch to RODAS4 (module
        docstring); False keeps the explicit pair throughout (for comparisons).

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
    # ln theta carries the state where theta underflows (deep melting: model I at
    # large alpha~ reaches ln theta ~ -2800); see the slip phase below
    log_th = state[LOG_TH] if th < 1e-300 else (math.log(th) if th > 0.0 else -math.inf)
    lv = False  # slip variable y: ln theta (lv) or theta
    y = th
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
            log_th = math.log(th) if th > 0.0 else -math.inf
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

        # ---- slip phase, in (f, y, u) ------------------------------------------------
        # y = theta, or ln theta below THETA_LOG: (ln theta)' is smooth however deep the
        # film melts and its error is a relative error of theta; theta itself is cheaper
        lv = th < THETA_LOG
        y = log_th if lv else th
        k1f, k1t, k1u = _rates(f, y, u, V, tau, alpha, p, m, lv)
        last_peak = math.inf
        # stiffness is judged from the Jacobian at each step start (overdamped only)
        stiff = False
        j11, j12, j21, j22 = 0.0, 0.0, 0.0, 0.0
        decay = 0.0
        bound = 0.0
        fresh = False  # the Jacobian belongs to the current start point
        while True:
            if steps >= max_steps:
                status = STATUS_MAX_STEPS
                break
            steps += 1
            j = counters[N_SAMPLES]
            t_target = t_end
            if j < n_samples and sample_times[j] < t_target:
                t_target = sample_times[j]
            if (lv and th > THETA_LIN) or (not lv and th < THETA_LOG):
                # change of slip variable at a step boundary (hysteresis between the two)
                lv = not lv
                y = (math.log(th) if th > 0.0 else -math.inf) if lv else th
                k1f, k1t, k1u = _rates(f, y, u, V, tau, alpha, p, m, lv)
                fresh = False
            if allow_stiff and m == 0.0:
                if not fresh:
                    j11, j12, j21, j22 = _slip_jacobian(f, th, tau, alpha, p, lv)
                    bound = max(2.0, abs(j21) + abs(j22))  # >= |lambda| (row sums)
                    decay = -1.0  # computed only where the bound allows stiffness
                    fresh = True
                if h * bound > (STIFF_OFF if stiff else STIFF_ON):
                    if decay < 0.0:
                        decay = _decay_rate(j11, j12, j21, j22)
                    # hysteresis between the two thresholds keeps the method from flickering
                    stiff = h * decay >= STIFF_OFF if stiff else h * decay > STIFF_ON
                else:
                    stiff = False
            h_try = h
            hit_target = False
            if t + h_try >= t_target:
                h_try = t_target - t
                hit_target = True
            if h_try <= 0.0:
                hit_target = True
                h_try = 0.0
            if h_try > 0.0:
                if stiff:
                    counters[N_STIFF_STEPS] += 1
                if stiff:
                    f5, y5, ef, ey, k7f, k7t, _ = _ros_step(
                        f, y, k1f, k1t, j11, j12, j21, j22, h_try, V, tau, alpha, p, lv
                    )
                    u5, eu, k7u = 0.0, 0.0, 0.0
                else:
                    f5, y5, u5, ef, ey, eu, k7f, k7t, k7u = _dp_step(
                        f, y, u, k1f, k1t, k1u, h_try, V, tau, alpha, p, m, lv
                    )
                sf = atol + rtol * max(abs(f), abs(f5))
                if lv:
                    # an error in ln theta is a relative error in theta; rtol |ln theta|
                    # keeps the healing time ~ tau |ln theta| as accurate
                    sy = atol + rtol * max(1.0, abs(y), abs(y5))
                else:
                    sy = atol + rtol * max(abs(y), abs(y5))
                err = (ef / sf) ** 2 + (ey / sy) ** 2
                if m > 0.0:
                    su = atol + rtol * max(abs(u), abs(u5))
                    err = (err + (eu / su) ** 2) / 3.0
                else:
                    err = err / 2.0
                err = math.sqrt(err)
                # exponent of the step-size update: 1/(order of the error estimate + 1)
                q = 0.25 if stiff else 0.2
                # theta cannot exceed 1. Near the healed fixed point an explicit step at
                # its stability limit overshoots by about the error tolerance: that is
                # clamped; a real overshoot is rejected. In theta itself a step may not
                # melt past half of THETA_LOG: below it ln theta takes over
                top = 0.0 if lv else 1.0
                if top < y5 <= top + 10.0 * sy:
                    y5 = top
                if not (err <= 1.0) or y5 > top or (not lv and y5 < 0.5 * THETA_LOG):
                    counters[N_REJECTED] += 1
                    if err <= 1.0:
                        factor = 0.5  # accurate, but theta left its range: halve
                    else:
                        factor = 0.2 if not err < 1e300 else max(0.2, 0.9 * err**-q)
                    h = h_try * factor
                    if h < 1e-14 * (1.0 + abs(t)):
                        status = STATUS_STEP_FAILURE
                        break
                    continue
                th5 = math.exp(y5) if lv else y5
                v0 = f - th if m == 0.0 else u
                v1 = f5 - th5 if m == 0.0 else u5
                hs = -1.0
                # the call only where v ends below zero or has a minimum inside the step
                if v0 > 0.0 and (
                    v1 < 0.0
                    or _slip_acceleration(th, k1f, k1t, k1u, m, lv)
                    < 0.0
                    < _slip_acceleration(th5, k7f, k7t, k7u, m, lv)
                ):
                    hs = _stick_inside(
                        f, y, th, u, k1f, k1t, k1u, h_try, f5, y5, th5, u5, k7f, k7t, k7u,
                        V, tau, alpha, p, m, stiff, j11, j12, j21, j22, lv,
                    )  # fmt: skip
                if hs > 0.0:
                    # stick event inside this step
                    f5, y5, u5, _, _, _, _, _, _ = _step(
                        f,
                        y,
                        u,
                        k1f,
                        k1t,
                        k1u,
                        hs,
                        V,
                        tau,
                        alpha,
                        p,
                        m,
                        stiff,
                        j11,
                        j12,
                        j21,
                        j22,
                        lv,
                    )
                    t = t + hs
                    th = min(math.exp(y5) if lv else max(y5, 0.0), 1.0)
                    y = (math.log(th) if th > 0.0 else -math.inf) if lv else th
                    f = th if m == 0.0 else f5
                    u = 0.0
                    fresh = False
                    if m > 0.0 and f > th:
                        # the spring still pulls harder than static friction holds: no stick
                        k1f, k1t, k1u = _rates(f, y, u, V, tau, alpha, p, m, lv)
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
                        f,
                        y,
                        u,
                        k1f,
                        k1t,
                        k1u,
                        h_try,
                        V - v0,
                        V - v1,
                        1,
                        V,
                        tau,
                        alpha,
                        p,
                        m,
                        stiff,
                        j11,
                        j12,
                        j21,
                        j22,
                        lv,
                    )
                    fp, yp, up, _, _, _, _, _, _ = _step(
                        f,
                        y,
                        u,
                        k1f,
                        k1t,
                        k1u,
                        hp,
                        V,
                        tau,
                        alpha,
                        p,
                        m,
                        stiff,
                        j11,
                        j12,
                        j21,
                        j22,
                        lv,
                    )
                    if t + hp >= window_start:
                        k = counters[N_EVENTS]
                        if k < n_ev_max:
                            events[k, 0] = t + hp
                            events[k, 1] = PEAK_EVENT
                            events[k, 2] = fp
                            events[k, 3] = math.exp(yp) if lv else yp
                        counters[N_EVENTS] = k + 1
                    peaks_here += 1
                    if stop_after_peaks > 0 and peaks_here >= stop_after_peaks:
                        t = t + hp
                        f, y, u = fp, yp, up
                        th = math.exp(y) if lv else y
                        status = STATUS_STOPPED
                        break
                    if stop_on_decay and fp < last_peak and last_peak < math.inf:
                        t = t + h_try
                        f, y, u = f5, y5, u5
                        th = th5
                        status = STATUS_ESCAPED
                        break
                    last_peak = fp
                t = t_target if hit_target else t + h_try
                f, y, u = f5, y5, u5
                th = th5
                k1f, k1t, k1u = k7f, k7t, k7u
                fresh = False
                if stop_on_decay and _melted_for_good(th, y, lv, v1, V, tau, alpha, p):
                    status = STATUS_ESCAPED
                    break
                grow = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err**-q))
                if not hit_target:
                    h = h_try * grow
                else:
                    h = max(h, h_try * grow) if h_try < h else h_try * grow
            if hit_target:
                j = counters[N_SAMPLES]
                while j < n_samples and sample_times[j] <= t:
                    samples[j, 0] = f
                    samples[j, 1] = max(_slip_speed(f, y, u, m, lv), 0.0)
                    samples[j, 2] = th
                    samples[j, 3] = 0.0
                    j += 1
                counters[N_SAMPLES] = j
                if t >= t_end:
                    break
        log_th = y if lv else (math.log(th) if th > 0.0 else -math.inf)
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
    state[LOG_TH] = log_th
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
        k1f, k1t, _ = _theta_rates(f, th, 0.0, V, tau, alpha, p, 0.0)
        k2f, k2t, _ = _theta_rates(
            f + 0.5 * h * k1f, th + 0.5 * h * k1t, 0.0, V, tau, alpha, p, 0.0
        )
        k3f, k3t, _ = _theta_rates(
            f + 0.5 * h * k2f, th + 0.5 * h * k2t, 0.0, V, tau, alpha, p, 0.0
        )
        k4f, k4t, _ = _theta_rates(f + h * k3f, th + h * k3t, 0.0, V, tau, alpha, p, 0.0)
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
    log_theta = math.log(theta) if theta > 0.0 else -math.inf
    return np.array([t, f, theta, u, 1.0 if stuck else 0.0, 0.0, log_theta])


@njit(cache=True)
def return_map(theta_stick, V, tau, alpha, p, rtol, atol, t_max, allow_stiff=True):
    """Stick-to-stick return map of the overdamped block (the Poincare map of stick slip).

    Starting stuck at f = theta = ``theta_stick`` (a stick onset), heal and load in
    closed form, slip, and integrate until the next stick onset. Returns
    (theta at the next stick onset, time taken, status, steps), with NaN for theta
    when the orbit does not stick again (it spirals into steady sliding, or t_max
    passed); steps counts the slip steps, accepted and rejected.
    """
    state = np.empty(STATE_SIZE)
    state[T] = 0.0
    state[F] = theta_stick
    state[TH] = theta_stick
    state[U] = 0.0
    state[STUCK] = 1.0
    state[H] = 0.0
    state[LOG_TH] = math.log(theta_stick) if theta_stick > 0.0 else -math.inf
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
        0,
        allow_stiff,
    )
    steps = counters[N_STEPS]
    if status == STATUS_STOPPED:
        return state[TH], state[T], status, steps
    return math.nan, state[T], status, steps


@njit(cache=True)
def _sliding_state(f, theta, u):
    state = np.empty(STATE_SIZE)
    state[T] = 0.0
    state[F] = f
    state[TH] = theta
    state[U] = u
    state[STUCK] = 0.0
    state[H] = 0.0
    state[LOG_TH] = math.log(theta) if theta > 0.0 else -math.inf
    return state


@njit(cache=True)
def _restart(state, V, tau, alpha, p, m, window, rtol, atol, max_steps, allow_stiff, sticks):
    """Restart the drive at V from ``state`` (in place) until the first force maximum, or
    the first stick when ``sticks``; returns (status, stuck before that maximum)."""
    events = np.empty((4, 4))
    counters = np.zeros(COUNTER_SIZE, dtype=np.int64)
    was_stuck = state[STUCK] > 0.5
    status = advance(
        state,
        V,
        tau,
        alpha,
        p,
        m,
        state[T] + window,
        rtol,
        atol,
        np.empty(0),
        np.empty((0, 4)),
        events,
        counters,
        state[T],
        1 if sticks else 0,
        max_steps,
        False,
        1,
        allow_stiff,
    )
    return status, was_stuck or counters[N_STICKS] > 0


@njit(cache=True)
def _hold(state, t_end, tau, alpha, p, m, rtol, atol, max_steps, allow_stiff, stop_at_stick):
    """The drive stopped (V = 0) from ``state`` up to time ``t_end`` (in place)."""
    events = np.empty((1, 4))
    counters = np.zeros(COUNTER_SIZE, dtype=np.int64)
    return advance(
        state,
        0.0,
        tau,
        alpha,
        p,
        m,
        t_end,
        rtol,
        atol,
        np.empty(0),
        np.empty((0, 4)),
        events,
        counters,
        math.inf,
        1 if stop_at_stick else 0,
        max_steps,
        False,
        0,
        allow_stiff,
    )


@njit(cache=True)
def stop_start_peaks(
    f_ss, th_ss, u_ss, V, tau, alpha, p, m, stop_times, window, rtol, atol, max_steps, allow_stiff
):
    """The stop-start protocol for every stop time in one call (dimensionless).

    From steady sliding (f_ss, th_ss, u_ss) the drive stops; the stopped phase is
    integrated once, through the stop times in increasing order, and at each a copy of
    the state is restarted at drive V until its first force maximum (at most ``window``
    later). Returns (peaks, restuck, status): the spring force at that maximum (or at
    the end of the window), whether the block was stuck at the restart or stuck before
    the maximum (the stiction branch of the spike curve), and each run's worst status.
    """
    n = stop_times.shape[0]
    order = np.argsort(stop_times)
    peaks = np.empty(n)
    restuck = np.zeros(n, dtype=np.bool_)
    status = np.zeros(n, dtype=np.int64)
    state = _sliding_state(f_ss, th_ss, u_ss)
    held = STATUS_DONE
    for i in order:
        if stop_times[i] > state[T]:
            s = _hold(
                state, stop_times[i], tau, alpha, p, m, rtol, atol, max_steps, allow_stiff, False
            )
            if s < 0:
                held = s
        run = state.copy()
        s, stuck = _restart(
            run, V, tau, alpha, p, m, window, rtol, atol, max_steps, allow_stiff, False
        )
        peaks[i] = run[F]
        restuck[i] = stuck
        status[i] = held if held < 0 else s
    return peaks, restuck, status


@njit(cache=True)
def _stop_start_row(
    i, f_ss, th_ss, u_ss, V, tau, alpha, p, m, stop_times, window, rtol, atol, peaks, status
):
    """Row ``i`` of :func:`stop_start_peaks_rows`: spring-force maxima into ``peaks[i]``,
    worst status into ``status[i]``."""
    pk, _, st = stop_start_peaks(
        f_ss[i],
        th_ss[i],
        u_ss[i],
        V[i],
        tau[i],
        alpha[i],
        p,
        m[i],
        stop_times[i],
        window[i],
        rtol,
        atol,
        10_000_000,
        True,
    )
    peaks[i] = pk
    status[i] = st.min()


@njit(cache=True)
def stop_start_peaks_rows(f_ss, th_ss, u_ss, V, tau, alpha, p, m, stop_times, window, rtol, atol):
    """:func:`stop_start_peaks` for many parameter sets, one row each (``stop_times``
    (n, n_stops), the rest (n,) but the exponent p): (peaks (n, n_stops), worst status (n,))."""
    n = V.shape[0]
    peaks = np.empty(stop_times.shape)
    status = np.zeros(n, dtype=np.int64)
    for i in range(n):
        _stop_start_row(
            i, f_ss, th_ss, u_ss, V, tau, alpha, p, m, stop_times, window, rtol, atol, peaks, status
        )
    return peaks, status


@njit(cache=True, parallel=True)
def stop_start_peaks_rows_parallel(
    f_ss, th_ss, u_ss, V, tau, alpha, p, m, stop_times, window, rtol, atol
):
    """:func:`stop_start_peaks_rows` with the rows shared among numba's threads (each row
    is independent, so the result is the same)."""
    n = V.shape[0]
    peaks = np.empty(stop_times.shape)
    status = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        _stop_start_row(
            i, f_ss, th_ss, u_ss, V, tau, alpha, p, m, stop_times, window, rtol, atol, peaks, status
        )
    return peaks, status


@njit(cache=True)
def stop_start_onset(
    f_ss, th_ss, u_ss, V, tau, alpha, p, m, t_max, window, rtol, atol, max_steps, allow_stiff, xtol
):
    """The stop time at which the spike curve changes branch (dimensionless), by bisection.

    Below it the block, restarted, slides on to its first force maximum; from it on the
    block sticks first (it was stuck at the restart, or sticks while the drive reloads
    it) and the stiction spike follows. At the stop time where the block sticks during
    the stop, it is stuck at the restart, so the change lies before that; bisection
    assumes a single change. Returns (onset, status): ``inf`` when the block does not
    stick within a stop of ``t_max``.
    """
    state = _sliding_state(f_ss, th_ss, u_ss)
    probe = state.copy()
    s = _hold(probe, t_max, tau, alpha, p, m, rtol, atol, max_steps, allow_stiff, True)
    if s < 0:
        return math.nan, s
    if not probe[STUCK] > 0.5:
        return math.inf, STATUS_DONE
    lo, hi = 0.0, probe[T]
    for _ in range(200):  # from the stick time down to its 2**-200: the change is at 0
        if not hi - lo > xtol * hi:
            break
        mid = 0.5 * (lo + hi)
        at = state.copy()
        s = _hold(at, mid, tau, alpha, p, m, rtol, atol, max_steps, allow_stiff, False)
        if s < 0:
            return math.nan, s
        run = at.copy()
        s, stuck = _restart(
            run, V, tau, alpha, p, m, window, rtol, atol, max_steps, allow_stiff, True
        )
        if s < 0:
            return math.nan, s
        if stuck:
            hi = mid
        else:
            lo = mid
            state = at
    return hi, STATUS_DONE


@njit(cache=True)
def _onset_row(
    i, f_ss, th_ss, u_ss, V, tau, alpha, p, m, t_max, window, rtol, atol, xtol, onset, status
):
    """Row ``i`` of :func:`stop_start_onset_rows`."""
    onset[i], status[i] = stop_start_onset(
        f_ss[i],
        th_ss[i],
        u_ss[i],
        V[i],
        tau[i],
        alpha[i],
        p,
        m[i],
        t_max[i],
        window[i],
        rtol,
        atol,
        10_000_000,
        True,
        xtol,
    )


@njit(cache=True)
def stop_start_onset_rows(f_ss, th_ss, u_ss, V, tau, alpha, p, m, t_max, window, rtol, atol, xtol):
    """:func:`stop_start_onset` for many parameter sets (arrays (n,) but the exponent p):
    (onsets (n,), statuses (n,))."""
    n = V.shape[0]
    onset = np.empty(n)
    status = np.zeros(n, dtype=np.int64)
    for i in range(n):
        _onset_row(
            i,
            f_ss,
            th_ss,
            u_ss,
            V,
            tau,
            alpha,
            p,
            m,
            t_max,
            window,
            rtol,
            atol,
            xtol,
            onset,
            status,
        )
    return onset, status


@njit(cache=True, parallel=True)
def stop_start_onset_rows_parallel(
    f_ss, th_ss, u_ss, V, tau, alpha, p, m, t_max, window, rtol, atol, xtol
):
    """:func:`stop_start_onset_rows` with the rows shared among numba's threads."""
    n = V.shape[0]
    onset = np.empty(n)
    status = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        _onset_row(
            i,
            f_ss,
            th_ss,
            u_ss,
            V,
            tau,
            alpha,
            p,
            m,
            t_max,
            window,
            rtol,
            atol,
            xtol,
            onset,
            status,
        )
    return onset, status
