"""Forward model of the dry rate-and-state laws: a spring-slider under a load-point drive.

* :func:`simulate` -- one parameter set: friction, slip velocity, states, load-point and
  slider displacement at requested times (:class:`RateStateTrajectory`).
* :class:`ForwardModel` -- many parameter sets over one drive and one set of sample
  times, in one compiled loop (what a likelihood calls): :meth:`ForwardModel.run`.
* :func:`drive_from_displacement` -- a load-point schedule given as a displacement table.

The drive is a :class:`calib.simulation.protocols.DriveHistory` (piecewise-constant
load-point velocity; ``calib.synth.parse_drive`` reads the command-line forms). The run
starts in steady sliding at ``v_init`` (default: the law's v0), theta_i = theta_ss(v_init),
spring force = mu_ss + eta v_init, as rsfmodel and PyRSF start; the drive takes over at
t = 0. Everything is SI: t in s, v in m/s, theta in s, displacements in m, k in 1/m.

The equations and the integrator are in :mod:`calib.simulation.rsf_kernel`: one
compiled kernel for every law of :mod:`calib.laws.rate_state`, which receives the law's
state rate as a compiled function.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from calib.errors import CalibError, InputError
from calib.laws import RateStateLaw, get_law
from calib.laws.base import ParameterSet
from calib.simulation import rsf_kernel as _k
from calib.simulation.protocols import DriveHistory

#: default tolerances: v and theta to a relative 1e-9, which keeps mu to ~1e-11
#: (errors in ln v and ln theta are multiplied by a and b)
DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12
DEFAULT_MAX_STEPS = 2_000_000


class SimulationFailed(CalibError):
    """The integration could not reach the end of the drive (the message says why)."""


@dataclass(frozen=True)
class RateStateTrajectory:
    """A simulated friction record (SI units).

    Attributes
    ----------
    t : (n,) s
    mu : (n,) friction coefficient of the interface
    v : (n,) slider (slip) velocity, m/s
    theta : (states, n) state variables, s
    load_point : (n,) load-point displacement from t = 0, m
    load_point_velocity : (n,) m/s (at a change of drive velocity, the new one)
    slip : (n,) slider displacement from t = 0, m
    spring : (n,) spring force over normal stress, mu + eta v + mass dv/dt (NaN for an
        imposed slip velocity, where no spring acts)
    law : key of the law; values : its parameters; v_init : m/s
    steps, rejected, evaluations : integrator counts (accepted, rejected steps, right-
        hand-side evaluations)
    forced_steps : steps taken at the resolution of time and accepted whatever their
        error (the arrest of a slider with mass; see :mod:`calib.simulation.rsf_kernel`)
    method_switches : changes between DOP853 and RODAS4
    """

    t: np.ndarray
    mu: np.ndarray
    v: np.ndarray
    theta: np.ndarray
    load_point: np.ndarray
    load_point_velocity: np.ndarray
    slip: np.ndarray
    spring: np.ndarray
    law: str
    values: ParameterSet
    v_init: float
    steps: int = 0
    rejected: int = 0
    evaluations: int = 0
    forced_steps: int = 0
    method_switches: int = 0

    @property
    def states(self) -> int:
        return int(self.theta.shape[0])

    def as_dict(self) -> dict:
        """``{"t", "mu", "v", "theta" (list of lists), "load_point"}`` in SI (for JSON)."""
        return {
            "t": self.t.tolist(),
            "mu": self.mu.tolist(),
            "v": self.v.tolist(),
            "theta": self.theta.tolist(),
            "load_point": self.load_point.tolist(),
        }


@dataclass(frozen=True)
class BatchRun:
    """Outputs of :meth:`ForwardModel.run` for n_sets parameter sets and n samples.

    mu, v, spring : (n_sets, n); theta : (n_sets, states, n) (v and theta computed
    from their logarithms when first asked for: a fit that reads only the spring
    force skips the exponentials); status : (n_sets,) int
    (0: ok; see :data:`calib.simulation.rsf_kernel.STATUS_TEXT`; -4: parameters outside
    the law's allowed region, not run); steps, rejected, evaluations : integrator
    counts per set, forced : steps accepted at the resolution of time, switches :
    changes of method (DOP853 <-> RODAS4); spring_start : (n_sets,) spring force over
    normal stress in the steady sliding before t = 0. Rows that failed are NaN.
    """

    mu: np.ndarray
    log_v: np.ndarray
    log_theta: np.ndarray
    spring: np.ndarray
    status: np.ndarray
    steps: np.ndarray
    rejected: np.ndarray
    evaluations: np.ndarray
    forced: np.ndarray
    switches: np.ndarray
    spring_start: np.ndarray

    @functools.cached_property
    def v(self) -> np.ndarray:
        with np.errstate(over="ignore"):
            return np.exp(self.log_v)

    @functools.cached_property
    def theta(self) -> np.ndarray:
        with np.errstate(over="ignore"):
            return np.exp(self.log_theta)

    @property
    def ok(self) -> np.ndarray:
        return self.status == _k.STATUS_OK


STATUS_INVALID = -4


@dataclass(frozen=True)
class SensitivityRun:
    """Outputs of :meth:`ForwardModel.run_sensitivities`: the run itself and the exact
    derivatives of mu and of the spring force at the samples with respect to the
    parameters ``names`` (SI: per unit of each parameter), shape (n_sets, P, n).

    For an imposed slip velocity the spring is NaN and so is its derivative."""

    run: BatchRun
    names: tuple[str, ...]
    d_mu: np.ndarray
    d_spring: np.ndarray


def drive_from_displacement(t, displacement) -> DriveHistory:
    """A load-point drive from a table of load-point displacement (m) at times t (s).

    The load point moves at constant velocity between rows (linear interpolation of the
    displacement), so the drive is piecewise constant with one segment per row interval
    (consecutive equal velocities merged). ``t`` must start at 0 and increase; the
    displacement must not decrease (the drive velocity is >= 0).
    """
    t = np.asarray(t, float)
    x = np.asarray(displacement, float)
    problems = []
    if t.ndim != 1 or t.shape != x.shape or t.size < 2:
        problems.append(
            f"t and displacement must be 1-d arrays of the same length >= 2, got shapes "
            f"{t.shape} and {x.shape}"
        )
    elif not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        problems.append("t and displacement must be finite")
    elif t[0] != 0 or not np.all(np.diff(t) > 0):
        problems.append("t must start at 0 and increase")
    elif np.any(np.diff(x) < 0):
        problems.append("the load-point displacement must not decrease (drive velocity >= 0)")
    if problems:
        raise InputError("drive_from_displacement: " + "; ".join(problems))
    dt = np.diff(t)
    vel = np.diff(x) / dt
    durations, velocities = [], []
    for d, v in zip(dt.tolist(), vel.tolist(), strict=True):
        if velocities and v == velocities[-1]:
            durations[-1] += d
        else:
            durations.append(d)
            velocities.append(v)
    return DriveHistory(tuple(durations), tuple(velocities))


def as_rate_state_law(law) -> RateStateLaw:
    """The law named or given, refused unless it is a dry rate-and-state law."""
    law = get_law(law)
    if not isinstance(law, RateStateLaw):
        raise InputError(
            f"law {law.key} is not a dry rate-and-state law (family {law.family!r}); "
            "use calib.simulation.protocols.simulate for it"
        )
    return law


def _drive_arrays(drive: DriveHistory) -> tuple[np.ndarray, np.ndarray]:
    edges = np.concatenate(([0.0], np.cumsum(np.asarray(drive.durations, float))))
    return edges, np.asarray(drive.velocities, float)


def _sample_times(t, drive: DriveHistory) -> np.ndarray:
    total = drive.total_time
    if t is None:
        return np.linspace(0.0, total, 1001)
    ts = np.atleast_1d(np.asarray(t, float))
    problems = []
    if ts.ndim != 1 or ts.size == 0:
        problems.append(f"sample times must be a non-empty 1-d array, got shape {ts.shape}")
    elif not np.all(np.isfinite(ts)):
        problems.append("sample times must be finite")
    else:
        if np.any(np.diff(ts) < 0):
            problems.append("sample times must be sorted")
        if ts[0] < 0:
            problems.append(f"sample times must be >= 0, got {ts[0]:g} s")
        if ts[-1] > total * (1 + 1e-12):
            problems.append(
                f"sample time {ts[-1]:g} s lies after the end of the drive ({total:g} s)"
            )
    if problems:
        raise InputError("; ".join(problems))
    return np.ascontiguousarray(np.minimum(ts, total))


def load_point_displacement(drive: DriveHistory, t) -> np.ndarray:
    """Load-point displacement (m) at times t (s): the exact integral of the drive."""
    edges, vel = _drive_arrays(drive)
    x_edges = np.concatenate(([0.0], np.cumsum(vel * np.diff(edges))))
    return np.interp(np.asarray(t, float), edges, x_edges)


def load_point_velocity(drive: DriveHistory, t) -> np.ndarray:
    """Drive velocity (m/s) at times t (s); at a change of velocity, the new one."""
    edges, vel = _drive_arrays(drive)
    i = np.searchsorted(edges, np.asarray(t, float), side="right") - 1
    return vel[np.clip(i, 0, vel.size - 1)]


class ForwardModel:
    """The compiled forward model of one law over one drive and one set of sample times.

    Build it once, then call :meth:`run` with parameter values (arrays of n_sets values
    by name, SI): every set is integrated in one compiled loop. This is what a
    likelihood calls (issue 12): its cost per set is what :func:`simulate` costs without
    the Python around it.

    Parameters
    ----------
    law : str or RateStateLaw
    drive : DriveHistory
        Load-point velocity, piecewise constant.
    t : array (s), optional
        Sample times in [0, drive.total_time] (default: 1001 points).
    rtol, atol : float
        Tolerances (:mod:`calib.simulation.rsf_kernel`).
    imposed_velocity : bool
        The slider moves at the drive velocity itself (an infinitely stiff machine):
        only the states evolve. At v = 0 the friction is -inf (ln 0).
    method : {'auto', 'rodas4', 'dop853'}
        'auto' (default): DOP853 where the problem is not stiff, RODAS4 where it is,
        switching on Hairer's stiffness test (:mod:`calib.simulation.rsf_kernel`).
    """

    def __init__(
        self,
        law,
        drive: DriveHistory,
        t=None,
        *,
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        max_steps: int = DEFAULT_MAX_STEPS,
        imposed_velocity: bool = False,
        method: str = "auto",
    ):
        self.law = as_rate_state_law(law)
        if not isinstance(drive, DriveHistory):
            raise InputError(f"drive must be a DriveHistory, got {type(drive).__name__}")
        problems = []
        for name, value in (("rtol", rtol), ("atol", atol)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                problems.append(f"{name} must be a positive number, got {value!r}")
        if not (isinstance(max_steps, int) and max_steps > 0):
            problems.append(f"max_steps must be a positive integer, got {max_steps!r}")
        if method not in _k.METHODS:
            problems.append(f"method must be one of {', '.join(_k.METHODS)}, got {method!r}")
        if problems:
            raise InputError("; ".join(problems))
        self.drive = drive
        self.t = _sample_times(t, drive)
        self.edges, self.velocities = _drive_arrays(drive)
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.max_steps = int(max_steps)
        self.imposed_velocity = bool(imposed_velocity)
        self.method = _k.METHODS.get(method, _k.METHOD_AUTO)
        self._defaults = self.law.defaults()
        self._names = [s.name for s in self.law.specs]
        self._low = np.array([[s.bounds[0]] for s in self.law.specs])
        self._high = np.array([[s.bounds[1]] for s in self.law.specs])
        self._names_no_k = [name != "k" for name in self._names]
        states = range(self.law.states)
        self._b_rows = [self._names.index(self.law.state_name("b", i)) for i in states]
        self._dc_rows = [self._names.index(self.law.state_name("Dc", i)) for i in states]
        # the family's own state_extra (0) and theta_ss (s Dc/v) are computed in one go
        self._own_extra = type(self.law).state_extra is not RateStateLaw.state_extra
        self._own_steady_state = (
            type(self.law).steady_state_theta is not RateStateLaw.steady_state_theta
        )
        self._combination = (
            type(self.law).invalid_combination is not RateStateLaw.invalid_combination
        )
        self.load_point = load_point_displacement(drive, self.t)
        self.load_point_velocity = load_point_velocity(drive, self.t)
        # the cfunc object stays referenced by the law; the kernel gets its address
        self._rate = self.law.state_rate.cfunc.address
        self._partials = None  # the partials' cfunc address, looked up on first use

    def _pack(self, values: Mapping[str, object], v_init, n_sets: int):
        """Kernel parameters, initial states, invalid rows, the steady spring force and
        the values by name as (n_sets,) arrays."""
        law = self.law
        d = {**self._defaults, **values}
        if self.imposed_velocity:
            d["k"] = math.inf
        missing = [name for name in self._names if name not in d]
        if missing:
            raise InputError(f"law {law.key} needs values for: {', '.join(missing)}")
        # one (names, sets) block: bounds are checked in one comparison
        block = np.empty((len(self._names), n_sets))
        for row, name in enumerate(self._names):
            block[row] = d[name]
        arr = dict(zip(self._names, block, strict=True))
        v_init = (
            arr["v0"] if v_init is None else np.broadcast_to(np.asarray(v_init, float), (n_sets,))
        )
        n = law.states
        params = np.empty((n_sets, _k.P_STATES + _k.PER_STATE * n))
        per_state = params[:, _k.P_STATES :].reshape(n_sets, n, _k.PER_STATE)
        y0 = np.zeros((n_sets, n + 2))
        with np.errstate(divide="ignore", invalid="ignore"):
            lnv0 = np.log(arr["v0"])
            lnvi = np.log(v_init)
            params[:, _k.P_MU0] = arr["mu0"]
            params[:, _k.P_A] = arr["a"]
            params[:, _k.P_LNV0] = lnv0
            params[:, _k.P_K] = arr["k"]
            params[:, _k.P_ETA] = arr["eta"]
            params[:, _k.P_MASS] = 0.0 if self.imposed_velocity else arr["mass"]
            y0[:, 0] = lnvi
            b = block[self._b_rows]  # (states, sets)
            dc = block[self._dc_rows]
            c = lnv0 - np.log(law.theta_scale * dc)
            per_state[:, :, _k.S_B] = b.T
            per_state[:, :, _k.S_DC] = dc.T
            per_state[:, :, _k.S_C] = c.T
            if self._own_extra:
                per_state[:, :, _k.S_EXTRA] = np.array(
                    [np.broadcast_to(law.state_extra(arr, i), (n_sets,)) for i in range(n)]
                ).T
            else:
                per_state[:, :, _k.S_EXTRA] = 0.0
            if self._own_steady_state:
                lnth = np.log(np.array([law.steady_state_theta(arr, v_init, i) for i in range(n)]))
            else:
                lnth = np.log(law.theta_scale * dc) - lnvi
            y0[:, 1 : n + 1] = lnth.T
            # mu_ss at v_init as the kernel computes mu (the same terms)
            mu = arr["mu0"] + arr["a"] * (lnvi - lnv0) + np.sum(b * (lnth + c), axis=0)
            spring = mu + arr["eta"] * v_init
            y0[:, n + 1] = spring
        inside = (block >= self._low) & (block <= self._high)
        if self.imposed_velocity:
            inside = inside[self._names_no_k]  # k is infinite, on purpose
        bad = ~np.all(inside, axis=0)
        if self._combination:
            extra = law.invalid_combination(arr)
            if extra is not None:
                bad = bad | np.asarray(extra, bool)
        bad = bad | ~(np.isfinite(v_init) & (v_init > 0)) | ~np.all(np.isfinite(y0), axis=1)
        return params, y0, bad, spring, arr

    def _integrate(self, params, y0, mu, lnv, lnth, spring, counters) -> None:
        _k.integrate_batch(
            self._rate,
            self.law.uses_friction_rate,
            self.imposed_velocity,
            self.law.states,
            np.ascontiguousarray(params),
            np.ascontiguousarray(y0),
            self.edges,
            self.velocities,
            self.t,
            self.rtol,
            self.atol,
            self.max_steps,
            self.method,
            mu,
            lnv,
            lnth,
            spring,
            counters,
        )

    def _directions(self, arr, params, y0, v_init, wrt, n_sets: int):
        """The derivatives of the kernel's parameter rows (n_sets, parameters, P) and of
        the initial state (n_sets, n + 2, P) along each parameter of ``wrt``, and the
        scale of each direction: a positive log-scale parameter p is followed along
        ln p (p d/dp: the sensitivities stay of order one, which the error control of
        the kernel weighs like the state), any other along itself."""
        law, n = self.law, self.law.states
        P = len(wrt)
        dprm = np.zeros((n_sets, params.shape[1], P))
        s0 = np.zeros((n_sets, n + 2, P))
        scale = np.ones((n_sets, P))
        specs = {s.name: s for s in law.specs}
        b_names = [law.state_name("b", i) for i in range(n)]
        dc_names = [law.state_name("Dc", i) for i in range(n)]
        col = _k.P_STATES + _k.PER_STATE * np.arange(n)
        for p, name in enumerate(wrt):
            spec = specs.get(name)
            if spec is None or name in ("v0", "mass"):
                raise InputError(f"law {law.key}: no sensitivity with respect to {name!r}")
            x = np.asarray(arr[name], float)
            if spec.scale == "log":
                scale[:, p] = np.where(x > 0, x, 1.0)
            own = {"mu0": _k.P_MU0, "a": _k.P_A, "k": _k.P_K, "eta": _k.P_ETA}
            if name in own:
                dprm[:, own[name], p] = 1.0
            if name in b_names:
                dprm[:, col[b_names.index(name)] + _k.S_B, p] = 1.0
            if name in dc_names:
                i = dc_names.index(name)
                dprm[:, col[i] + _k.S_DC, p] = 1.0
                dprm[:, col[i] + _k.S_C, p] = -1.0 / x
                s0[:, 1 + i, p] = 1.0 / x  # ln theta_ss = ln(s Dc) - ln v_init
            for i in range(n):
                if self._own_extra:
                    dprm[:, col[i] + _k.S_EXTRA, p] = law.state_extra_derivative(arr, i, name)
                if self._own_steady_state:
                    h = 1e-6 * np.maximum(np.abs(x), 1e-12)
                    up = law.steady_state_theta({**arr, name: x + h}, v_init, i)
                    down = law.steady_state_theta({**arr, name: x - h}, v_init, i)
                    s0[:, 1 + i, p] = (np.log(up) - np.log(down)) / (2 * h)
        # the spring force before t = 0, f = mu_ss(v_init) + eta v_init, as _pack makes it
        per = params[:, _k.P_STATES :].reshape(n_sets, n, _k.PER_STATE)
        lnth = y0[:, 1 : n + 1]
        with np.errstate(invalid="ignore"):
            s0[:, n + 1] = (
                dprm[:, _k.P_MU0]
                + dprm[:, _k.P_A] * (y0[:, :1] - params[:, _k.P_LNV0, None])
                - params[:, _k.P_A, None] * dprm[:, _k.P_LNV0]
                + np.einsum("si,sip->sp", lnth + per[:, :, _k.S_C], dprm[:, col + _k.S_B])
                + np.einsum(
                    "si,sip->sp", per[:, :, _k.S_B], s0[:, 1 : n + 1] + dprm[:, col + _k.S_C]
                )
                + dprm[:, _k.P_ETA] * np.asarray(v_init, float).reshape(-1, 1)
            )
        return dprm * scale[:, None, :], s0 * scale[:, None, :], scale

    def run_sensitivities(self, values: Mapping[str, object], wrt, v_init=None) -> SensitivityRun:
        """:meth:`run` with the forward sensitivities: d mu/dp and d f/dp (f the spring
        force) at the samples for every parameter p of ``wrt`` (law parameters: mu0, a,
        b_i, Dc_i, k, eta, a law's own such as Nagata's c), integrated next to the state
        by the compiled kernel (:func:`calib.simulation.rsf_kernel._tangents`), with the
        law's own partial derivatives of its state rate or the kernel's fallback."""
        wrt = tuple(wrt)
        sizes = {np.size(v) for v in values.values()} | (
            set() if v_init is None else {np.size(v_init)}
        )
        sizes.discard(1)
        if len(sizes) > 1:
            raise InputError(f"parameter arrays must have one common length, got {sorted(sizes)}")
        n_sets = sizes.pop() if sizes else 1
        params, y0, bad, spring_start, arr = self._pack(values, v_init, n_sets)
        vi = arr["v0"] if v_init is None else np.broadcast_to(np.asarray(v_init, float), (n_sets,))
        dprm, s0, scale = self._directions(arr, params, y0, vi, wrt, n_sets)
        if self._partials is None:
            self._partials = self.law.state_rate.partials_address
        n, ns, P = self.law.states, self.t.size, len(wrt)
        mu = np.full((n_sets, ns), np.nan)
        lnv = np.full((n_sets, ns), np.nan)
        lnth = np.full((n_sets, n, ns), np.nan)
        spring = np.full((n_sets, ns), np.nan)
        d_mu = np.full((n_sets, P, ns), np.nan)
        d_f = np.full((n_sets, P, ns), np.nan)
        counters = np.zeros((n_sets, _k.COUNTERS), np.int64)
        counters[bad, _k.C_STATUS] = STATUS_INVALID
        inertial = ~self.imposed_velocity & (params[:, _k.P_MASS] > 0)
        for group in (~bad & ~inertial, ~bad & inertial):
            rows = np.nonzero(group)[0]
            if not rows.size:
                continue
            N = n + 2 if inertial[rows[0]] else n + 1
            z0 = np.concatenate(
                [y0[rows, :N], s0[rows, :N].transpose(0, 2, 1).reshape(rows.size, -1)], axis=1
            )
            outs = [x[rows] for x in (mu, lnv, lnth, spring, counters, d_mu, d_f)]
            _k.integrate_batch_sensitivities(
                self._rate,
                self._partials,
                self.law.uses_friction_rate,
                self.imposed_velocity,
                n,
                np.ascontiguousarray(params[rows]),
                np.ascontiguousarray(z0),
                self.edges,
                self.velocities,
                self.t,
                self.rtol,
                self.atol,
                self.max_steps,
                self.method,
                *outs[:5],
                np.ascontiguousarray(dprm[rows]),
                *outs[5:],
            )
            for x, o in zip((mu, lnv, lnth, spring, counters, d_mu, d_f), outs, strict=True):
                x[rows] = o
        run = BatchRun(
            mu=mu,
            log_v=lnv,
            log_theta=lnth,
            spring=spring,
            status=counters[:, _k.C_STATUS].copy(),
            steps=counters[:, _k.C_STEPS].copy(),
            rejected=counters[:, _k.C_REJECTED].copy(),
            evaluations=counters[:, _k.C_EVALS].copy(),
            forced=counters[:, _k.C_FORCED].copy(),
            switches=counters[:, _k.C_SWITCHES].copy(),
            spring_start=spring_start,
        )
        per_unit = 1.0 / scale[:, :, None]
        return SensitivityRun(run, wrt, d_mu * per_unit, d_f * per_unit)

    def run(self, values: Mapping[str, object], v_init=None) -> BatchRun:
        """Integrate every parameter set; ``values`` maps names to arrays (n_sets,) or
        scalars (SI), missing header parameters take their defaults; ``v_init`` (m/s,
        scalar or (n_sets,)) defaults to each set's v0."""
        sizes = {np.size(v) for v in values.values()} | (
            set() if v_init is None else {np.size(v_init)}
        )
        sizes.discard(1)
        if len(sizes) > 1:
            raise InputError(f"parameter arrays must have one common length, got {sorted(sizes)}")
        n_sets = sizes.pop() if sizes else 1
        params, y0, bad, spring_start, arr = self._pack(values, v_init, n_sets)
        law = self.law
        n, ns = law.states, self.t.size
        good = np.nonzero(~bad)[0]
        mu = np.empty((n_sets, ns))
        lnv = np.empty((n_sets, ns))
        lnth = np.empty((n_sets, n, ns))
        spring = np.empty((n_sets, ns))
        counters = np.zeros((n_sets, _k.COUNTERS), np.int64)
        if good.size == n_sets:
            # every set is valid: the kernel writes the outputs in place
            self._integrate(params, y0, mu, lnv, lnth, spring, counters)
        else:
            for out in (mu, lnv, lnth, spring):
                out.fill(np.nan)
            counters[bad, _k.C_STATUS] = STATUS_INVALID
            if good.size:
                o_mu, o_lnv, o_th, o_f = mu[good], lnv[good], lnth[good], spring[good]
                o_c = counters[good]
                self._integrate(params[good], y0[good], o_mu, o_lnv, o_th, o_f, o_c)
                mu[good], lnv[good], lnth[good], spring[good] = o_mu, o_lnv, o_th, o_f
                counters[good] = o_c
        if self.imposed_velocity and good.size:
            # the slider velocity is the drive's, the new one at a change of velocity
            # (the kernel records a boundary sample with the segment that ends there)
            vlp = np.broadcast_to(self.load_point_velocity, lnv.shape)
            with np.errstate(divide="ignore", over="ignore"):
                lnv = np.where(np.isnan(lnv), np.nan, np.log(vlp))
                v, theta = np.exp(lnv), np.exp(lnth)
            per_set = {k: x[:, None] for k, x in arr.items()}
            with np.errstate(divide="ignore"):
                mu = np.where(np.isnan(mu), np.nan, law.friction(per_set, v, theta.swapaxes(0, 1)))
        return BatchRun(
            mu=mu,
            log_v=lnv,
            log_theta=lnth,
            spring=spring,
            status=counters[:, _k.C_STATUS].copy(),
            steps=counters[:, _k.C_STEPS].copy(),
            rejected=counters[:, _k.C_REJECTED].copy(),
            evaluations=counters[:, _k.C_EVALS].copy(),
            forced=counters[:, _k.C_FORCED].copy(),
            switches=counters[:, _k.C_SWITCHES].copy(),
            spring_start=spring_start,
        )


@functools.lru_cache(maxsize=16)
def _max_steps_advice(drive: DriveHistory, n_times: int, max_steps: int) -> str:
    """What to change when the step cap is reached: each drive segment and each output
    time costs integration steps."""
    return (
        f" (the cap is {max_steps} steps; this drive has {len(drive.durations)} segment(s) "
        f"and {n_times} output time(s), each of which costs steps). To go on: ask for fewer "
        "output times (a larger --dt), make the drive coarser (fewer, longer segments), or "
        "raise the cap (max_steps; calib simulate --max-steps N)"
    )


def _model(law, drive, t_key, rtol, atol, max_steps, imposed_velocity, method) -> ForwardModel:
    """The forward model of one law, drive and sample grid (kept: loops of simulate() over
    parameter values build it once)."""
    t = None if t_key is None else np.frombuffer(t_key[0], float).reshape(t_key[1])
    return ForwardModel(
        law,
        drive,
        t,
        rtol=rtol,
        atol=atol,
        max_steps=max_steps,
        imposed_velocity=imposed_velocity,
        method=method,
    )


def simulate(
    law,
    values: Mapping[str, float] | None = None,
    drive: DriveHistory | None = None,
    t=None,
    *,
    v_init: float | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_steps: int = DEFAULT_MAX_STEPS,
    imposed_velocity: bool = False,
    method: str = "auto",
) -> RateStateTrajectory:
    """Simulate a dry rate-and-state law under a load-point drive (SI in, SI out).

    Parameters
    ----------
    law : str or RateStateLaw
        E.g. ``"aging"``, ``"slip"``, ``"prz"``, ``"nagata"``, ``"aging-2sv"``.
    values : mapping
        Parameter values by name (SI): mu0, a, b, Dc (b2, Dc2, ... for more state
        variables), k (1/m), and optionally v0 (default 1 um/s), eta (s/m), mass
        (s^2/m), c (Nagata).
    drive : DriveHistory
        Piecewise-constant load-point velocity (m/s) and durations (s).
    t : array (s), optional
        Sample times in [0, drive.total_time] (default: 1001 points).
    v_init : float, optional
        Steady sliding velocity before t = 0 (m/s; default v0).
    rtol, atol : float
        Tolerances of the integrator.
    imposed_velocity : bool
        The slider moves at the drive velocity (no spring; k is not needed).
    method : {'auto', 'rodas4', 'dop853'}
        The integrator (see :class:`ForwardModel`).

    Raises
    ------
    InputError
        For bad parameters, drive or sample times (every problem listed).
    SimulationFailed
        If the integration cannot reach the end (e.g. v grows without bound when
        k < k_c and there is neither damping nor mass).
    """
    if drive is None:
        raise InputError("simulate: give the load-point drive (a DriveHistory)")
    law = as_rate_state_law(law)
    given = dict(values or {})
    if imposed_velocity:
        given.setdefault("k", math.inf)
        checked = law.parameter_set({k: v for k, v in given.items() if k != "k"} | {"k": 1.0})
        checked = checked.replace(k=math.inf)
    else:
        checked = law.parameter_set(given)
    ts = None if t is None else np.ascontiguousarray(np.atleast_1d(np.asarray(t, float)))
    model = _model(
        law,
        drive,
        None if ts is None else (ts.tobytes(), ts.shape),
        rtol,
        atol,
        max_steps,
        imposed_velocity,
        method,
    )
    if v_init is not None:
        v_init = float(v_init)
        if not (math.isfinite(v_init) and v_init > 0):
            raise InputError(f"v_init must be a positive velocity (m/s), got {v_init!r}")
    run = model.run(dict(checked), v_init=v_init)
    status = int(run.status[0])
    if status != _k.STATUS_OK:
        message = (
            f"law {law.key}: the simulation failed after {int(run.steps[0])} steps: "
            + _k.STATUS_TEXT.get(status, f"status {status}")
        )
        if status == _k.STATUS_MAX_STEPS:
            message += _max_steps_advice(drive, model.t.size, max_steps)
        raise SimulationFailed(message)
    v0 = checked["v0"] if v_init is None else v_init
    ts = model.t
    x_lp = model.load_point
    spring = run.spring[0]
    # the spring shortens by (f - f0)/k as the slider overtakes the load point
    slip = x_lp.copy() if imposed_velocity else x_lp - (spring - run.spring_start[0]) / checked["k"]
    return RateStateTrajectory(
        t=ts,
        mu=run.mu[0],
        v=run.v[0],
        theta=run.theta[0],
        load_point=x_lp.copy(),
        load_point_velocity=model.load_point_velocity.copy(),
        slip=slip,
        spring=spring,
        law=law.key,
        values=checked,
        v_init=float(v0),
        steps=int(run.steps[0]),
        rejected=int(run.rejected[0]),
        evaluations=int(run.evaluations[0]),
        forced_steps=int(run.forced[0]),
        method_switches=int(run.switches[0]),
    )
