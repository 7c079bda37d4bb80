"""Friction laws of boundary lubrication and their parameters (eqs. 2-4, 6, 18).

A friction law here is the rate-and-state law of eq. (2),

    U' = 0:  F0 in (-inf, sigma*theta]       (static: the film holds)
    U' > 0:  F0 = sigma*theta + beta*U'      (sliding)

with a state variable theta in [theta_m, theta_M] that heals logistically at rest
and melts with slip,

    theta' = (theta - theta_m) [ (theta_M - theta)/tau - alpha (theta - theta_m)^p U' ],

p = 0 for model I (eq. 3) and p = 1 for model II (eq. 4). Every law of this
family shares the compiled integrator (which takes ``p`` as an argument), the
estimators and the reports; a new law is a new :class:`FrictionLaw` subclass.

Dimensionless form (eqs. 6, 18, generalised to theta_m != 0 by measuring the
state from theta_m): with Delta = theta_M - theta_m,

    t~ = k t/beta,  tau~ = k tau/(beta Delta),  V~ = beta V/(sigma Delta),
    F~ = (F - sigma theta_m)/(sigma Delta),  theta~ = (theta - theta_m)/Delta,
    alpha~ = sigma Delta^(1+p) alpha / k,   m~ = M k / beta^2.

For theta_m = 0 these are exactly the paper's scalings.
"""

from __future__ import annotations

import math
from abc import ABC
from dataclasses import dataclass, field, replace
from typing import ClassVar

from calib.errors import InputError


@dataclass(frozen=True)
class FrictionParameters:
    """Dimensional parameters of a friction law and the slider block (SI units).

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


#: The paper's parameter set (SPEC section 6): tau = 2 s, sigma = 100 mN,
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


class FrictionLaw(ABC):
    """A rate-and-state law of the healing-melting family (module docstring).

    Subclasses set ``name`` and ``exponent`` and may override the closed forms;
    the defaults here are numerical and valid for any exponent ``p >= 0``.
    Dimensionless methods take and return tilde quantities (eqs. 6, 18).
    """

    name: ClassVar[str]
    exponent: ClassVar[float]
    equation: ClassVar[str] = ""

    # ----- scalings ---------------------------------------------------------------
    def scales(self, params: FrictionParameters, k: float) -> Scales:
        """Units of the dimensionless system at stiffness ``k`` (N/m)."""
        _check_stiffness(k)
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
        _check_stiffness(k)
        delta = params.delta_theta
        return Dimensionless(
            tau=k * params.tau / (params.beta * delta),
            alpha=params.load * delta ** (1.0 + self.exponent) * params.alpha / k,
            mass=params.mass * k / params.beta**2,
            exponent=float(self.exponent),
        )

    def dimensional(
        self, nd: Dimensionless, k: float, *, load: float, beta: float, theta_m=0.0, theta_M=1.0
    ) -> FrictionParameters:
        """Inverse of :meth:`dimensionless`: (tau, alpha, M) from (tau~, alpha~, m~)."""
        _check_stiffness(k)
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

    # ----- right-hand side (dimensionless, sliding) --------------------------------
    def state_rate(self, theta: float, slip_speed: float, tau: float, alpha: float) -> float:
        """theta~' for state theta~ and slip speed v~ (eqs. 3, 4 in tilde units)."""
        return theta * ((1.0 - theta) / tau - alpha * theta**self.exponent * slip_speed)

    # ----- closed forms (dimensionless); numerical defaults --------------------------
    def steady_state(self, tau: float, alpha: float, V: float) -> float:
        """theta~_ss at drive V~ (the stable root of (1 - theta)/tau = alpha theta^p V)."""
        from scipy.optimize import brentq

        if V <= 0:
            return 1.0

        def g(th):
            return (1.0 - th) / tau - alpha * th**self.exponent * V

        if g(1e-300) <= 0:
            return 0.0
        return brentq(g, 1e-300, 1.0, xtol=1e-15, rtol=1e-15)

    def jacobian(self, tau: float, alpha: float, V: float) -> tuple[tuple[float, float], ...]:
        """Jacobian of the sliding system at steady state, in the paper's (U, theta) frame.

        U is the dimensionless displacement in the frame moving with the drive,
        U' = -U - theta - V, so that spring force f = -U (eqs. 8, 12-13, 19, 22).
        """
        th = self.steady_state(tau, alpha, V)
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

    def hopf_velocity(self, tau: float, alpha: float) -> float:
        """V~_H, where Tr J = 0 (numerically); NaN when steady sliding is always stable."""
        return _trace_zero(self, tau, alpha)

    def hopf_period(self, tau: float, alpha: float) -> float:
        """Period of small oscillations at the Hopf point, 2 pi / sqrt(det J) (dimensionless)."""
        vh = self.hopf_velocity(tau, alpha)
        if not vh > 0:
            return math.nan
        (a, b), (c, d) = self.jacobian(tau, alpha, vh)
        return 2.0 * math.pi / math.sqrt(a * d - b * c)

    def lyapunov_coefficient(self, tau: float, alpha: float) -> float:
        """First Lyapunov coefficient a1 (eq. A12) in the (w, z) coordinates of (A4)-(A8).

        Computed from the standard formula with the rotation sense of (A8) taken
        correctly (omega = -Omega); see :func:`calib.analysis.lyapunov_coefficient_numeric`.
        """
        from calib.analysis import lyapunov_coefficient_numeric

        return lyapunov_coefficient_numeric(self, tau, alpha)

    def trap_velocity(self, tau: float, alpha: float) -> float:
        """V~ above which theta~_ss = 0 (the melted film never heals); inf if none."""
        return math.inf

    def __repr__(self) -> str:
        return f"<friction law {self.name}>"


