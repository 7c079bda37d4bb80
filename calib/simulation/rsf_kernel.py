"""The compiled integrator of the dry rate-and-state laws (one kernel for every law).

Equations (SI; :mod:`calib.laws.rate_state`): friction
mu = mu0 + a (ln v - ln v0) + sum_i b_i (ln theta_i + c_i), c_i = ln(v0/(s Dc_i)),
state rates G_i = d ln theta_i/dt = rate(v, theta_i, Dc_i, extra_i, dmu/dt) (the law's
cfunc, passed in by address: :func:`_call_rate`), spring d f/dt = k (v_lp - v) with
f = mu + eta v + mass dv/dt. Three modes, one state layout y = (ln v, ln theta_1..n[, f]):

* quasi-static (mass = 0): d ln v/dt = (k (v_lp - v) - sum b_i G_i)/(a + eta v);
* inertial (mass > 0): f is a state, d ln v/dt = (f - mu - eta v)/(mass v);
* imposed velocity (k = inf): v = v_lp, only the states evolve (ln v is not used).

The friction rate D = dmu/dt that a law may need satisfies D = alpha + beta sum_i b_i
G_i(D) (quasi-static: alpha = a k (v_lp - v)/(a + eta v), beta = eta v/(a + eta v);
inertial: alpha = a d ln v/dt, beta = 1; imposed: alpha = 0, beta = 1); it is found
by secant steps, exact after one for a rate affine in D.

Two integrators, both error-controlled, switched automatically (``method='auto'``, the
default, as LSODA switches Adams and BDF):

* DOP853 (Hairer, Norsett & Wanner, Solving ODEs I, II.10; scipy's coefficients), an
  explicit Runge-Kutta pair of order 8 with a continuous output of order 7, where the
  problem is not stiff: velocity steps and holds of lab records take tens to hundreds
  of steps at rtol 1e-12 (RODAS4 alone took 4806 on rsfmodel's velocity step);
* RODAS4 (Hairer & Wanner, Solving ODEs II, IV.7; the coefficients of their rodas.f), a
  stiffly accurate, L-stable Rosenbrock method of order 4 with an embedded order-3
  error estimate and a continuous output of order 3, where it is: the inertial
  relaxation of a slider with mass (rate a/(mass v)), fast slip events, arrests. Its
  Jacobian is by forward differences.

DOP853 hands over to RODAS4 after 15 steps whose h lambda, estimated from two stages at
t + h (Hairer's stiffness test), exceeds 3 (6 steps below it reset the count); RODAS4
hands back after 15 steps in a row with h ||J||_inf < 1.5. DOP853 runs at rtol/100:
its steps are far more accurate than its estimate, but its continuous output was up to
30 rtol off between long steps. Integration runs segment by segment of the piecewise-constant
load-point velocity, with the last step of each segment ending exactly on its
boundary, so that no stage straddles a change of v_lp; samples inside a step come from
the continuous output of the method that took it.

Error control: the log components are controlled in absolute terms (that is, v and
theta relatively) to ``rtol``; f to ``atol + rtol |f|``.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from scipy.integrate._ivp import dop853_coefficients as _dop853

QUASI_STATIC, INERTIAL, IMPOSED = 0, 1, 2


@intrinsic
def _call_rate(typingctx, address, v, theta, dc, extra, dmu_dt):
    """Call the state rate whose cfunc lives at ``address`` (a plain indirect call).

    The law's cfunc travels into the kernel as its address (int64), not as a numba
    ``FunctionType`` value: both compile the kernel once for every law, but passing a
    ``FunctionType`` down to an inner function cost ~100 ns per call (measured, numba
    0.68), eight times a whole right-hand side; the address costs nothing.
    """
    sig = types.float64(types.int64, *([types.float64] * 5))

    def codegen(context, builder, signature, args):
        double = ir.DoubleType()
        fnty = ir.FunctionType(double, [double] * 5)
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), args[1:])

    return sig, codegen


STATUS_OK = 0
STATUS_STEP_TOO_SMALL = -1  # typically: unbounded growth of v (k < k_c, no damping or mass)
STATUS_MAX_STEPS = -2
STATUS_NOT_FINITE = -3

STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_STEP_TOO_SMALL: "the step size stayed at the resolution of time (v grew without "
    "bound: unstable sliding without radiation damping or mass?)",
    STATUS_MAX_STEPS: "the maximum number of steps was reached",
    STATUS_NOT_FINITE: "the solution stopped being finite (v grew without bound: unstable "
    "sliding without radiation damping or mass?)",
}

# parameter row: P_* then 4 numbers per state variable from P_STATES on
P_MU0, P_A, P_LNV0, P_K, P_ETA, P_MASS = 0, 1, 2, 3, 4, 5
P_STATES = 6
S_B, S_DC, S_EXTRA, S_C = 0, 1, 2, 3
PER_STATE = 4

# counters per run
C_STATUS, C_STEPS, C_REJECTED, C_EVALS, C_FORCED, C_SWITCHES = 0, 1, 2, 3, 4, 5
COUNTERS = 6
#: consecutive steps at the resolution of time after which the run is declared failed
MAX_FORCED = 10_000

# RODAS4 (rodas.f, METH = 1)
_GAMMA = 0.25
_A21 = 1.544
_A31, _A32 = 0.9466785280815826, 0.2557011698983284
_A41, _A42, _A43 = 3.314825187068521, 2.896124015972201, 0.9986419139977817
_A51, _A52, _A53, _A54 = (
    1.221224509226641,
    6.019134481288629,
    12.53708332932087,
    -0.687886036105895,
)
_C21 = -5.6688
_C31, _C32 = -2.430093356833875, -0.2063599157091915
_C41, _C42, _C43 = -0.1073529058151375, -9.594562251023355, -20.47028614809616
_C51, _C52, _C53, _C54 = (
    7.496443313967647,
    -10.24680431464352,
    -33.99990352819905,
    11.7089089320616,
)
_C61, _C62, _C63, _C64, _C65 = (
    8.083246795921522,
    -7.981132988064893,
    -31.52159432874371,
    16.31930543123136,
    -6.058818238834054,
)
_D21, _D22, _D23, _D24, _D25 = (
    10.12623508344586,
    -7.487995877610167,
    -34.80091861555747,
    -7.992771707568823,
    1.025137723295662,
)
_D31, _D32, _D33, _D34, _D35 = (
    -0.6762803392801253,
    6.087714651680015,
    16.43084320892478,
    24.76722511418386,
    -6.594389125716872,
)

_EPS = 2.220446049250313e-16
# the same RODAS4 coefficients as arrays (rows: stage), for the loops of _rodas_step
_ROS_A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [_A21, 0.0, 0.0, 0.0, 0.0],
        [_A31, _A32, 0.0, 0.0, 0.0],
        [_A41, _A42, _A43, 0.0, 0.0],
        [_A51, _A52, _A53, _A54, 0.0],
    ]
)
_ROS_C = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [_C21, 0.0, 0.0, 0.0, 0.0],
        [_C31, _C32, 0.0, 0.0, 0.0],
        [_C41, _C42, _C43, 0.0, 0.0],
        [_C51, _C52, _C53, _C54, 0.0],
        [_C61, _C62, _C63, _C64, _C65],
    ]
)
_ROS_D2 = np.array([_D21, _D22, _D23, _D24, _D25])
_ROS_D3 = np.array([_D31, _D32, _D33, _D34, _D35])

# DOP853 (Hairer, Norsett & Wanner, Solving ODEs I, II.10; Hairer's dop853.f): the
# coefficients as scipy ships them (scipy.integrate's DOP853, a dependency of calib)
_DOP_A = np.ascontiguousarray(_dop853.A)
_DOP_B = np.ascontiguousarray(_dop853.B)
_DOP_E3 = np.ascontiguousarray(_dop853.E3)
_DOP_E5 = np.ascontiguousarray(_dop853.E5)
_DOP_D = np.ascontiguousarray(_dop853.D)
#: h lambda above which a DOP853 step counts as limited by stability. dop853.f uses
#: 6.1; measured here, DOP853 then crawled through the inertial relaxation of a slider
#: with mass at rtol 1e-12 (two million steps, no switch): its stability-limited steps
#: sat below 6.1
_DOP_STIFF = 3.0
_DOP_TOLERANCE = 1e-2  # DOP853 runs at rtol * this (see integrate_one)
_DOP_TIGHTEST = 1e-13  # but not tighter than this (or rtol itself, if tighter)
_STIFF_STEPS = 15  # stiff steps in a row that switch DOP853 -> RODAS4 (and back: calm ones)
_CALM_STEPS = 6  # non-stiff DOP853 steps that reset the count

METHOD_AUTO, METHOD_RODAS4, METHOD_DOP853 = 0, 1, 2
METHODS = {"auto": METHOD_AUTO, "rodas4": METHOD_RODAS4, "dop853": METHOD_DOP853}

_SAFETY = 0.9
_FAC_MIN = 0.2  # smallest step-size ratio after a step
_FAC_MAX = 6.0
# Jacobian by forward differences (step ~sqrt(eps)): measured, central differences
# (step ~eps^(1/3)) changed neither the errors nor the step counts, at twice the cost
_FD_STEP_FORWARD = 1.5e-8
SECANT_STEPS = 12  # at most, for dmu/dt (one suffices for a rate affine in it)


@njit(cache=True, error_model="numpy", inline="always")
def _state_sum(rate, n, v, y, prm, D, g):
    """G_i = rate(v, theta_i, ...) into g; returns sum_i b_i G_i."""
    s = 0.0
    for i in range(n):
        j = P_STATES + PER_STATE * i
        gi = _call_rate(rate, v, math.exp(y[1 + i]), prm[j + S_DC], prm[j + S_EXTRA], D)
        g[i] = gi
        s += prm[j + S_B] * gi
    return s


@njit(cache=True, error_model="numpy", inline="always")
def _friction(n, lnv, y, prm):
    mu = prm[P_MU0] + prm[P_A] * (lnv - prm[P_LNV0])
    for i in range(n):
        j = P_STATES + PER_STATE * i
        mu += prm[j + S_B] * (y[1 + i] + prm[j + S_C])
    return mu


@njit(cache=True, error_model="numpy", inline="always")
def _rates(rate, uses_rate, mode, n, y, vlp, prm, dy, g):
    """dy/dt into ``dy`` (g: work array of n state rates); returns the friction rate D
    the state rates were evaluated at (0 for a law that does not use it)."""
    a = prm[P_A]
    eta = prm[P_ETA]
    v = vlp if mode == IMPOSED else math.exp(y[0])
    if mode == QUASI_STATIC:
        spring = prm[P_K] * (vlp - v)
        den = a + eta * v
        alpha = a * spring / den
        beta = eta * v / den
    elif mode == INERTIAL:
        x = (y[n + 1] - _friction(n, y[0], y, prm) - eta * v) / (prm[P_MASS] * v)
        alpha = a * x
        beta = 1.0
    else:
        alpha = 0.0
        beta = 1.0
    D = 0.0
    if not uses_rate:
        sbg = _state_sum(rate, n, v, y, prm, 0.0, g)
    elif beta == 0.0:
        D = alpha
        sbg = _state_sum(rate, n, v, y, prm, alpha, g)
    else:
        # D = alpha + beta sum b G(D): secant steps from a fixed-point iterate
        d0 = alpha
        phi0 = alpha + beta * _state_sum(rate, n, v, y, prm, d0, g) - d0
        d1 = d0 + phi0
        sbg = _state_sum(rate, n, v, y, prm, d1, g)
        phi1 = alpha + beta * sbg - d1
        for _ in range(SECANT_STEPS):
            if phi1 == phi0 or abs(phi1) <= 1e-15 * (abs(d1) + abs(alpha)):
                break
            d2 = d1 - phi1 * (d1 - d0) / (phi1 - phi0)
            d0, phi0 = d1, phi1
            d1 = d2
            sbg = _state_sum(rate, n, v, y, prm, d1, g)
            phi1 = alpha + beta * sbg - d1
        D = d1
    if mode == QUASI_STATIC:
        dy[0] = (prm[P_K] * (vlp - v) - sbg) / (a + eta * v)
    elif mode == INERTIAL:
        dy[0] = x
        dy[n + 1] = prm[P_K] * (vlp - v)
    else:
        dy[0] = 0.0
    for i in range(n):
        dy[1 + i] = g[i]
    return D


# ----------------------------------------------------------------------------------------
# forward sensitivities: z = (y, S[:, 0], ..., S[:, P-1]), S = dy/dq for P directions q.
# Each direction is given by the derivatives of the parameter row along it (dprm[:, p],
# made by the caller from the law's parameters) and by S(0); dS/dt = (df/dy) S +
# (df/dprm) dprm, evaluated exactly by :func:`_tangents` (the derivative of
# :func:`_rates` along each direction, written out line by line).

#: arguments of a state rate, in the order of its signature (the ``which`` of a partial)
D_V, D_THETA, D_DC, D_EXTRA, D_DMU = 0, 1, 2, 3, 4
#: relative step of the fallback derivative of a state rate (fourth-order central
#: differences: truncation ~ h^4, rounding ~ eps/h, both ~1e-12 relative at h = 1e-3)
_PARTIAL_STEP = 1e-3


@intrinsic
def _call_partial(typingctx, address, v, theta, dc, extra, dmu_dt, which):
    """Call the law's partial-derivative cfunc at ``address`` (as :func:`_call_rate`)."""
    sig = types.float64(types.int64, *([types.float64] * 5), types.int64)

    def codegen(context, builder, signature, args):
        double = ir.DoubleType()
        fnty = ir.FunctionType(double, [double] * 5 + [ir.IntType(64)])
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), args[1:])

    return sig, codegen


