"""The dry rate-and-state family: Dieterich-Ruina laws of rock and gouge friction.

A law of this family is a friction coefficient with one or more state variables,

    mu = mu0 + a ln(v/v0) + sum_i b_i ln(v0 theta_i / (s Dc_i)),

(s = :attr:`RateStateLaw.theta_scale`: 1 for the aging, slip and Nagata laws, 2 for
PRZ), each state evolving by the law's own rate d theta_i/dt, on a spring-slider

    d f/dt = k (v_lp - v),      f = mu + eta v + mass dv/dt,

with f the spring force over the normal stress, k the stiffness over the normal stress
(1/m), eta the quasi-dynamic radiation damping (s/m) and mass the slider's mass per
unit normal load (s^2/m). With eta = mass = 0, f = mu: rsfmodel's formulation.

The state-rate contract
-----------------------
A law declares its state evolution once, in its own module, as a plain function of
five floats decorated with :func:`state_rate`::

    @state_rate
    def aging_rate(v, theta, Dc, extra, dmu_dt):
        return 1.0 / theta - v / Dc

* arguments: slider velocity ``v`` (m/s, >= 0: it is exactly 0 during a hold at an
  imposed velocity), state ``theta`` (s, > 0), ``Dc`` (m) of this state variable,
  ``extra``, a per-state number the law derives from its parameters
  (:meth:`RateStateLaw.state_extra`; Nagata's c/b_i, 0 for the others), and ``dmu_dt``,
  the rate of the friction coefficient (1/s; 0.0 unless the law sets
  ``uses_friction_rate = True``);
* it returns **d ln(theta)/dt = theta'/theta** (1/s). The engine integrates ln theta,
  so a law written in log form stays finite where theta' itself would overflow (the
  slip law's -(v/Dc) ln(v theta/Dc) needs no theta in front);
* it must be smooth, and for a law that uses ``dmu_dt`` it must be smooth in it:
  the engine solves the implicit relation between the friction rate and the state
  rates by secant steps (exact in one step when the rate is affine in ``dmu_dt``).

Optionally, the law gives the rate's partial derivatives too, for the forward
sensitivities of the engine (the exact Jacobian of least squares)::

    @aging_rate.derivative
    def aging_partials(v, theta, Dc, extra, dmu_dt, which):
        if which == 0:  # d/dv
            return -1.0 / Dc
        ...

``which`` counts the arguments from 0 (v, theta, Dc, extra, dmu_dt); the function
returns the plain partial d rate/d argument. A law without one still gets its
sensitivities: the engine then takes fourth-order central differences of the compiled
rate itself (:func:`calib.simulation.rsf_kernel._partial`; ~1e-12 relative, exact to
rounding for a rate affine in the argument).

The signature is fixed (:data:`STATE_RATE_SIGNATURE`). The function is compiled into
a numba ``cfunc`` the first time a simulation needs it (cached on disk, like every
kernel of calib), so importing a law costs no compilation and ``calib --help`` does
not import numba. The compiled engine (:mod:`calib.simulation.rate_state`) takes it
through a numba ``FunctionType`` argument: it is compiled once for every law, and a
fifth law needs only a new module with its rate and parameters.

Closed forms of the family (each law may override with its own):

* steady state: theta_ss = s Dc/v (:meth:`RateStateLaw.steady_state_theta`) and
  mu_ss = mu0 + (a - sum b_i) ln(v/v0) with the normalisation above;
* linear stability of steady sliding (Rice & Ruina 1983): the linearisation of each
  state rate at steady state, d ln theta_i/dt ~ -(v/Dc_i)(p_i dln theta_i +
  q_i dln v) + r_i d(dmu/dt) (:meth:`RateStateLaw.linearisation`; p = q = 1, r = 0
  for the aging, slip and PRZ laws), gives the stability matrix, the critical
  stiffness k_c and the period of the oscillation at k_c. For one state variable in
  closed form:

      k_c = [b q - p (a + eta v)] / (rho Dc) * (a + eta v rho + mass v^2 p/Dc)/(a + eta v rho),
      rho = 1 - r b,      omega^2 = k_c v^2 p/Dc / (a + eta v rho + mass v^2 p/Dc),

  which is (b - a)/Dc for the aging and slip laws without damping or mass, and
  (b - a)/Dc [1 + mass v^2/(a Dc)] with mass (Rice & Ruina 1983). Several state
  variables: the eigenvalues of the stability matrix, and k_c where the real part of
  the leading one crosses zero.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from calib.errors import InputError
from calib.laws.base import Display, FrictionLaw, ParameterSpec, PriorSpec

#: the fixed numba signature of a law's state rate: d ln(theta)/dt (1/s) from
#: (v m/s, theta s, Dc m, extra, dmu_dt 1/s)
STATE_RATE_SIGNATURE = "float64(float64, float64, float64, float64, float64)"

#: the numba signature of a rate's partial derivative: d rate/d argument ``which``
#: (0..4: v, theta, Dc, extra, dmu_dt) from the rate's five arguments and ``which``
PARTIALS_SIGNATURE = "float64(float64, float64, float64, float64, float64, int64)"

#: largest number of state variables a law instance may have
MAX_STATES = 8

_TINY = sys.float_info.min


class StateRate:
    """A law's state rate d ln(theta)/dt: the Python function and, on demand, its cfunc.

    Made by the :func:`state_rate` decorator. Calling the object calls the Python
    function (for closed forms and tests); :attr:`cfunc` is the compiled version the
    engine calls (compiled on first use with ``cache=True``).
    """

    def __init__(self, function: Callable[[float, float, float, float, float], float]):
        self.function = function
        self.__doc__ = function.__doc__
        self.__name__ = function.__name__
        self._cfunc = None
        #: the law's partial derivatives (:meth:`derivative`), or None
        self.partials: StateRatePartials | None = None

    def __call__(self, v, theta, Dc, extra, dmu_dt):
        return self.function(v, theta, Dc, extra, dmu_dt)

    def derivative(self, function) -> StateRatePartials:
        """Declare the rate's partial derivatives (a decorator; module docstring)."""
        import inspect

        names = list(inspect.signature(function).parameters)
        if len(names) != 6:
            raise TypeError(
                f"partial derivatives {function.__name__} must take (v, theta, Dc, extra, "
                f"dmu_dt, which), got ({', '.join(names)})"
            )
        self.partials = StateRatePartials(function)
        return self.partials

    @property
    def partials_address(self) -> int:
        """Address of the partials' cfunc, 0 when the law gives none (the engine's
        fallback then differentiates the rate numerically)."""
        return 0 if self.partials is None else self.partials.cfunc.address

    @property
    def cfunc(self):
        """The numba cfunc of signature :data:`STATE_RATE_SIGNATURE` (compiled once)."""
        if self._cfunc is None:
            from numba import cfunc

            # error_model="numpy": a division by zero gives inf, never a Python exception
            self._cfunc = cfunc(STATE_RATE_SIGNATURE, cache=True, error_model="numpy")(
                self.function
            )
        return self._cfunc

    def __repr__(self) -> str:
        return f"<state rate {self.function.__module__}.{self.__name__}>"