class ModelI(FrictionLaw):
    """Model I (Carlson & Batista 1996; eq. 3): theta' = theta [(1 - theta)/tau - alpha U']."""

    name = "I"
    exponent = 0.0
    equation = "theta' = (theta - theta_m)[(theta_M - theta)/tau - alpha U']"

    def steady_state(self, tau, alpha, V):
        """theta~_ss = 1 - alpha tau V for V < 1/(alpha tau), else 0 (eq. 10)."""
        return max(1.0 - alpha * tau * V, 0.0)

    def hopf_velocity(self, tau, alpha):
        """V~_H = [1 - 1/(alpha - 1/tau)]/(alpha tau) (eq. 16); NaN if not positive."""
        if not alpha - 1.0 / tau > 1.0:
            return math.nan
        return (1.0 - 1.0 / (alpha - 1.0 / tau)) / (alpha * tau)

    def hopf_period(self, tau, alpha):
        """2 pi sqrt(alpha tau - 1) (from eq. 15 at gamma = 0)."""
        if not self.hopf_velocity(tau, alpha) > 0:
            return math.nan
        return 2.0 * math.pi * math.sqrt(alpha * tau - 1.0)

    def trap_velocity(self, tau, alpha):
        """1/(alpha tau): above it theta~_ss = 0 and theta = 0 is invariant (SPEC section 7)."""
        return 1.0 / (alpha * tau)

    def lyapunov_coefficient(self, tau, alpha):
        """0: the leading-order coefficient vanishes for model I (checked numerically by
        :func:`calib.analysis.lyapunov_coefficient_numeric`); normal forms are inconclusive."""
        return 0.0


class ModelII(FrictionLaw):
    """Model II (eq. 4): theta' = theta [(1 - theta)/tau - alpha theta U']."""

    name = "II"
    exponent = 1.0
    equation = "theta' = (theta - theta_m)[(theta_M - theta)/tau - alpha (theta - theta_m) U']"

    def steady_state(self, tau, alpha, V):
        """theta~_ss = 1/(1 + alpha tau V) (eq. 21)."""
        return 1.0 / (1.0 + alpha * tau * V)

    def hopf_velocity(self, tau, alpha):
        """V~_H = [sqrt(alpha tau/(tau + 1)) - 1]/(alpha tau) (eq. 24); NaN if not positive."""
        s = alpha * tau / (tau + 1.0)
        if not s > 1.0:
            return math.nan
        return (math.sqrt(s) - 1.0) / (alpha * tau)

    def hopf_period(self, tau, alpha):
        """2 pi sqrt(tau) (from eq. 23 at gamma = 0)."""
        if not self.hopf_velocity(tau, alpha) > 0:
            return math.nan
        return 2.0 * math.pi * math.sqrt(tau)

    def lyapunov_coefficient(self, tau, alpha):
        """a1 = (3 alpha/8)(1 + 1/tau), the corrected eq. (26)/(A11).

        The paper prints (alpha/8)(3/tau - 1): formula (A9) used with the rotation
        of (A8) the wrong way round. With omega = -Omega the second term of (A9)
        changes sign, giving this value, positive for all parameters: model II's
        Hopf bifurcation is always subcritical (SPEC section 4). A numerical
        evaluation of the general formula is tested against it.
        """
        return 3.0 * alpha / 8.0 * (1.0 + 1.0 / tau)


MODEL_I = ModelI()
MODEL_II = ModelII()

#: registry of friction laws by name; add a law here to make it available everywhere
LAWS: dict[str, FrictionLaw] = {"I": MODEL_I, "II": MODEL_II}


def get_law(name: str | FrictionLaw) -> FrictionLaw:
    """The friction law called ``name`` ('I' or 'II', also '1', '2', 'model II')."""
    if isinstance(name, FrictionLaw):
        return name
    key = str(name).strip().upper().removeprefix("MODEL").strip()
    key = {"1": "I", "2": "II"}.get(key, key)
    try:
        return LAWS[key]
    except KeyError:
        raise InputError(
            f"unknown model {name!r}; expected one of {', '.join(sorted(LAWS))}"
        ) from None


def _check_stiffness(k: float) -> None:
    if not (isinstance(k, int | float) and math.isfinite(k) and k > 0):
        raise InputError(f"stiffness k must be a positive finite number (N/m), got {k!r}")


def _trace_zero(law: FrictionLaw, tau: float, alpha: float) -> float:
    """Largest V~ > 0 where Tr J changes sign from + (below) to - (above), or NaN."""
    import numpy as np
    from scipy.optimize import brentq

    def trace(v):
        (a, _), (_, d) = law.jacobian(tau, alpha, v)
        return a + d

    grid = np.geomspace(1e-9, 1e3, 600)
    values = np.array([trace(v) for v in grid])
    sign_change = np.nonzero((values[:-1] > 0) & (values[1:] <= 0))[0]
    if sign_change.size == 0:
        return math.nan
    i = sign_change[-1]
    return brentq(trace, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-14)
