"""The healing-melting family of boundary-lubrication laws (eqs. 2-4, 6, 18).

A law of this family is the rate-and-state law of eq. (2),

    U' = 0:  F0 in (-inf, sigma*theta]       (static: the film holds)
    U' > 0:  F0 = sigma*theta + beta*U'      (sliding)

with a state theta in [theta_m, theta_M] that heals logistically at rest and melts
with slip,

    theta' = (theta - theta_m) [ (theta_M - theta)/tau - alpha (theta - theta_m)^p U' ],

p = 0 for model I (eq. 3) and p = 1 for model II (eq. 4). A law of the family
declares its melting exponent ``p`` (its state equation, which the compiled
integrator :mod:`calib.simulation.kernel` evaluates with ``p`` as an argument) and may
override the closed forms; the defaults here are numerical and valid for any
``p >= 0``. At rest the state heals along the logistic curve whatever p is: that is
the family's closed form for stick phases (:func:`calib.simulation.kernel.logistic_theta`).

Dimensionless form (eqs. 6, 18, generalised to theta_m != 0 by measuring the state
from theta_m), with Delta = theta_M - theta_m:

    t~ = k t/beta,  tau~ = k tau/(beta Delta),  V~ = beta V/(sigma Delta),
    F~ = (F - sigma theta_m)/(sigma Delta),  theta~ = (theta - theta_m)/Delta,
    alpha~ = sigma Delta^(1+p) alpha / k,   m~ = M k / beta^2.

For theta_m = 0 these are exactly the paper's scalings. Every dimensionless result
depends on (tau~, alpha~) only; the steady state depends on alpha~ tau~ V~ =
alpha tau V Delta^(p-1) alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

from calib.errors import InputError
from calib.laws.base import Display, FrictionLaw, ParameterSpec, PriorSpec

#: the parameters every law of the family has (SI); the paper's values as defaults
PARAMETERS = (
    ParameterSpec(
        "tau",
        "time",
        "freezing (healing) time of the film",
        default=2.0,
        bounds=(1e-6, 1e6),
        scale="log",
        prior=PriorSpec("log-uniform", 1e-2, 1e2),
        search=(1e-3, 1e3),
        grid_points=25,
        symbol="tau",
    ),
    ParameterSpec(
        "alpha",
        "inverse_length",
        "inverse melting length of the film",
        default=1.0e6,
        bounds=(1.0, 1e12),
        scale="log",
        # melting lengths 1/alpha from 10 nm to 100 um
        prior=PriorSpec("log-uniform", 1e4, 1e8),
        search=(1e2, 1e10),
        grid_points=33,
        symbol="alpha",
        display=Display("um", 1e6, inverse=True, label="1/alpha"),
        header_unit="1/um",
    ),
    ParameterSpec(
        "load",
        "force",
        "load sigma on the contact",
        default=0.1,
        bounds=(0.0, math.inf),
        role="header",
        warn_if_default=True,
        symbol="sigma",
        display=Display("mN", 1e3),
        header_unit="mN",
    ),
    ParameterSpec(
        "beta",
        "viscous",
        "viscous coefficient of the sliding film",
        default=6.0e4,
        bounds=(0.0, math.inf),
        role="header",
        warn_if_default=True,
        symbol="beta",
    ),
    ParameterSpec(
        "theta_M",
        "dimensionless",
        "state of the frozen film",
        default=1.0,
        bounds=(0.0, math.inf),
        role="header",
        symbol="theta_M",
    ),
    ParameterSpec(
        "theta_m",
        "dimensionless",
        "state of the melted film",
        default=0.0,
        role="header",
        sampleable=False,
        symbol="theta_m",
    ),
    ParameterSpec(
        "mass",
        "mass",
        "block mass M (0: the overdamped limit of the paper)",
        default=0.0,
        bounds=(0.0, math.inf),
        role="header",
        sampleable=False,
        symbol="M",
    ),
)


@dataclass(frozen=True)
class FrictionParameters:
    """Dimensional parameters of a healing-melting law and the slider block (SI units).

    Attributes
    ----------
    tau : float
        Freezing (healing) time tau, s.
    alpha : float
        Inverse melting length alpha, 1/m.
    load : float
        Load sigma, N. Default 100 mN (the paper's value).
    beta : float
        Viscous coefficient beta, N s/m. Default 6e4 N s/m.
    theta_m, theta_M : float
        Bounds of the state variable (dimensionless). Defaults 0 and 1.
    mass : float
        Block mass M, kg. Default 0: the overdamped limit of the paper.
    """

    tau: float
    alpha: float
    load: float = 0.1
    beta: float = 6.0e4
    theta_m: float = 0.0
    theta_M: float = 1.0
    mass: float = 0.0

    def __post_init__(self) -> None:
        problems = []
        for name in ("tau", "alpha", "load", "beta"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                problems.append(f"{name} must be a positive finite number, got {value!r}")
        for name in ("theta_m", "theta_M", "mass"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                problems.append(f"{name} must be a finite number, got {value!r}")
        if not problems and not self.theta_M > self.theta_m:
            problems.append(
                f"theta_M must exceed theta_m, got theta_M={self.theta_M!r}, "
                f"theta_m={self.theta_m!r}"
            )
        if not problems and self.mass < 0:
            problems.append(f"mass must be >= 0, got {self.mass!r}")
        if problems:
            raise InputError("; ".join(problems))

    @property
    def delta_theta(self) -> float:
        """theta_M - theta_m (dimensionless)."""
        return self.theta_M - self.theta_m

    def replace(self, **changes) -> FrictionParameters:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        """The values by parameter name (SI)."""
        return {s.name: float(getattr(self, s.name)) for s in PARAMETERS}


#: The paper's parameter set (Batista & Carlson 1998, Fig. 3 caption): tau = 2 s, sigma = 100 mN,
#: theta_m = 0, theta_M = 1, beta = 6e4 N s/m, 1/alpha = 1 um.
PAPER_PARAMETERS = FrictionParameters(tau=2.0, alpha=1.0e6)


@dataclass(frozen=True)
class Scales:
    """Units of the dimensionless system at stiffness ``k`` (all SI).

    ``time`` = beta/k (s), ``velocity`` = sigma Delta/beta (m/s),
    ``force`` = sigma Delta (N), ``force_offset`` = sigma theta_m (N),
    ``length`` = sigma Delta/k (m).
    """

    k: float
    time: float
    velocity: float
    force: float
    force_offset: float
    length: float


@dataclass(frozen=True)
class Dimensionless:
    """The numbers that every dimensionless result depends on.

    Attributes
    ----------
    tau : float
        tau~ = k tau/(beta Delta).
    alpha : float
        alpha~ = sigma Delta^(1+p) alpha/k (eqs. 6 and 18).
    mass : float
        m~ = M k/beta^2 (0 in the overdamped limit).
    exponent : float
        p of the friction law (0: model I, 1: model II).
    """

    tau: float
    alpha: float
    mass: float = 0.0
    exponent: float = field(default=0.0)


def check_stiffness(k: float) -> None:
    """Refuse a stiffness that is not a positive finite number (N/m)."""
    if not (isinstance(k, int | float) and math.isfinite(k) and k > 0):
        raise InputError(f"stiffness k must be a positive finite number (N/m), got {k!r}")


class HealingMeltingLaw(FrictionLaw, abstract=True):
    """A law of the healing-melting family (module docstring).

    A concrete law sets ``name``, ``title``, ``equation`` and ``exponent`` (p >= 0).
    Dimensionless methods take and return tilde quantities (eqs. 6, 18) and accept
    numpy arrays where stated.
    """

    family = "healing-melting"
    parameters = PARAMETERS
    observables = frozenset({"critical_velocity", "stop_start", "trace"})
    exponent: ClassVar[float]
    reference: ClassVar[str] = "Batista & Carlson, Phys. Rev. E 58, 4985 (1998)"
    #: whether V_c(up) can exceed V_H (a stable stick-slip cycle above the Hopf point); a
    #: law that declares False predicts V_c(up) = V_H without simulating
    hysteretic: ClassVar[bool] = True

    @classmethod
    def _check_family(cls) -> list[str]:
        p = getattr(cls, "exponent", None)
        if not isinstance(p, int | float) or not (math.isfinite(p) and p >= 0):
            return [
                f"class attribute 'exponent' (the melting exponent p >= 0) is missing or "
                f"invalid, got {p!r}"
            ]
        return []

    # ----- parameters --------------------------------------------------------------------
    def family_parameters(self, values: Mapping[str, float]) -> FrictionParameters:
        """The family's typed parameter set from values by name (defaults filled in)."""
        if isinstance(values, FrictionParameters):
            return values
        d = self.defaults() | {k: float(v) for k, v in values.items()}
        return FrictionParameters(**{s.name: d[s.name] for s in PARAMETERS})

    def invalid_combination(self, values):
        import numpy as np

        return np.asarray(values["theta_M"]) <= np.asarray(values["theta_m"])

    def check_values(self, values):
        if values["theta_M"] <= values["theta_m"]:
            return [f"theta_M ({values['theta_M']:g}) must exceed theta_m ({values['theta_m']:g})"]
        return []

    # ----- scalings ----------------------------------------------------------------------
    def scales(self, params: FrictionParameters, k: float) -> Scales:
        """Units of the dimensionless system at stiffness ``k`` (N/m)."""
        check_stiffness(k)
        delta = params.delta_theta
        return Scales(
            k=k,
            time=params.beta / k,
            velocity=params.load * delta / params.beta,
            force=params.load * delta,
            force_offset=params.load * params.theta_m,
            length=params.load * delta / k,
        )

    def dimensionless(self, params: FrictionParameters, k: float) -> Dimensionless:
        """(tau~, alpha~, m~) at stiffness ``k`` (N/m); eqs. (6) and (18)."""
        check_stiffness(k)
        delta = params.delta_theta
        return Dimensionless(
            tau=k * params.tau / (params.beta * delta),
            alpha=params.load * delta ** (1.0 + self.exponent) * params.alpha / k,
            mass=params.mass * k / params.beta**2,
            exponent=float(self.exponent),
        )

    def dimensionless_arrays(self, k, tau, alpha, load, beta, theta_m, theta_M):
        """Vectorised scalings: (tau~, alpha~, velocity scale sigma Delta/beta).

        ``k`` has shape (n_k,), the parameters shape (n_params,) or (n_params, 1);
        the results have shape (n_params, n_k) (the scale (n_params, 1)).
        """
        k = np.asarray(k, float)[None, :]
        tau = np.asarray(tau, float).reshape(-1, 1)
        alpha = np.asarray(alpha, float).reshape(-1, 1)
        load = np.asarray(load, float).reshape(-1, 1)
        beta = np.asarray(beta, float).reshape(-1, 1)
        delta = (np.asarray(theta_M, float) - np.asarray(theta_m, float)).reshape(-1, 1)
        tau_nd = k * tau / (beta * delta)
        alpha_nd = load * delta ** (1.0 + self.exponent) * alpha / k
        scale = load * delta / beta
        return tau_nd, alpha_nd, scale

    def dimensional(
        self, nd: Dimensionless, k: float, *, load: float, beta: float, theta_m=0.0, theta_M=1.0
    ) -> FrictionParameters:
        """Inverse of :meth:`dimensionless`: (tau, alpha, M) from (tau~, alpha~, m~)."""
        check_stiffness(k)
        delta = theta_M - theta_m
        return FrictionParameters(
            tau=nd.tau * beta * delta / k,
            alpha=nd.alpha * k / (load * delta ** (1.0 + self.exponent)),
            load=load,
            beta=beta,
            theta_m=theta_m,
            theta_M=theta_M,
            mass=nd.mass * beta**2 / k,
        )

    # ----- steady state ------------------------------------------------------------------
    def steady_state_product(self, c):
        """theta~_ss as a function of c = alpha~ tau~ V~: the stable root of 1 - theta = c theta^p.

        Numerical (bisection, vectorised) for a general exponent.
        """
        c = np.asarray(c, float)
        p = float(self.exponent)
        lo = np.zeros_like(c)
        hi = np.ones_like(c)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            g = 1.0 - mid - c * mid**p
            lo = np.where(g > 0, mid, lo)
            hi = np.where(g > 0, hi, mid)
        out = np.where(c <= 0, 1.0, 0.5 * (lo + hi))
        return out[()] if out.ndim == 0 else out

    def steady_state(self, tau, alpha, V):
        """theta~_ss at drive V~ (eqs. 10 and 21 for models I and II)."""
        return self.steady_state_product(alpha * tau * V)

    friction_unit: ClassVar[str] = "N"

    def steady_friction(self, values, V):
        """F_ss = sigma theta_ss + beta V (eq. 2 in steady sliding), N."""
        params = self.family_parameters(values)
        return params.load * self.steady_state_theta(params, V) + params.beta * np.asarray(V)

    def steady_state_theta(self, params: FrictionParameters, V):
        """theta_ss at drive V (m/s), dimensional: alpha~ tau~ V~ = alpha tau V Delta^(p-1)."""
        delta = params.delta_theta
        c = params.alpha * params.tau * np.asarray(V, float) * delta ** (self.exponent - 1.0)
        return params.theta_m + delta * self.steady_state_product(c)

    # ----- linear stability (dimensionless) ------------------------------------------------
    def jacobian(self, tau: float, alpha: float, V: float) -> tuple[tuple[float, float], ...]:
        """Jacobian of the sliding system at steady state, in the paper's (U, theta) frame.

        U is the dimensionless displacement in the frame moving with the drive,
        U' = -U - theta - V, so that spring force f = -U (eqs. 8, 12-13, 19, 22).
        Vectorised over ``V``.
        """
        return self.jacobian_at_state(tau, alpha, self.steady_state(tau, alpha, V), V)

    def jacobian_at_state(self, tau, alpha, th, V):
        """The Jacobian of :meth:`jacobian` at a given steady state ``th`` of drive ``V``."""
        p = self.exponent
        dth_df = alpha * th ** (p + 1.0)  # d theta'/dU = -d theta'/df
        melt_slope = alpha * p * th ** (p - 1.0) * V if p != 0 else 0.0
        dth_dth = th * (-1.0 / tau + alpha * th**p - melt_slope)
        return ((-1.0, -1.0), (dth_df, dth_dth))

    def eigenvalues(self, tau: float, alpha: float, V: float) -> tuple[complex, complex]:
        """Eigenvalues gamma +- i Omega of :meth:`jacobian` (eq. 14)."""
        (a, b), (c, d) = self.jacobian(tau, alpha, V)
        tr, det = a + d, a * d - b * c
        disc = complex(tr * tr / 4.0 - det) ** 0.5
        return (tr / 2.0 + disc, tr / 2.0 - disc)

    def hopf_velocity(self, tau, alpha):
        """V~_H where Tr J = 0 (vectorised); NaN where steady sliding is always stable.

        Numerical by default, for any exponent: the steady state is parametrised by
        theta instead of V (V = (1 - theta)/(alpha tau theta^p), from 1 - theta =
        alpha tau V theta^p), so Tr J is explicit in theta; V_H is where it first turns
        positive as theta rises from 0 (V falls from infinity), found on a grid in ln theta
        and refined by bisection, all vectorised. Laws with a closed form override it
        (:func:`trace_zero`, a scan in V, is the independent check used in the tests).
        """
        tau, alpha = np.broadcast_arrays(np.asarray(tau, float), np.asarray(alpha, float))
        shape = tau.shape
        t, a = tau.reshape(-1, 1), alpha.reshape(-1, 1)
        p = float(self.exponent)

        def trace(th):
            v = (1.0 - th) / (a * t * th**p)
            (j11, _), (_, j22) = self.jacobian_at_state(t, a, th, v)
            return j11 + j22

        grid = np.geomspace(1e-12, 1.0 - 1e-12, 600)[None, :]
        with np.errstate(all="ignore"):
            g = trace(grid)
        up = (g[:, :-1] <= 0) & (g[:, 1:] > 0)
        has = up.any(axis=1)
        first = np.argmax(up, axis=1)
        rows = np.arange(t.shape[0])
        lo = grid[0, first].reshape(-1, 1)
        hi = grid[0, first + 1].reshape(-1, 1)
        with np.errstate(all="ignore"):
            for _ in range(80):
                mid = np.sqrt(lo * hi)
                gm = trace(mid)
                lo = np.where(gm <= 0, mid, lo)
                hi = np.where(gm <= 0, hi, mid)
            th = 0.5 * (lo + hi)
            v = ((1.0 - th) / (a * t * th**p))[:, 0]
        out = np.where(has & (v > 0), v, np.nan)[rows].reshape(shape)
        return out[()] if out.ndim == 0 else out

    def hopf_period(self, tau: float, alpha: float) -> float:
        """Period of small oscillations at the Hopf point, 2 pi / sqrt(det J) (dimensionless)."""
        vh = self.hopf_velocity(tau, alpha)
        if not vh > 0:
            return math.nan
        (a, b), (c, d) = self.jacobian(tau, alpha, vh)
        return 2.0 * math.pi / math.sqrt(a * d - b * c)

    def lyapunov_coefficient(self, tau: float, alpha: float) -> float:
        """First Lyapunov coefficient a1 (eq. A12) in the (w, z) coordinates of (A4)-(A8).

        Numerical by default (:func:`lyapunov_coefficient_numeric`).
        """
        return lyapunov_coefficient_numeric(self, tau, alpha)

    def trap_velocity(self, tau: float, alpha: float) -> float:
        """V~ above which theta~_ss = 0 (the melted film never heals); inf if none."""
        return math.inf

    def hopf_coordinate(self, tau, alpha):
        """A coordinate s(tau~, alpha~) > 1 exactly where a Hopf point exists, for the V_c(up)
        emulator table; None when the law has no emulator table."""
        return None

    def alpha_from_coordinate(self, tau, s):
        """Inverse of :meth:`hopf_coordinate` in alpha~ (for building the table)."""
        raise NotImplementedError

    # ----- dimensional closed forms --------------------------------------------------------
    def k_max(self, params: FrictionParameters) -> float:
        """Largest stiffness with a Hopf point, N/m (no stick slip above it).

        Numerical by default: bisection in log k on the existence of V~_H.
        """

        def has_hopf(log_k):
            nd = self.dimensionless(params, 10.0**log_k)
            return bool(self.hopf_velocity(nd.tau, nd.alpha) > 0)

        grid = np.linspace(-8.0, 14.0, 89)
        flags = [has_hopf(x) for x in grid]
        if not any(flags):
            return 0.0
        last = max(i for i, f in enumerate(flags) if f)
        if last == grid.size - 1:
            return math.inf
        lo, hi = grid[last], grid[last + 1]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if has_hopf(mid) else (lo, mid)
        return 10.0**lo

    def hopf_velocity_si(self, params: FrictionParameters, k):
        """V_H in m/s at stiffness(es) ``k`` (N/m); NaN where k >= k_max."""
        k = np.atleast_1d(np.asarray(k, float))
        tau_nd, alpha_nd, scale = self.dimensionless_arrays(
            k, params.tau, params.alpha, params.load, params.beta, params.theta_m, params.theta_M
        )
        v = self.hopf_velocity(tau_nd, alpha_nd) * scale
        return v[0] if v.shape[1] > 1 else float(v[0, 0])

    def t_star(self, tau, theta0, *, theta_m=0.0, theta_M=1.0):
        """Time for a film at rest to heal past its midpoint from theta0, s (eq. 5).

        t* = tau/(theta_M - theta_m) ln[(theta_M - theta0)/(theta0 - theta_m)] -- the
        logistic healing every law of the family shares at rest.
        """
        theta0 = np.asarray(theta0, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            return tau / (theta_M - theta_m) * np.log((theta_M - theta0) / (theta0 - theta_m))


# ----------------------------------------------------------------------------------------
# numerical closed forms, valid for any exponent


def trace_zero(law: HealingMeltingLaw, tau: float, alpha: float) -> float:
    """Largest V~ > 0 where Tr J changes sign from + (below) to - (above), or NaN.

    Tr J is evaluated on a log grid of V~ at once (vectorised), then refined by Brent's
    method in the bracket found.
    """
    from scipy.optimize import brentq

    def trace(v):
        (a, _), (_, d) = law.jacobian(tau, alpha, np.asarray(v, float))
        return a + d

    grid = np.geomspace(1e-15, 1e3, 800)
    with np.errstate(all="ignore"):
        values = trace(grid)
    sign_change = np.nonzero((values[:-1] > 0) & (values[1:] <= 0))[0]
    if sign_change.size == 0:
        return math.nan
    i = sign_change[-1]
    return brentq(lambda v: float(trace(v)), grid[i], grid[i + 1], xtol=1e-15, rtol=1e-14)


def sliding_field(law: HealingMeltingLaw, tau: float, alpha: float, V: float):
    """The sliding vector field in the paper's (U, theta) frame, centred at steady state."""
    th_ss = law.steady_state(tau, alpha, V)
    u_ss = -(th_ss + V)
    p = law.exponent

    def vector_field(x, y):
        u = u_ss + x
        th = th_ss + y
        v = -u - th  # slip speed (f = -U)
        melt = th**p if p != 0 else 1.0
        return np.array([-u - th - V, th * ((1.0 - th) / tau - alpha * melt * v)])

    return vector_field


def normal_form_basis(law: HealingMeltingLaw, tau: float, alpha: float, V: float):
    """(S, gamma, Omega) with S^-1 J S = [[gamma, Omega], [-Omega, gamma]] (eqs. A4-A6)."""
    J = np.array(law.jacobian(tau, alpha, V))
    gamma = 0.5 * np.trace(J)
    omega2 = np.linalg.det(J) - gamma**2
    if omega2 <= 0:
        raise ValueError("the steady state is not a focus here (no rotation)")
    omega = math.sqrt(omega2)
    S = np.array([[1.0, 0.0], [-(1.0 + gamma), -omega]])  # (A5)
    return S, gamma, omega


def lyapunov_coefficient_numeric(law: HealingMeltingLaw, tau: float, alpha: float) -> float:
    """First Lyapunov coefficient a1 at the Hopf point, evaluated numerically.

    The nonlinear part of the sliding field is transformed with S of (A5) into the
    (w, z) coordinates of (A8), whose linear part at the Hopf point is
    [[0, Omega], [-Omega, 0]]: the standard form x' = -omega y + f, y' = omega x + g
    with omega = -Omega. The standard coefficient (Guckenheimer & Holmes 3.4.11)

        a1 = (f_xxx + f_xyy + g_xxy + g_yyy)/16
             + [f_xy (f_xx + f_yy) - g_xy (g_xx + g_yy) - f_xx g_xx + f_yy g_yy]/(16 omega)

    is evaluated by central differences (exact up to rounding for models I and II,
    whose fields are cubic polynomials).
    """
    vh = law.hopf_velocity(tau, alpha)
    if not vh > 0:
        return math.nan
    vector_field = sliding_field(law, tau, alpha, vh)
    S, _, Omega = normal_form_basis(law, tau, alpha, vh)
    S_inv = np.linalg.inv(S)
    J = np.array(law.jacobian(tau, alpha, vh))

    def nonlinear(w, z):
        xy = S @ np.array([w, z])
        return S_inv @ (vector_field(*xy) - J @ xy)

    h = 1e-3

    def d(i, nw, nz):
        # mixed central difference of order (nw, nz) of component i at the origin
        total = 0.0
        for sw, cw in _STENCILS[nw]:
            for sz, cz in _STENCILS[nz]:
                total += cw * cz * nonlinear(sw * h, sz * h)[i]
        return total / h ** (nw + nz)

    fxx, fyy, fxy = d(0, 2, 0), d(0, 0, 2), d(0, 1, 1)
    gxx, gyy, gxy = d(1, 2, 0), d(1, 0, 2), d(1, 1, 1)
    fxxx, fxyy, gxxy, gyyy = d(0, 3, 0), d(0, 1, 2), d(1, 2, 1), d(1, 0, 3)
    omega = -Omega
    return (fxxx + fxyy + gxxy + gyyy) / 16.0 + (
        fxy * (fxx + fyy) - gxy * (gxx + gyy) - fxx * gxx + fyy * gyy
    ) / (16.0 * omega)


#: central-difference stencils (offsets, weights) of derivatives of order 0 to 3
_STENCILS = {
    0: ((0, 1.0),),
    1: ((-1, -0.5), (1, 0.5)),
    2: ((-1, 1.0), (0, -2.0), (1, 1.0)),
    3: ((-2, -0.5), (-1, 1.0), (1, -1.0), (2, 0.5)),
}


def unstable_cycle_radius(law: HealingMeltingLaw, tau: float, alpha: float, V: float) -> float:
    """Normal-form estimate r = sqrt(-gamma/a1) of the unstable cycle near V_H (eq. A12).

    gamma is Tr J/2 at V~ (exact, not linearised in V - V_H) and a1 is the
    law's first Lyapunov coefficient. NaN where no unstable cycle is predicted.
    """
    a1 = law.lyapunov_coefficient(tau, alpha)
    (a, _), (_, dd) = law.jacobian(tau, alpha, V)
    gamma = 0.5 * (a + dd)
    if not (a1 > 0 and gamma < 0):
        return math.nan
    return math.sqrt(-gamma / a1)