@njit(cache=True, error_model="numpy", inline="always")
def _rate_at(rate, v, theta, dc, extra, D, which, x):
    """The state rate with argument ``which`` replaced by x."""
    if which == D_V:
        return _call_rate(rate, x, theta, dc, extra, D)
    if which == D_THETA:
        return _call_rate(rate, v, x, dc, extra, D)
    if which == D_DC:
        return _call_rate(rate, v, theta, x, extra, D)
    if which == D_EXTRA:
        return _call_rate(rate, v, theta, dc, x, D)
    return _call_rate(rate, v, theta, dc, extra, x)


@njit(cache=True, error_model="numpy", _nrt=False)
def _partial(rate, deriv, v, theta, dc, extra, D, which):
    """d rate/d (argument ``which``): the law's own derivative when it gives one
    (``deriv`` != 0), else fourth-order central differences of the compiled rate.

    The fallback is a finite difference of the scalar state rate alone (not of the
    solution): relative steps h = 1e-3 of v, theta, Dc (positive), steps of 1e-3 of
    the argument's size for extra and dmu/dt, so that error ~1e-12 relative, and exact
    to rounding for a rate affine in the argument (Nagata's dmu/dt). A complex step
    would be exact, but numba's math functions take no complex argument and a rate may
    compare v with 0 (the slip law): every plugin would have to be written for it.
    """
    if deriv != 0:
        return _call_partial(deriv, v, theta, dc, extra, D, which)
    if which == D_V:
        x = v
        h = _PARTIAL_STEP * v
    elif which == D_THETA:
        x = theta
        h = _PARTIAL_STEP * theta
    elif which == D_DC:
        x = dc
        h = _PARTIAL_STEP * dc
    elif which == D_EXTRA:
        x = extra
        h = _PARTIAL_STEP * max(abs(extra), 1.0)
    else:
        x = D
        h = _PARTIAL_STEP * max(abs(D), v / dc, 1e-12)
    if not h > 0.0:
        return 0.0
    f1 = _rate_at(rate, v, theta, dc, extra, D, which, x + h)
    f_1 = _rate_at(rate, v, theta, dc, extra, D, which, x - h)
    f2 = _rate_at(rate, v, theta, dc, extra, D, which, x + 2.0 * h)
    f_2 = _rate_at(rate, v, theta, dc, extra, D, which, x - 2.0 * h)
    return (8.0 * (f1 - f_1) - (f2 - f_2)) / (12.0 * h)