class StateRatePartials:
    """The partial derivatives of a state rate (:meth:`StateRate.derivative`): the Python
    function and, on demand, its cfunc of signature :data:`PARTIALS_SIGNATURE`."""

    def __init__(self, function):
        self.function = function
        self.__doc__ = function.__doc__
        self.__name__ = function.__name__
        self._cfunc = None

    def __call__(self, v, theta, Dc, extra, dmu_dt, which):
        return self.function(v, theta, Dc, extra, dmu_dt, which)

    @property
    def cfunc(self):
        if self._cfunc is None:
            from numba import cfunc

            self._cfunc = cfunc(PARTIALS_SIGNATURE, cache=True, error_model="numpy")(self.function)
        return self._cfunc


def state_rate(function) -> StateRate:
    """Declare a law's state rate d ln(theta)/dt (see the module docstring for the contract)."""
    import inspect

    names = list(inspect.signature(function).parameters)
    if len(names) != 5:
        raise TypeError(
            f"state rate {function.__name__} must take (v, theta, Dc, extra, dmu_dt), "
            f"got ({', '.join(names)})"
        )
    return StateRate(function)


# ----------------------------------------------------------------------------------------
# parameters (SI). Priors and search ranges are for laboratory data: rock and gouge in
# biaxial and rotary machines, velocity steps of 0.01-1000 um/s.

#: per-state parameter names, expanded to b2, Dc2, ... for further state variables
STATE_PARAMETERS = ("b", "Dc")

