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

The integrator is RODAS4 (Hairer & Wanner, Solving ODEs II, section IV.7; the
coefficients of their code rodas.f): a stiffly accurate, L-stable Rosenbrock method of
order 4 with an embedded order-3 error estimate and a continuous output of order 3.
The Jacobian is by forward differences. Integration runs
segment by segment of the piecewise-constant load-point velocity, with the last step
of each segment ending exactly on its boundary, so that no stage straddles a change
of v_lp; samples inside a step come from the continuous output.

Error control: the log components are controlled in absolute terms (that is, v and
theta relatively) to ``rtol``; f to ``atol + rtol |f|``.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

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
C_STATUS, C_STEPS, C_REJECTED, C_EVALS, C_FORCED = 0, 1, 2, 3, 4
COUNTERS = 5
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
_SAFETY = 0.9
_FAC_MIN = 0.2  # smallest step-size ratio after a step
_FAC_MAX = 6.0
# Jacobian by forward differences (step ~sqrt(eps)): measured, central differences
# (step ~eps^(1/3)) change neither the errors nor the step counts, at twice the cost
CENTRAL_DIFFERENCES = False
_FD_STEP = 6e-6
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
    """dy/dt into ``dy`` (g: work array of n state rates)."""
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
    if not uses_rate:
        sbg = _state_sum(rate, n, v, y, prm, 0.0, g)
    elif beta == 0.0:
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
    if mode == QUASI_STATIC:
        dy[0] = (prm[P_K] * (vlp - v) - sbg) / (a + eta * v)
    elif mode == INERTIAL:
        dy[0] = x
        dy[n + 1] = prm[P_K] * (vlp - v)
    else:
        dy[0] = 0.0
    for i in range(n):
        dy[1 + i] = g[i]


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
def _norm(N, n, mode, err, y, ynew, rtol, atol):
    """RMS of err over the error weights (module docstring)."""
    s = 0.0
    m = 0
    for i in range(N):
        if mode == IMPOSED and i == 0:
            continue
        sk = rtol if i <= n else atol + rtol * max(abs(y[i]), abs(ynew[i]))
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
def _initial_step(rate, uses_rate, mode, n, N, y, vlp, prm, rtol, atol, hmax, f0, y1, f1, g):
    """Starting step (Hairer, Norsett & Wanner, Solving ODEs I, II.4) for order 4."""
    _rates(rate, uses_rate, mode, n, y, vlp, prm, f0, g)
    d0 = _norm(N, n, mode, y, y, y, rtol, atol)
    d1 = _norm(N, n, mode, f0, y, y, rtol, atol)
    h0 = 1e-06 if d0 < 1e-05 or d1 < 1e-05 else 0.01 * d0 / d1
    h0 = min(h0, hmax)
    for i in range(N):
        y1[i] = y[i] + h0 * f0[i]
    _rates(rate, uses_rate, mode, n, y1, vlp, prm, f1, g)
    for i in range(N):
        f1[i] -= f0[i]
    d2 = _norm(N, n, mode, f1, y, y, rtol, atol) / h0
    big = max(d1, d2)
    h1 = max(1e-06, h0 * 0.001) if big <= 1e-15 else (0.01 / big) ** 0.2
    return min(100.0 * h0, h1, hmax)