@njit(cache=True, error_model="numpy", _nrt=False)
def _tangents(rate, deriv, uses_rate, mode, n, N, P, z, vlp, prm, dprm, D, dz, g, gw):
    """dS/dt of the P sensitivity directions into dz[N:], given dz[:N] = f(z[:N]) by
    :func:`_rates` (which left the state rates G_i in g and returned D).

    The derivative of :func:`_rates` along direction p: the tangent of every quantity
    (t_x below) from the tangents of the state, S[:, p] = z[N + p N : N + (p + 1) N],
    and of the parameter row, dprm[:, p]. The friction rate D = alpha + beta sum b_i
    G_i(D) is differentiated implicitly: t_D (1 - beta sum b_i dG_i/dD) = t_alpha +
    t_beta sum b_i G_i + beta sum (t_b_i G_i + b_i t_G_i at fixed D).
    gw (5, >= n): the partials of each G_i (d/dv, d/dln theta, d/dDc, d/dextra, d/dD).

    Not inlined (nor is :func:`_partial`): the right-hand side is inlined at every call
    site of the integrators, and this body there would multiply the compile time; a
    call costs little beside the P directions it computes.

    Why it is one long function: it is the compiled derivative of :func:`_rates`, one
    tangent line per line of it, for the three modes; split, the quantities shared by
    the directions (the partials, alpha, beta and their parts) would travel through
    arrays between frames on every right-hand side.
    """
    a = prm[P_A]
    eta = prm[P_ETA]
    k = prm[P_K]
    v = vlp if mode == IMPOSED else math.exp(z[0])
    sbg = 0.0
    bgd = 0.0
    spring = 0.0
    den = 1.0
    mass = 1.0
    x = 0.0
    for i in range(n):
        j = P_STATES + PER_STATE * i
        th = math.exp(z[1 + i])
        dc = prm[j + S_DC]
        ex = prm[j + S_EXTRA]
        gw[0, i] = _partial(rate, deriv, v, th, dc, ex, D, D_V) if mode != IMPOSED else 0.0
        gw[1, i] = th * _partial(rate, deriv, v, th, dc, ex, D, D_THETA)
        gw[2, i] = _partial(rate, deriv, v, th, dc, ex, D, D_DC)
        gw[3, i] = _partial(rate, deriv, v, th, dc, ex, D, D_EXTRA)
        gw[4, i] = _partial(rate, deriv, v, th, dc, ex, D, D_DMU) if uses_rate else 0.0
        sbg += prm[j + S_B] * g[i]
        bgd += prm[j + S_B] * gw[4, i]
    if mode == QUASI_STATIC:
        spring = k * (vlp - v)
        den = a + eta * v
        beta = eta * v / den
    elif mode == INERTIAL:
        mass = prm[P_MASS]
        x = (z[n + 1] - _friction(n, z[0], z, prm) - eta * v) / (mass * v)
        beta = 1.0
    else:
        beta = 1.0
    rho = 1.0 - beta * bgd
    for p in range(P):
        s = N + p * N  # S[:, p] starts here in z and dz
        tu = 0.0 if mode == IMPOSED else z[s]
        tv = v * tu
        ta = dprm[P_A, p]
        teta = dprm[P_ETA, p]
        tk = dprm[P_K, p]
        t_beta = 0.0
        t_spring = 0.0
        t_den = 0.0
        t_x = 0.0
        if mode == QUASI_STATIC:
            t_spring = tk * (vlp - v) - k * tv
            t_den = ta + teta * v + eta * tv
            t_alpha = (ta * spring + a * t_spring - a * spring * t_den / den) / den
            t_beta = (teta * v + eta * tv - beta * t_den) / den
        elif mode == INERTIAL:
            t_fr = dprm[P_MU0, p] + ta * (z[0] - prm[P_LNV0]) + a * (tu - dprm[P_LNV0, p])
            for i in range(n):
                j = P_STATES + PER_STATE * i
                t_fr += dprm[j + S_B, p] * (z[1 + i] + prm[j + S_C])
                t_fr += prm[j + S_B] * (z[s + 1 + i] + dprm[j + S_C, p])
            t_x = (z[s + n + 1] - t_fr - teta * v - eta * tv) / (mass * v)
            t_x -= x * (dprm[P_MASS, p] / mass + tu)
            t_alpha = ta * x + a * t_x
        else:
            t_alpha = 0.0
        # the state rates at fixed D, then D's tangent, then the full ones
        t_sum0 = 0.0
        for i in range(n):
            j = P_STATES + PER_STATE * i
            t_g = gw[0, i] * tv + gw[1, i] * z[s + 1 + i]
            t_g += gw[2, i] * dprm[j + S_DC, p] + gw[3, i] * dprm[j + S_EXTRA, p]
            dz[s + 1 + i] = t_g
            t_sum0 += dprm[j + S_B, p] * g[i] + prm[j + S_B] * t_g
        t_D = (t_alpha + t_beta * sbg + beta * t_sum0) / rho if uses_rate else 0.0
        t_sbg = 0.0
        for i in range(n):
            j = P_STATES + PER_STATE * i
            dz[s + 1 + i] += gw[4, i] * t_D
            t_sbg += dprm[j + S_B, p] * g[i] + prm[j + S_B] * dz[s + 1 + i]
        if mode == QUASI_STATIC:
            dz[s] = (t_spring - t_sbg - dz[0] * t_den) / den
        elif mode == INERTIAL:
            dz[s] = t_x
            dz[s + n + 1] = tk * (vlp - v) - k * tv
        else:
            dz[s] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _rhs(rate, deriv, uses_rate, mode, n, N, P, z, vlp, prm, dprm, dz, g, gw):
    """dz/dt of the state and, when P > 0, of its P sensitivity directions."""
    D = _rates(rate, uses_rate, mode, n, z, vlp, prm, dz, g)
    if P > 0:
        _tangents(rate, deriv, uses_rate, mode, n, N, P, z, vlp, prm, dprm, D, dz, g, gw)