MU0 = ParameterSpec(
    "mu0",
    "dimensionless",
    "friction coefficient in steady sliding at the reference velocity v0",
    default=0.6,
    bounds=(0.0, 3.0),
    # every measured rock, gouge and mineral friction lies well inside [0, 1.5]
    prior=PriorSpec("uniform", 0.0, 1.5),
    search=(0.1, 1.2),
    symbol="mu0",
)
A = ParameterSpec(
    "a",
    "dimensionless",
    "direct-effect coefficient a",
    default=0.01,
    bounds=(1e-8, 1.0),
    scale="log",
    # a and b of rocks and gouges are 1e-4 to 0.03; a decade either side covers
    # polymers, salts and very weak effects, and a log scale treats decades alike
    prior=PriorSpec("log-uniform", 1e-5, 0.1),
    search=(1e-4, 0.05),
    symbol="a",
)
B = ParameterSpec(
    "b",
    "dimensionless",
    "evolution-effect coefficient b of state variable {i}",
    default=0.015,
    bounds=(1e-8, 1.0),
    scale="log",
    prior=PriorSpec("log-uniform", 1e-5, 0.1),
    search=(1e-4, 0.05),
    symbol="b",
)
DC = ParameterSpec(
    "Dc",
    "length",
    "critical slip distance Dc of state variable {i}",
    default=1e-5,
    bounds=(1e-10, 1.0),
    scale="log",
    # measured Dc run from ~1 um (bare surfaces) to hundreds of um (thick gouge)
    prior=PriorSpec("log-uniform", 1e-7, 1e-3),
    search=(3e-7, 3e-4),
    grid_points=13,
    symbol="Dc",
    display=Display("um", 1e6, label="Dc"),
    header_unit="um",
)
V0 = ParameterSpec(
    "v0",
    "velocity",
    "reference velocity v0 of the friction law",
    default=1e-6,
    bounds=(_TINY, math.inf),
    role="header",
    symbol="v0",
    display=Display("um/s", 1e6),
    header_unit="um/s",
)
K = ParameterSpec(
    "k",
    "inverse_length",
    "stiffness of the loading system over the normal stress",
    bounds=(_TINY, math.inf),
    role="header",
    scale="log",
    # used when k is fitted (calib fit --k free): 1e-5 to 100 1/um covers soft gouge
    # layers in biaxial machines to stiff SFA springs at low normal stress
    prior=PriorSpec("log-uniform", 1e1, 1e8),
    search=(1e2, 1e7),
    symbol="k",
    display=Display("1/um", 1e-6),
    header_unit="1/um",
)
ETA = ParameterSpec(
    "eta",
    "damping",
    "quasi-dynamic radiation damping over the normal stress (0: none)",
    default=0.0,
    bounds=(0.0, math.inf),
    role="header",
    sampleable=False,
    symbol="eta",
)
MASS = ParameterSpec(
    "mass",
    "inertia",
    "slider mass per unit normal load (0: quasi-static)",
    default=0.0,
    bounds=(0.0, math.inf),
    role="header",
    sampleable=False,
    symbol="m",
)

#: the parameters every law of the family has, one state variable
PARAMETERS = (MU0, A, B, DC, V0, K, ETA, MASS)


def _check_states(states) -> None:
    if isinstance(states, bool) or not isinstance(states, int | np.integer):
        raise InputError(f"states must be a whole number of state variables, got {states!r}")
    if not 1 <= states <= MAX_STATES:
        raise InputError(f"states must be between 1 and {MAX_STATES}, got {states}")


def _state_suffix(i: int) -> str:
    return "" if i == 0 else str(i + 1)