@njit(cache=True, error_model="numpy", _nrt=False)
def integrate_one(
    rate,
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
    out_mu,
    out_lnv,
    out_th,
    out_f,
    counters,
    work,
    J,
    E,
    piv,
):
    """Integrate one parameter set over the drive; samples at times ``ts`` (sorted, in
    [edges[0], edges[-1]]). Fills the out_* rows and ``counters``; returns the status.

    Compiled without numba's reference counting (``_nrt=False``): every array is
    allocated by the caller (``work`` (14, >= N), ``J``, ``E`` (>= N, >= N), ``piv``).
    With reference counting, the array arguments of the inlined helpers cost atomic
    increments and decrements on every right-hand side (measured: 3x the whole step).
    """
    N = n + 2 if mode == INERTIAL else n + 1
    y = work[0]
    ynew = work[1]
    ytmp = work[2]
    fy = work[3]
    f1 = work[4]
    f2 = work[5]
    g = work[6]
    k1 = work[7]
    k2 = work[8]
    k3 = work[9]
    k4 = work[10]
    k5 = work[11]
    k6 = work[12]
    for i in range(N):
        y[i] = y0[i]
    ns = ts.size
    isample = 0
    t = edges[0]
    while isample < ns and ts[isample] <= t:
        _record(mode, n, y, vlp[0], prm, isample, out_mu, out_lnv, out_th, out_f)
        isample += 1
    steps = 0
    rejected = 0
    evals = 0
    n_forced = 0
    run_forced = 0
    h = 0.0
    status = STATUS_OK
    nseg = vlp.size
    for seg in range(nseg):
        v = vlp[seg]
        t_end = edges[seg + 1]
        span = t_end - t
        if span <= 0.0:
            continue
        h_guess = _initial_step(
            rate, uses_rate, mode, n, N, y, v, prm, rtol, atol, span, fy, ytmp, f1, g
        )
        evals += 2
        h = h_guess if h <= 0.0 else min(h, h_guess * 100.0, span)
        bad = 0
        jacobian_ok = False
        while t < t_end:
            if steps + rejected >= max_steps:
                status = STATUS_MAX_STEPS
                break
            # the resolution of time: a slider arresting under inertia drops ln v by tens
            # within less than it (v -> 0 linearly, ln v follows a log singularity); such a
            # step is taken and accepted whatever its error (L-stability lands it on the
            # slow manifold) and counted; many in a row mean unbounded growth of v
            hmin = 16.0 * _EPS * max(abs(t), span * 1e-3)
            forced = h <= hmin
            if forced:
                h = hmin
                run_forced += 1
                if run_forced > MAX_FORCED:
                    status = STATUS_STEP_TOO_SMALL
                    break
            last = t + h >= t_end - 1e-13 * span
            hh = t_end - t if last else h
            if not jacobian_ok:
                # Jacobian at y (kept through rejected steps), by differences
                _rates(rate, uses_rate, mode, n, y, v, prm, fy, g)
                first = 1 if mode == IMPOSED else 0  # ln v is not a variable then
                for j in range(first, N):
                    yj = y[j]
                    for i in range(N):
                        ytmp[i] = y[i]
                    if CENTRAL_DIFFERENCES:
                        d = _FD_STEP * max(1.0, abs(yj))
                        ytmp[j] = yj + d
                        _rates(rate, uses_rate, mode, n, ytmp, v, prm, f1, g)
                        ytmp[j] = yj - d
                        _rates(rate, uses_rate, mode, n, ytmp, v, prm, f2, g)
                        dd = (yj + d) - (yj - d)
                        evals += 2
                    else:
                        d = _FD_STEP_FORWARD * max(1.0, abs(yj))
                        ytmp[j] = yj + d
                        _rates(rate, uses_rate, mode, n, ytmp, v, prm, f1, g)
                        for i in range(N):
                            f2[i] = fy[i]
                        dd = (yj + d) - yj
                        evals += 1
                    for i in range(N):
                        J[i, j] = (f1[i] - f2[i]) / dd
                if first == 1:
                    for i in range(N):
                        J[i, 0] = 0.0
                evals += 1
                jacobian_ok = True
            fac = 1.0 / (hh * _GAMMA)
            for i in range(N):
                for j in range(N):
                    E[i, j] = -J[i, j]
                E[i, i] += fac
            ok = _lu(E, piv, N)
            if ok:
                ih = 1.0 / hh
                for i in range(N):
                    k1[i] = fy[i]
                _solve(E, piv, k1, N)
                for i in range(N):
                    ytmp[i] = y[i] + _A21 * k1[i]
                _rates(rate, uses_rate, mode, n, ytmp, v, prm, k2, g)
                for i in range(N):
                    k2[i] += ih * _C21 * k1[i]
                _solve(E, piv, k2, N)
                for i in range(N):
                    ytmp[i] = y[i] + _A31 * k1[i] + _A32 * k2[i]
                _rates(rate, uses_rate, mode, n, ytmp, v, prm, k3, g)
                for i in range(N):
                    k3[i] += ih * (_C31 * k1[i] + _C32 * k2[i])
                _solve(E, piv, k3, N)
                for i in range(N):
                    ytmp[i] = y[i] + _A41 * k1[i] + _A42 * k2[i] + _A43 * k3[i]
                _rates(rate, uses_rate, mode, n, ytmp, v, prm, k4, g)
                for i in range(N):
                    k4[i] += ih * (_C41 * k1[i] + _C42 * k2[i] + _C43 * k3[i])
                _solve(E, piv, k4, N)
                for i in range(N):
                    ytmp[i] = y[i] + _A51 * k1[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i]
                _rates(rate, uses_rate, mode, n, ytmp, v, prm, k5, g)
                for i in range(N):
                    k5[i] += ih * (_C51 * k1[i] + _C52 * k2[i] + _C53 * k3[i] + _C54 * k4[i])
                _solve(E, piv, k5, N)
                for i in range(N):
                    ytmp[i] += k5[i]
                _rates(rate, uses_rate, mode, n, ytmp, v, prm, k6, g)
                for i in range(N):
                    k6[i] += ih * (
                        _C61 * k1[i] + _C62 * k2[i] + _C63 * k3[i] + _C64 * k4[i] + _C65 * k5[i]
                    )
                _solve(E, piv, k6, N)
                evals += 5
                finite = True
                for i in range(N):
                    ynew[i] = ytmp[i] + k6[i]
                    if not math.isfinite(ynew[i]):
                        finite = False
                err = _norm(N, n, mode, k6, y, ynew, rtol, atol) if finite else math.inf
            else:
                err = math.inf
            if not math.isfinite(err):
                bad += 1
                rejected += 1
                if bad > 40:
                    status = STATUS_NOT_FINITE
                    break
                h = hh * 0.25
                continue
            bad = 0
            fac_new = min(_FAC_MAX, max(_FAC_MIN, _SAFETY * err**-0.25)) if err > 0 else _FAC_MAX
            if err <= 1.0 or forced:
                if forced:
                    n_forced += 1
                else:
                    run_forced = 0
                t_new = t_end if last else t + hh
                # samples in (t, t_new]: continuous output of the step
                while isample < ns and ts[isample] <= t_new:
                    s = (ts[isample] - t) / hh
                    if s > 1.0:
                        s = 1.0
                    for i in range(N):
                        c3 = (
                            _D21 * k1[i] + _D22 * k2[i] + _D23 * k3[i] + _D24 * k4[i] + _D25 * k5[i]
                        )
                        c4 = (
                            _D31 * k1[i] + _D32 * k2[i] + _D33 * k3[i] + _D34 * k4[i] + _D35 * k5[i]
                        )
                        ytmp[i] = y[i] * (1.0 - s) + s * (ynew[i] + (1.0 - s) * (c3 + s * c4))
                    _record(mode, n, ytmp, v, prm, isample, out_mu, out_lnv, out_th, out_f)
                    isample += 1
                for i in range(N):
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
            isample += 1
    else:
        while isample < ns:
            out_mu[isample] = math.nan
            out_lnv[isample] = math.nan
            for i in range(n):
                out_th[i, isample] = math.nan
            out_f[isample] = math.nan
            isample += 1
    counters[C_STATUS] = status
    counters[C_STEPS] = steps
    counters[C_REJECTED] = rejected
    counters[C_EVALS] = evals
    counters[C_FORCED] = n_forced
    return status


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
    size = n + 2
    work = np.zeros((14, size))
    J = np.zeros((size, size))
    E = np.zeros((size, size))
    piv = np.zeros(size, np.int64)
    for r in range(params.shape[0]):
        prm = params[r]
        if imposed:
            mode = IMPOSED
        elif prm[P_MASS] > 0.0:
            mode = INERTIAL
        else:
            mode = QUASI_STATIC
        integrate_one(
            rate,
            uses_rate,
            mode,
            n,
            prm,
            y0[r],
            edges,
            vlp,
            ts,
            rtol,
            atol,
            max_steps,
            out_mu[r],
            out_lnv[r],
            out_th[r],
            out_f[r],
            counters[r],
            work,
            J,
            E,
            piv,
        )