@njit(cache=True, error_model="numpy", inline="always")
def _lu(A, piv, N):
    """In-place LU with partial pivoting; False if singular."""
    for c in range(N):
        p = c
        big = abs(A[c, c])
        for r in range(c + 1, N):
            if abs(A[r, c]) > big:
                big = abs(A[r, c])
                p = r
        piv[c] = p
        if big == 0.0 or not math.isfinite(big):
            return False
        if p != c:
            for j in range(N):
                A[c, j], A[p, j] = A[p, j], A[c, j]
        inv = 1.0 / A[c, c]
        for r in range(c + 1, N):
            A[r, c] *= inv
            f = A[r, c]
            if f != 0.0:
                for j in range(c + 1, N):
                    A[r, j] -= f * A[c, j]
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _solve(LU, piv, b, N):
    for c in range(N):
        p = piv[c]
        if p != c:
            b[c], b[p] = b[p], b[c]
    for r in range(1, N):
        s = b[r]
        for j in range(r):
            s -= LU[r, j] * b[j]
        b[r] = s
    for r in range(N - 1, -1, -1):
        s = b[r]
        for j in range(r + 1, N):
            s -= LU[r, j] * b[j]
        b[r] = s / LU[r, r]


@njit(cache=True, error_model="numpy", inline="always")
def _norm(M, N, n, mode, err, y, ynew, rtol, atol):
    """RMS of err over the error weights (module docstring) of the M components; a
    sensitivity component (index >= N) is weighted as the state component it is of."""
    s = 0.0
    m = 0
    for i in range(M):
        ib = i if i < N else (i - N) % N
        if mode == IMPOSED and ib == 0:
            continue
        sk = rtol if ib <= n else atol + rtol * max(abs(y[i]), abs(ynew[i]))
        e = err[i] / sk
        s += e * e
        m += 1
    return math.sqrt(s / max(m, 1))


@njit(cache=True, error_model="numpy", inline="always")
def _record(mode, n, y, vlp, prm, k, out_mu, out_lnv, out_th, out_f):
    if mode != IMPOSED:
        lnv = y[0]
    elif vlp > 0.0:
        lnv = math.log(vlp)
    else:
        lnv = -math.inf
    mu = _friction(n, lnv, y, prm)
    out_mu[k] = mu
    out_lnv[k] = lnv
    for i in range(n):
        out_th[i, k] = y[1 + i]
    if mode == INERTIAL:
        out_f[k] = y[n + 1]
    elif mode == IMPOSED:
        out_f[k] = math.nan
    else:
        out_f[k] = mu + prm[P_ETA] * math.exp(lnv)