class RateStateLaw(FrictionLaw, abstract=True):
    """A dry rate-and-state law (module docstring) with ``states`` state variables.

    A concrete law sets ``name``, ``title``, ``equation``, ``state_rate`` (made by
    :func:`state_rate`) and, if they differ from the defaults, ``theta_scale``,
    ``uses_friction_rate`` and ``parameters`` (the family's plus its own, e.g.
    Nagata's c). Per-state parameters are named ``b``, ``Dc`` for the first state
    variable and ``b2``, ``Dc2``, ... for the next ones.
    """

    family = "rate-state"
    parameters = PARAMETERS
    observables = frozenset({"friction_record"})
    #: the law's d ln(theta)/dt (see the module docstring)
    state_rate: ClassVar[StateRate]
    #: s in the friction term b ln(v0 theta/(s Dc)) and in theta_ss = s Dc/v
    theta_scale: ClassVar[float] = 1.0
    #: whether the state rate depends on dmu/dt (the engine then solves for it)
    uses_friction_rate: ClassVar[bool] = False
    #: names of the per-state parameters in ``parameters``
    state_parameters: ClassVar[tuple[str, ...]] = STATE_PARAMETERS

    #: one instance per (class, states): get_law("aging") is get_law("aging", states=1)
    _instances: ClassVar[dict] = {}

    def __new__(cls, states: int = 1):
        _check_states(states)
        key = (cls, int(states))
        instance = RateStateLaw._instances.get(key)
        if instance is None:
            instance = RateStateLaw._instances[key] = super().__new__(cls)
        return instance

    def __init__(self, states: int = 1):
        self.states = int(states)
        self._specs = self._expand_specs()
        if self.states > 1:
            self.title = f"{type(self).title}, {self.states} state variables"

    @classmethod
    def _check_family(cls) -> list[str]:
        problems = []
        rate = getattr(cls, "state_rate", None)
        if not isinstance(rate, StateRate):
            problems.append(
                "class attribute 'state_rate' (a function decorated with "
                f"calib.laws.rate_state.state_rate) is missing or invalid, got {rate!r}"
            )
        s = getattr(cls, "theta_scale", None)
        if not (isinstance(s, int | float) and math.isfinite(s) and s > 0):
            problems.append(f"'theta_scale' must be a positive number, got {s!r}")
        if not isinstance(getattr(cls, "uses_friction_rate", None), bool):
            problems.append("'uses_friction_rate' must be True or False")
        names = [p.name for p in getattr(cls, "parameters", ())]
        required = (*STATE_PARAMETERS, "mu0", "a", "v0", "k", "eta", "mass")
        missing = [n for n in required if n not in names]
        if missing:
            problems.append(f"'parameters' lacks the family's {missing}")
        return problems

    # ----- keys and parameters -----------------------------------------------------------
    @property
    def key(self) -> str:
        """``aging`` for one state variable, ``aging-2sv`` for two."""
        return self.name if self.states == 1 else f"{self.name}-{self.states}sv"

    @classmethod
    def parse_key(cls, text: str) -> dict | None:
        """``"aging-2sv"`` -> ``{"states": 2}`` (None if ``text`` is not such a key)."""
        names = [cls.name, *cls.aliases]
        m = re.fullmatch(r"(.+?)-(\d+)\s*sv", text.strip().lower())
        if m and m.group(1) in [n.lower() for n in names]:
            return {"states": int(m.group(2))}
        return None

    def _expand_specs(self) -> tuple[ParameterSpec, ...]:
        out = []
        per_state = [s for s in self.parameters if s.name in self.state_parameters]
        for s in self.parameters:
            if s.name == self.state_parameters[0]:
                for i in range(self.states):
                    for p in per_state:
                        out.append(
                            p.renamed(
                                p.name + _state_suffix(i),
                                p.description.format(i=i + 1),
                            )
                        )
            elif s.name not in self.state_parameters:
                out.append(s)
        return tuple(out)

    @property
    def specs(self) -> tuple[ParameterSpec, ...]:
        return self._specs

    def state_name(self, base: str, i: int) -> str:
        """Name of per-state parameter ``base`` of state variable ``i`` (0-based): b, b2, ..."""
        return base + _state_suffix(i)

    def with_states(self, states: int) -> RateStateLaw:
        """The same law with ``states`` state variables (the registered instance)."""
        from calib.laws.registry import get_law

        return get_law(self.name, states=states)

    def state_values(self, values: Mapping[str, Any], base: str) -> list:
        """Per-state values of ``base`` (``b`` -> [b, b2, ...]) from ``values``."""
        return [values[self.state_name(base, i)] for i in range(self.states)]

    def _values(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Defaults filled in (arrays kept as arrays)."""
        return {**self.defaults(), **values}

    # ----- the law's own pieces (overridable) ----------------------------------------------
    def state_extra(self, values: Mapping[str, Any], i: int):
        """The ``extra`` argument of the state rate for state variable ``i`` (0 here)."""
        return np.zeros_like(np.asarray(values[self.state_name("b", i)], float))

    def state_extra_derivative(self, values: Mapping[str, Any], i: int, name: str):
        """d extra_i/d ``name`` (for the engine's sensitivities): 0 for the family's
        extra; for a law that overrides :meth:`state_extra` without this, central
        differences of it (relative step 1e-5; ~1e-10 relative for a smooth closed form)."""
        if type(self).state_extra is RateStateLaw.state_extra:
            return np.zeros_like(np.asarray(values[self.state_name("b", i)], float))
        x = np.asarray(values[name], float)
        h = 1e-5 * np.maximum(np.abs(x), 1e-12)
        up = self.state_extra({**values, name: x + h}, i)
        down = self.state_extra({**values, name: x - h}, i)
        return (np.asarray(up, float) - np.asarray(down, float)) / (2 * h)

    def steady_state_theta(self, values: Mapping[str, Any], V, i: int = 0):
        """theta_ss of state variable ``i`` at slip velocity V (m/s): s Dc_i/V (s)."""
        dc = np.asarray(values[self.state_name("Dc", i)], float)
        with np.errstate(divide="ignore"):
            return self.theta_scale * dc / np.asarray(V, float)

    def friction(self, values: Mapping[str, Any], v, thetas):
        """mu = mu0 + a ln(v/v0) + sum_i b_i ln(v0 theta_i/(s Dc_i)) (array-friendly)."""
        d = self._values(values)
        v0 = np.asarray(d["v0"], float)
        mu = np.asarray(d["mu0"], float) + np.asarray(d["a"], float) * np.log(
            np.asarray(v, float) / v0
        )
        for i in range(self.states):
            b = np.asarray(d[self.state_name("b", i)], float)
            dc = np.asarray(d[self.state_name("Dc", i)], float)
            mu = mu + b * np.log(v0 * np.asarray(thetas[i], float) / (self.theta_scale * dc))
        return mu

    def steady_friction(self, values: Mapping[str, Any], V):
        """mu_ss at slip velocity V (m/s, array-friendly), dimensionless."""
        d = self._values(values)
        thetas = [self.steady_state_theta(d, V, i) for i in range(self.states)]
        return self.friction(d, V, thetas)

    def healing_theta(self, values: Mapping[str, Any], theta0, v: float, t, i: int = 0):
        """theta_i(t) at a constant imposed slip velocity v, in closed form (s).

        Laws with a closed form override this; the family has none.
        """
        raise NotImplementedError(f"law {self.key} has no closed-form healing curve")

    # ----- linear stability ----------------------------------------------------------------
    def linearisation(self, values: Mapping[str, Any], V: float, i: int = 0):
        """(p, q, r) of state variable ``i`` at steady sliding at V (m/s):

            d ln theta_i/dt ~ -(V/Dc_i)(p dln theta_i + q dln v) + r d(dmu/dt).

        Numerical by default (central differences of the state rate); laws with a
        closed form override it.
        """
        d = self._values(values)
        dc = float(d[self.state_name("Dc", i)])
        extra = float(np.asarray(self.state_extra(d, i)))
        theta = float(self.steady_state_theta(d, V, i))
        lam = V / dc
        h = 1e-5
        rate = self.state_rate
        g_th = (
            rate(V, theta * math.exp(h), dc, extra, 0.0)
            - rate(V, theta * math.exp(-h), dc, extra, 0.0)
        ) / (2 * h)
        g_v = (
            rate(V * math.exp(h), theta, dc, extra, 0.0)
            - rate(V * math.exp(-h), theta, dc, extra, 0.0)
        ) / (2 * h)
        dmu = max(abs(lam), 1.0) * 1e-3
        g_d = (rate(V, theta, dc, extra, dmu) - rate(V, theta, dc, extra, -dmu)) / (2 * dmu)
        return -g_th / lam, -g_v / lam, g_d

    def stability_matrix(self, values: Mapping[str, Any], V: float, k: float) -> np.ndarray:
        """A with z' = A z for small perturbations of steady sliding at V (m/s), stiffness k (1/m).

        z = (dln v, dln theta_1, ...) in the quasi-static case, (df, dln v, dln theta_1,
        ...) with mass; rows from d f/dt = k (v_lp - v), f = mu + eta v + mass dv/dt and
        the linearised state rates (:meth:`linearisation`).
        """
        d = self._values(values)
        a, eta, m = float(d["a"]), float(d["eta"]), float(d["mass"])
        n = self.states
        b = np.array([float(x) for x in self.state_values(d, "b")])
        lam = np.array([V / float(x) for x in self.state_values(d, "Dc")])
        pqr = np.array([self.linearisation(d, V, i) for i in range(n)])
        p, q, r = pqr[:, 0], pqr[:, 1], pqr[:, 2]
        off = 1 if m > 0 else 0
        size = n + 1 + off
        M = np.zeros((size, size))
        Kmat = np.zeros((size, size))
        u = off  # index of dln v
        if m > 0:
            # df' = -k V du;   m V du' = df - (a du + sum b dy) - eta V du
            M[0, 0] = 1.0
            Kmat[0, u] = -k * V
            M[u, u] = m * V
            Kmat[u, 0] = 1.0
            Kmat[u, u] = -a - eta * V
            Kmat[u, u + 1 :] = -b
        else:
            # (a + eta V) du' + sum b dy' = -k V du
            M[u, u] = a + eta * V
            M[u, u + 1 :] = b
            Kmat[u, u] = -k * V
        for i in range(n):
            row = u + 1 + i
            # dy_i' - r_i (a du' + sum_j b_j dy_j') = -lam_i (p_i dy_i + q_i du)
            M[row, row] = 1.0
            M[row, u] -= r[i] * a
            M[row, u + 1 :] -= r[i] * b
            Kmat[row, row] = -lam[i] * p[i]
            Kmat[row, u] = -lam[i] * q[i]
        return np.linalg.solve(M, Kmat)

    def stability_eigenvalues(self, values: Mapping[str, Any], V: float, k: float) -> np.ndarray:
        """Eigenvalues (1/s) of :meth:`stability_matrix`, leading (largest real part) first."""
        ev = np.linalg.eigvals(self.stability_matrix(values, V, k))
        return ev[np.argsort(-ev.real, kind="stable")]

    def critical_stiffness(self, values: Mapping[str, Any], V: float | None = None) -> float:
        """k_c (1/m): steady sliding at V (default v0) is stable for k > k_c.

        One state variable: the closed form of the module docstring. Several: the
        largest k where the real part of the leading eigenvalue of the stability
        matrix crosses zero (:func:`critical_stiffness_numeric`). 0 when steady sliding
        is stable at every stiffness.
        """
        d = self._values(values)
        V = float(d["v0"] if V is None else V)
        if self.states == 1:
            return self._one_state_boundary(d, V)[0]
        return critical_stiffness_numeric(self, d, V)

    def boundary_period(self, values: Mapping[str, Any], V: float | None = None) -> float:
        """Period (s) of the oscillation of steady sliding at V when k = k_c (NaN if k_c = 0)."""
        d = self._values(values)
        V = float(d["v0"] if V is None else V)
        if self.states == 1:
            return self._one_state_boundary(d, V)[1]
        kc = critical_stiffness_numeric(self, d, V)
        if not kc > 0:
            return math.nan
        lead = self.stability_eigenvalues(d, V, kc)[0]
        return 2.0 * math.pi / abs(lead.imag) if lead.imag != 0 else math.nan

    def _one_state_boundary(self, d: Mapping[str, Any], V: float) -> tuple[float, float]:
        a, b, dc = float(d["a"]), float(d["b"]), float(d["Dc"])
        eta, m = float(d["eta"]), float(d["mass"])
        p, q, r = self.linearisation(d, V, 0)
        rho = 1.0 - r * b
        lam = V / dc
        weakening = b * q - p * (a + eta * V)
        if not weakening > 0:
            return 0.0, math.nan
        inertia = m * V * lam * p
        kc = weakening / (rho * dc) * (a + eta * V * rho + inertia) / (a + eta * V * rho)
        omega2 = kc * V * lam * p / (a + eta * V * rho + inertia)
        return kc, 2.0 * math.pi / math.sqrt(omega2)


def critical_stiffness_numeric(law: RateStateLaw, values: Mapping[str, Any], V: float) -> float:
    """Largest k (1/m) at which the leading eigenvalue of the stability matrix changes sign.

    The real part is scanned on a log grid of k around the one-state estimates, then the
    last change from unstable (below) to stable (above) is refined by Brent's method.
    """
    from scipy.optimize import brentq

    d = law._values(values)

    def growth(log_k):
        return float(law.stability_eigenvalues(d, V, 10.0**log_k)[0].real)

    scale = max(float(x) for x in law.state_values(d, "b")) / min(
        float(x) for x in law.state_values(d, "Dc")
    )
    mass_scale = 1.0 + float(d["mass"]) * V * V / (
        float(d["a"]) * min(float(x) for x in law.state_values(d, "Dc"))
    )
    centre = math.log10(scale * mass_scale * law.states)
    grid = np.linspace(centre - 12.0, centre + 4.0, 321)
    g = np.array([growth(x) for x in grid])
    unstable = g > 0
    if not unstable.any():
        return 0.0
    last = int(np.nonzero(unstable)[0][-1])
    if last == grid.size - 1:
        return math.inf
    root = brentq(growth, grid[last], grid[last + 1], xtol=1e-14, rtol=1e-13)
    return 10.0**root