@njit(cache=True, error_model="numpy", inline="always")
def _record_tangents(mode, n, N, P, z, vlp, prm, dprm, k, out_dmu, out_df):
    """d mu/dq and d f/dq (f: the spring force, NaN for an imposed velocity) of the P
    directions at sample k, from the sensitivities in z[N:] (the tangent of
    :func:`_friction` and of f = mu + eta v)."""
    a = prm[P_A]
    if mode != IMPOSED:
        lnv = z[0]
    elif vlp > 0.0:
        lnv = math.log(vlp)
    else:
        lnv = -math.inf
    for p in range(P):
        s = N + p * N
        tu = 0.0 if mode == IMPOSED else z[s]
        t_mu = dprm[P_MU0, p] + a * (tu - dprm[P_LNV0, p])
        if dprm[P_A, p] != 0.0:
            t_mu += dprm[P_A, p] * (lnv - prm[P_LNV0])
        for i in range(n):
            j = P_STATES + PER_STATE * i
            t_mu += dprm[j + S_B, p] * (z[1 + i] + prm[j + S_C])
            t_mu += prm[j + S_B] * (z[s + 1 + i] + dprm[j + S_C, p])
        out_dmu[p, k] = t_mu
        if mode == INERTIAL:
            out_df[p, k] = z[s + n + 1]
        elif mode == IMPOSED:
            out_df[p, k] = math.nan
        else:
            v = math.exp(lnv)
            out_df[p, k] = t_mu + dprm[P_ETA, p] * v + prm[P_ETA] * v * tu


@njit(cache=True, error_model="numpy", inline="always")
def _initial_step(
    rate, deriv, uses_rate, mode, n, N, P, M, y, vlp, prm, dprm, rtol, atol, hmax, f0, y1, f1,
    g, gw,
):  # fmt: skip
    """Starting step (Hairer, Norsett & Wanner, Solving ODEs I, II.4) for order 4."""
    _rhs(rate, deriv, uses_rate, mode, n, N, P, y, vlp, prm, dprm, f0, g, gw)
    d0 = _norm(M, N, n, mode, y, y, y, rtol, atol)
    d1 = _norm(M, N, n, mode, f0, y, y, rtol, atol)
    h0 = 1e-06 if d0 < 1e-05 or d1 < 1e-05 else 0.01 * d0 / d1
    h0 = min(h0, hmax)
    for i in range(M):
        y1[i] = y[i] + h0 * f0[i]
    _rhs(rate, deriv, uses_rate, mode, n, N, P, y1, vlp, prm, dprm, f1, g, gw)
    for i in range(M):
        f1[i] -= f0[i]
    d2 = _norm(M, N, n, mode, f1, y, y, rtol, atol) / h0
    big = max(d1, d2)
    h1 = max(1e-06, h0 * 0.001) if big <= 1e-15 else (0.01 / big) ** 0.2
    return min(100.0 * h0, h1, hmax)


@njit(cache=True, error_model="numpy", inline="always")
def _rodas_step(
    rate, deriv, uses_rate, mode, n, N, P, M, y, v, prm, dprm, hh, jacobian_ok, J, E, piv, fy,
    ytmp, f1, g, gw, K, ynew, rtol, atol,
):  # fmt: skip
    """One RODAS4 attempt of size hh from y: stages in K[0..5], the solution in ynew.

    Returns (error norm, right-hand sides evaluated); the Jacobian (and fy = f(y)) is
    computed unless ``jacobian_ok``. The error is inf for a singular matrix or a
    solution that is not finite.
    """
    evals = 0
    if not jacobian_ok:
        _rhs(rate, deriv, uses_rate, mode, n, N, P, y, v, prm, dprm, fy, g, gw)
        first = 1 if mode == IMPOSED else 0  # ln v is not a variable then
        for j in range(first, M):
            yj = y[j]
            for i in range(M):
                ytmp[i] = y[i]
            d = _FD_STEP_FORWARD * max(1.0, abs(yj))
            ytmp[j] = yj + d
            _rhs(rate, deriv, uses_rate, mode, n, N, P, ytmp, v, prm, dprm, f1, g, gw)
            dd = (yj + d) - yj
            for i in range(M):
                J[i, j] = (f1[i] - fy[i]) / dd
        if first == 1:
            for i in range(M):
                J[i, 0] = 0.0
        evals += 1 + M - first
    fac = 1.0 / (hh * _GAMMA)
    for i in range(M):
        for j in range(M):
            E[i, j] = -J[i, j]
        E[i, i] += fac
    if not _lu(E, piv, M):
        return math.inf, evals
    ih = 1.0 / hh
    for i in range(M):
        K[0, i] = fy[i]
    _solve(E, piv, K[0], M)
    for st in range(1, 6):
        for i in range(M):
            acc = y[i] if st < 5 else ytmp[i]
            if st < 5:
                for j in range(st):
                    acc += _ROS_A[st, j] * K[j, i]
            else:
                acc += K[4, i]  # stage 6 at Y5 + k5 (stiffly accurate)
            ytmp[i] = acc
        _rhs(rate, deriv, uses_rate, mode, n, N, P, ytmp, v, prm, dprm, K[st], g, gw)
        for i in range(M):
            acc = 0.0
            for j in range(st):
                acc += _ROS_C[st, j] * K[j, i]
            K[st, i] += ih * acc
        _solve(E, piv, K[st], M)
    evals += 5
    for i in range(M):
        ynew[i] = ytmp[i] + K[5, i]
        if not math.isfinite(ynew[i]):
            return math.inf, evals
    return _norm(M, N, n, mode, K[5], y, ynew, rtol, atol), evals


@njit(cache=True, error_model="numpy", inline="always")
def _rodas_dense(s, N, y, ynew, K, out):
    """RODAS4's continuous output at fraction s of the step (order 3)."""
    for i in range(N):
        c3 = 0.0
        c4 = 0.0
        for j in range(5):
            c3 += _ROS_D2[j] * K[j, i]
            c4 += _ROS_D3[j] * K[j, i]
        out[i] = y[i] * (1.0 - s) + s * (ynew[i] + (1.0 - s) * (c3 + s * c4))


@njit(cache=True, error_model="numpy", inline="always")
def _dop853_step(
    rate, deriv, uses_rate, mode, n, N, P, M, y, v, prm, dprm, hh, KD, ynew, ytmp, ystiff, g, gw,
    rtol, atol,
):  # fmt: skip
    """One DOP853 attempt of size hh from y, KD[0] = f(y) given (first same as last).

    Stages in KD[0..11], KD[12] = f(ynew), the solution in ynew, the stage-12 point in
    ``ystiff`` (for the stiffness test). Returns the error norm (Hairer's 5th- and
    3rd-order estimates combined, as in scipy's DOP853; inf if not finite).
    """
    for st in range(1, 12):
        for i in range(M):
            acc = 0.0
            for j in range(st):
                acc += _DOP_A[st, j] * KD[j, i]
            ytmp[i] = y[i] + hh * acc
        _rhs(rate, deriv, uses_rate, mode, n, N, P, ytmp, v, prm, dprm, KD[st], g, gw)
    for i in range(M):
        ystiff[i] = ytmp[i]
        acc = 0.0
        for j in range(12):
            acc += _DOP_B[j] * KD[j, i]
        ynew[i] = y[i] + hh * acc
        if not math.isfinite(ynew[i]):
            return math.inf
    _rhs(rate, deriv, uses_rate, mode, n, N, P, ynew, v, prm, dprm, KD[12], g, gw)
    e5 = 0.0
    e3 = 0.0
    m = 0
    for i in range(M):
        ib = i if i < N else (i - N) % N
        if mode == IMPOSED and ib == 0:
            continue
        sk = rtol if ib <= n else atol + rtol * max(abs(y[i]), abs(ynew[i]))
        a5 = 0.0
        a3 = 0.0
        for j in range(13):
            a5 += _DOP_E5[j] * KD[j, i]
            a3 += _DOP_E3[j] * KD[j, i]
        e5 += (a5 / sk) ** 2
        e3 += (a3 / sk) ** 2
        m += 1
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    err = abs(hh) * e5 / math.sqrt(max(m, 1) * (e5 + 0.01 * e3))
    return err if math.isfinite(err) else math.inf


@njit(cache=True, error_model="numpy", inline="always")
def _dop853_dense_setup(
    rate, deriv, uses_rate, mode, n, N, P, M, y, ynew, v, prm, dprm, hh, KD, F, ytmp, g, gw
):  # fmt: skip
    """The three extra stages and the coefficients F (7, N) of DOP853's 7th-order output."""
    for st in range(13, 16):
        for i in range(M):
            acc = 0.0
            for j in range(st):
                acc += _DOP_A[st, j] * KD[j, i]
            ytmp[i] = y[i] + hh * acc
        _rhs(rate, deriv, uses_rate, mode, n, N, P, ytmp, v, prm, dprm, KD[st], g, gw)
    for i in range(M):
        dy = ynew[i] - y[i]
        F[0, i] = dy
        F[1, i] = hh * KD[0, i] - dy
        F[2, i] = 2.0 * dy - hh * (KD[12, i] + KD[0, i])
        for r in range(4):
            acc = 0.0
            for j in range(16):
                acc += _DOP_D[r, j] * KD[j, i]
            F[3 + r, i] = hh * acc


@njit(cache=True, error_model="numpy", inline="always")
def _dop853_dense(x, N, y, F, out):
    for i in range(N):
        acc = 0.0
        for r in range(6, -1, -1):
            acc += F[r, i]
            acc *= x if (6 - r) % 2 == 0 else 1.0 - x
        out[i] = y[i] + acc


@njit(cache=True, error_model="numpy", _nrt=False)
def integrate_one(
    rate,
    deriv,
    uses_rate,
    mode,
    n,
    prm,
    y0,
    edges,
    vlp,
    ts,
    rtol,
    atol,
    max_steps,
    method,
    out_mu,
    out_lnv,
    out_th,
    out_f,
    counters,
    work,
    K,
    KD,
    F,
    J,
    E,
    piv,
    P,
    dprm,
    out_dmu,
    out_df,
    gw,
):
    """Integrate one parameter set over the drive; samples at times ``ts`` (sorted, in
    [edges[0], edges[-1]]). Fills the out_* rows and ``counters``; returns the status.

    ``method``: METHOD_AUTO starts with DOP853 and switches to RODAS4 where the problem
    is stiff (module docstring); METHOD_RODAS4 and METHOD_DOP853 use one method only.

    Compiled without numba's reference counting (``_nrt=False``): every array is
    allocated by the caller (``work`` (8, >= N), ``K`` (6, >= N), ``KD`` (16, >= N),
    ``F`` (7, >= N), ``J``, ``E`` (>= N, >= N), ``piv``). With reference counting, the
    array arguments of the inlined helpers cost atomic increments and decrements on every
    right-hand side (measured: 3x the whole step).

    Sensitivities (``P`` > 0): ``y0`` holds the state and then S(0) = dy(0)/dq for
    each of the P directions (N values each), ``dprm`` (parameters, P) the derivatives
    of the parameter row along them; the augmented system (:func:`_tangents`) is
    integrated with the same steps and error control (the sensitivities weighted as
    the state components they belong to), and ``out_dmu``, ``out_df`` (P, samples)
    receive d mu/dq and d f/dq. ``deriv``: address of the law's partial-derivative
    cfunc, 0 for the fallback (:func:`_partial`). The work arrays are then sized for
    M = N (1 + P) components; ``gw`` (5, >= n).

    Why it is one long function: it is the compiled inner loop (segment by segment, step
    by step, with the switch between the two methods and the dense output), and the
    per-step state stays in registers only while it is in one numba frame; the pieces
    that are separable (the stages, the error norm, the Jacobian) are helpers already.
    """
    N = n + 2 if mode == INERTIAL else n + 1
    M = N * (1 + P)
    y = work[0]
    ynew = work[1]
    ytmp = work[2]
    fy = work[3]
    f1 = work[4]
    g = work[5]
    ystiff = work[6]
    yout = work[7]
    for i in range(M):
        y[i] = y0[i]
    ns = ts.size
    isample = 0
    t = edges[0]
    while isample < ns and ts[isample] <= t:
        _record(mode, n, y, vlp[0], prm, isample, out_mu, out_lnv, out_th, out_f)
        if P > 0:
            _record_tangents(mode, n, N, P, y, vlp[0], prm, dprm, isample, out_dmu, out_df)
        isample += 1
    steps = 0
    rejected = 0
    evals = 0
    n_forced = 0
    run_forced = 0
    switches = 0
    h = 0.0
    status = STATUS_OK
    explicit = method != METHOD_RODAS4
    # DOP853's steps are far more accurate than its error estimate, but its continuous
    # output (order 7) on those long steps was up to 30 rtol off between them: it runs
    # at a tighter tolerance, so that samples anywhere meet rtol (measured)
    rtol_dop = max(rtol * _DOP_TOLERANCE, min(rtol, _DOP_TIGHTEST))
    atol_dop = atol * rtol_dop / rtol
    stiff_count = 0
    calm_count = 0
    nseg = vlp.size
    for seg in range(nseg):
        v = vlp[seg]
        t_end = edges[seg + 1]
        span = t_end - t
        if span <= 0.0:
            continue
        h_guess = _initial_step(
            rate, deriv, uses_rate, mode, n, N, P, M, y, v, prm, dprm, rtol, atol, span, fy,
            ytmp, f1, g, gw,
        )  # fmt: skip
        evals += 2
        h = h_guess if h <= 0.0 else min(h, h_guess * 100.0, span)
        bad = 0
        jacobian_ok = False
        fsal_ok = False  # KD[0] = f(y) for DOP853 (the drive velocity enters f)
        while t < t_end:
            if steps + rejected >= max_steps:
                status = STATUS_MAX_STEPS
                break
            # the resolution of time: a slider arresting under inertia drops ln v by tens
            # within less than it (v -> 0 linearly, ln v follows a log singularity); such a
            # step is taken by RODAS4 and accepted whatever its error (L-stability lands it
            # on the slow manifold) and counted; many in a row mean unbounded growth of v
            hmin = 16.0 * _EPS * max(abs(t), span * 1e-3)
            forced = h <= hmin
            if forced:
                h = hmin
                if explicit and method == METHOD_AUTO:
                    explicit = False
                    switches += 1
                    jacobian_ok = False
                if explicit:
                    status = STATUS_STEP_TOO_SMALL
                    break
                run_forced += 1
                if run_forced > MAX_FORCED:
                    status = STATUS_STEP_TOO_SMALL
                    break
            last = t + h >= t_end - 1e-13 * span
            hh = t_end - t if last else h
            if explicit:
                if not fsal_ok:
                    _rhs(rate, deriv, uses_rate, mode, n, N, P, y, v, prm, dprm, KD[0], g, gw)
                    evals += 1
                    fsal_ok = True
                err = _dop853_step(
                    rate, deriv, uses_rate, mode, n, N, P, M, y, v, prm, dprm, hh, KD, ynew,
                    ytmp, ystiff, g, gw, rtol_dop, atol_dop,
                )  # fmt: skip
                evals += 12
                exponent = -0.125
            else:
                err, e = _rodas_step(
                    rate, deriv, uses_rate, mode, n, N, P, M, y, v, prm, dprm, hh, jacobian_ok,
                    J, E, piv, fy, ytmp, f1, g, gw, K, ynew, rtol, atol,
                )  # fmt: skip
                evals += e
                jacobian_ok = True
                exponent = -0.25
            if not math.isfinite(err):
                bad += 1
                rejected += 1
                if bad > 40:
                    status = STATUS_NOT_FINITE
                    break
                h = hh * 0.25
                continue
            bad = 0
            fac_new = min(_FAC_MAX, max(_FAC_MIN, _SAFETY * err**exponent)) if err > 0 else _FAC_MAX
            if err <= 1.0 or forced:
                if forced:
                    n_forced += 1
                else:
                    run_forced = 0
                t_new = t_end if last else t + hh
                # samples in (t, t_new]: continuous output of the step
                if isample < ns and ts[isample] <= t_new and explicit:
                    _dop853_dense_setup(
                        rate, deriv, uses_rate, mode, n, N, P, M, y, ynew, v, prm, dprm, hh, KD,
                        F, ytmp, g, gw,
                    )  # fmt: skip
                    evals += 3
                while isample < ns and ts[isample] <= t_new:
                    s = min((ts[isample] - t) / hh, 1.0)
                    if explicit:
                        _dop853_dense(s, M, y, F, yout)
                    else:
                        _rodas_dense(s, M, y, ynew, K, yout)
                    _record(mode, n, yout, v, prm, isample, out_mu, out_lnv, out_th, out_f)
                    if P > 0:
                        _record_tangents(
                            mode, n, N, P, yout, v, prm, dprm, isample, out_dmu, out_df
                        )
                    isample += 1
                if explicit:
                    # stiffness test (Hairer's DOP853): h lambda from two stages at t + h
                    num = 0.0
                    den = 0.0
                    for i in range(M):
                        num += (KD[12, i] - KD[11, i]) ** 2
                        den += (ynew[i] - ystiff[i]) ** 2
                    if den > 0.0 and hh * math.sqrt(num / den) > _DOP_STIFF:
                        calm_count = 0
                        stiff_count += 1
                        if stiff_count >= _STIFF_STEPS and method == METHOD_AUTO:
                            explicit = False
                            switches += 1
                            stiff_count = 0
                    else:
                        calm_count += 1
                        if calm_count >= _CALM_STEPS:
                            stiff_count = 0
                    for i in range(M):
                        KD[0, i] = KD[12, i]
                elif method == METHOD_AUTO:
                    # back to DOP853 once its stability would not limit this step size:
                    # h ||J||_inf (a bound of the spectral radius) well inside its region
                    norm_j = 0.0
                    for i in range(M):
                        row = 0.0
                        for j in range(M):
                            row += abs(J[i, j])
                        norm_j = max(norm_j, row)
                    if hh * norm_j < 0.5 * _DOP_STIFF:
                        calm_count += 1
                        if calm_count >= _STIFF_STEPS:
                            explicit = True
                            fsal_ok = False
                            switches += 1
                            calm_count = 0
                    else:
                        calm_count = 0
                for i in range(M):
                    y[i] = ynew[i]
                jacobian_ok = False
                t = t_new
                steps += 1
                # a step shortened to meet the boundary says little about the next one
                h = max(h, hh * fac_new) if last and hh < h else hh * fac_new
            else:
                rejected += 1
                h = hh * min(1.0, fac_new)
        if status != STATUS_OK:
            break
    if status == STATUS_OK:
        # samples at the very end (rounding of the last edge)
        while isample < ns:
            _record(mode, n, y, vlp[nseg - 1], prm, isample, out_mu, out_lnv, out_th, out_f)
            if P > 0:
                _record_tangents(
                    mode, n, N, P, y, vlp[nseg - 1], prm, dprm, isample, out_dmu, out_df
                )
            isample += 1
    else:
        while isample < ns:
            out_mu[isample] = math.nan
            out_lnv[isample] = math.nan
            for i in range(n):
                out_th[i, isample] = math.nan
            out_f[isample] = math.nan
            for p in range(P):
                out_dmu[p, isample] = math.nan
                out_df[p, isample] = math.nan
            isample += 1
    counters[C_STATUS] = status
    counters[C_STEPS] = steps
    counters[C_REJECTED] = rejected
    counters[C_EVALS] = evals
    counters[C_FORCED] = n_forced
    counters[C_SWITCHES] = switches
    return status


@njit(cache=True, error_model="numpy")
def _batch(
    rate, deriv, uses_rate, imposed, n, params, y0, edges, vlp, ts, rtol, atol, max_steps, method,
    out_mu, out_lnv, out_th, out_f, counters, P, dprm, out_dmu, out_df,
):  # fmt: skip
    """The loop over parameter sets of both entry points (work arrays allocated once)."""
    size = (n + 2) * (1 + P)
    work = np.zeros((8, size))
    K = np.zeros((6, size))
    KD = np.zeros((16, size))
    F = np.zeros((7, size))
    J = np.zeros((size, size))
    E = np.zeros((size, size))
    piv = np.zeros(size, np.int64)
    gw = np.zeros((5, max(n, 1)))
    for r in range(params.shape[0]):
        prm = params[r]
        if imposed:
            mode = IMPOSED
        elif prm[P_MASS] > 0.0:
            mode = INERTIAL
        else:
            mode = QUASI_STATIC
        integrate_one(
            rate, deriv, uses_rate, mode, n, prm, y0[r], edges, vlp, ts, rtol, atol, max_steps,
            method, out_mu[r], out_lnv[r], out_th[r], out_f[r], counters[r], work, K, KD, F, J,
            E, piv, P, dprm[min(r, dprm.shape[0] - 1)], out_dmu[min(r, out_dmu.shape[0] - 1)],
            out_df[min(r, out_df.shape[0] - 1)], gw,
        )  # fmt: skip


@njit(
    types.void(
        types.int64,
        types.int64,
        types.boolean,
        types.boolean,
        types.int64,
        types.float64[:, ::1],
        types.float64[:, ::1],
        types.float64[::1],
        types.float64[::1],
        types.float64[::1],
        types.float64,
        types.float64,
        types.int64,
        types.int64,
        types.float64[:, ::1],
        types.float64[:, ::1],
        types.float64[:, :, ::1],
        types.float64[:, ::1],
        types.int64[:, ::1],
        types.float64[:, :, ::1],
        types.float64[:, :, ::1],
        types.float64[:, :, ::1],
    ),
    cache=True,
    error_model="numpy",
)
def integrate_batch_sensitivities(
    rate,
    deriv,
    uses_rate,
    imposed,
    n,
    params,
    y0,
    edges,
    vlp,
    ts,
    rtol,
    atol,
    max_steps,
    method,
    out_mu,
    out_lnv,
    out_th,
    out_f,
    counters,
    dprm,
    out_dmu,
    out_df,
):
    """:func:`integrate_batch` with the forward sensitivities of P directions.

    ``deriv``: address of the law's partial-derivative cfunc (0: the fallback of
    :func:`_partial`); ``y0`` (sets, N (1 + P)): the state and S(0) per direction;
    ``dprm`` (sets, parameters, P): the derivatives of each row along the directions;
    ``out_dmu``, ``out_df`` (sets, P, samples): d mu/dq and d f/dq. Every row must have
    the mode of the first (all with mass or none): N is the same for all.
    """
    _batch(
        rate, deriv, uses_rate, imposed, n, params, y0, edges, vlp, ts, rtol, atol, max_steps,
        method, out_mu, out_lnv, out_th, out_f, counters, dprm.shape[2], dprm, out_dmu, out_df,
    )  # fmt: skip


@njit(
    types.void(
        types.int64,
        types.boolean,
        types.boolean,
        types.int64,
        types.float64[:, ::1],
        types.float64[:, ::1],
        types.float64[::1],
        types.float64[::1],
        types.float64[::1],
        types.float64,
        types.float64,
        types.int64,
        types.int64,
        types.float64[:, ::1],
        types.float64[:, ::1],
        types.float64[:, :, ::1],
        types.float64[:, ::1],
        types.int64[:, ::1],
    ),
    cache=True,
    error_model="numpy",
)
def integrate_batch(
    rate,
    uses_rate,
    imposed,
    n,
    params,
    y0,
    edges,
    vlp,
    ts,
    rtol,
    atol,
    max_steps,
    method,
    out_mu,
    out_lnv,
    out_th,
    out_f,
    counters,
):
    """Integrate every parameter set (row of ``params``) over the same drive and samples.

    ``rate`` is the address of the law's state-rate cfunc (``StateRate.cfunc.address``,
    signature ``calib.laws.rate_state.STATE_RATE_SIGNATURE``): the caller keeps the
    cfunc alive.

    The mode of each row: imposed velocity if ``imposed``, inertial if its mass > 0,
    quasi-static otherwise. Outputs have one row per set (``out_th``: (sets, n, samples),
    ln theta; ``out_lnv``: ln v; ``out_f``: spring force over normal stress).
    """
    # the same compiled loop as the sensitivities' (one specialisation: compiled once),
    # with no direction (P = dprm.shape[2] = 0)
    integrate_batch_sensitivities(
        rate, 0, uses_rate, imposed, n, params, y0, edges, vlp, ts, rtol, atol, max_steps,
        method, out_mu, out_lnv, out_th, out_f, counters, np.zeros((1, 1, 0)),
        np.zeros((1, 0, 1)), np.zeros((1, 0, 1)),
    )  # fmt: skip
