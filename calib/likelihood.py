"""Forward models of the measured quantities and the log-likelihood that scores them.

Kept apart, as in PINTS: :class:`CriticalVelocityModel` predicts V_c(k) from
parameters and knows nothing of data; :class:`VcProblem` binds it to validated
observations; :class:`VcLogLikelihood` scores parameter vectors (vectorised over
walkers) for the samplers, which see only a log-density.

Predictions per sweep direction (SPEC sections 5 and 7):

* raising V, the measured V_c is V_c(up): the last velocity with a stable stick-slip
  cycle, from the simulation (via the emulator table of
  :mod:`calib.simulate.emulator`, or directly);
* lowering V, it is V_c(down) = V_H, the Hopf point (closed form, eqs. 17, 25).

The closed-form ("analytic") stage of the estimators uses V_H for both directions,
as the paper does; for model II that is biased on upward data. Where a law has no
Hopf point at some k (k >= k_max) its boundary V_c(k) has reached zero, and 0 is
predicted there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.models import FrictionLaw, get_law

METHODS = ("analytic", "emulator", "simulation")


@dataclass(frozen=True)
class FixedParameters:
    """Parameters taken from the file headers (SI), with errors where stated."""

    load: float = 0.1
    beta: float = 6.0e4
    theta_m: float = 0.0
    theta_M: float = 1.0
    load_err: float | None = None
    beta_err: float | None = None
    theta_M_err: float | None = None


class CriticalVelocityModel:
    """V_c(k) of one friction law, vectorised over parameter sets and stiffnesses."""

    def __init__(self, law: str | FrictionLaw, method: str = "emulator"):
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.law = get_law(law)
        self.method = method
        self._emulator = None

    @property
    def emulator(self):
        if self._emulator is None:
            from calib.simulate.emulator import load_emulator

            self._emulator = load_emulator(self.law.name)
        return self._emulator

    def dimensionless(self, k, tau, alpha, load, beta, theta_m, theta_M):
        """(tau~, alpha~, velocity scale) with shape (n_params, n_k)."""
        k = np.asarray(k, float)[None, :]
        tau = np.asarray(tau, float).reshape(-1, 1)
        alpha = np.asarray(alpha, float).reshape(-1, 1)
        load = np.asarray(load, float).reshape(-1, 1)
        beta = np.asarray(beta, float).reshape(-1, 1)
        delta = (np.asarray(theta_M, float) - np.asarray(theta_m, float)).reshape(-1, 1)
        tau_nd = k * tau / (beta * delta)
        alpha_nd = load * delta ** (1.0 + self.law.exponent) * alpha / k
        scale = load * delta / beta
        return tau_nd, alpha_nd, scale

    def predict(self, k, up, tau, alpha, *, load, beta, theta_m=0.0, theta_M=1.0):
        """Predicted V_c (m/s), shape (n_params, n_k); ``up`` marks upward sweeps.

        Returns (prediction, outside) where ``outside`` counts predictions that used
        the emulator's edge values (0 for other methods).
        """
        tau_nd, alpha_nd, scale = self.dimensionless(k, tau, alpha, load, beta, theta_m, theta_M)
        up = np.broadcast_to(np.asarray(up, bool)[None, :], tau_nd.shape)
        from calib.simulate.emulator import hopf_velocity_nd

        vh = hopf_velocity_nd(self.law, tau_nd, alpha_nd)
        pred = vh.copy()
        outside = 0
        if self.method != "analytic" and up.any():
            if self.method == "emulator":
                vup, inside = self.emulator.critical_velocity_up(tau_nd[up], alpha_nd[up])
                outside = int(np.count_nonzero(~inside & np.isfinite(vup)))
            else:
                from calib.models import Dimensionless
                from calib.simulate.transitions import critical_velocity_up

                vup = np.array(
                    [
                        critical_velocity_up(
                            self.law, Dimensionless(float(t), float(a), 0.0, self.law.exponent)
                        )[0]
                        if np.isfinite(v)
                        else math.nan
                        for t, a, v in zip(tau_nd[up], alpha_nd[up], vh[up], strict=True)
                    ]
                )
            pred[up] = vup
        pred = np.where(np.isfinite(pred), pred, 0.0) * scale
        return pred, outside


@dataclass(frozen=True)
class VcObservations:
    """Critical velocities measured at stiffnesses (SI, read-only arrays)."""

    k: np.ndarray
    Vc: np.ndarray
    Vc_err: np.ndarray | None
    up: np.ndarray
    source: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return int(self.k.size)

    @classmethod
    def from_tables(cls, tables) -> VcObservations:
        """Concatenate loaded V_c tables (calib.io.VcTable)."""
        ks, vs, es, ups, src = [], [], [], [], []
        any_err = any(t.Vc_err is not None for t in tables)
        all_err = all(t.Vc_err is not None for t in tables)
        for t in tables:
            ks.append(np.asarray(t.k))
            vs.append(np.asarray(t.Vc))
            es.append(np.asarray(t.Vc_err) if t.Vc_err is not None else np.full(t.k.size, np.nan))
            ups.append(np.asarray([d != "down" for d in t.direction], bool))
            src.extend([str(t.path)] * t.k.size)
        err = np.concatenate(es) if all_err else None
        if any_err and not all_err:
            err = None
        arrays = [np.concatenate(ks), np.concatenate(vs), err, np.concatenate(ups)]
        for a in arrays:
            if a is not None:
                a.setflags(write=False)
        return cls(arrays[0], arrays[1], arrays[2], arrays[3], tuple(src))


@dataclass(frozen=True)
class ParameterLayout:
    """Names of the sampled parameters and how they map to physical ones.

    tau and alpha are sampled as log10 (a log-uniform prior is uniform there);
    ``noise`` (a relative error of V_c, when the files state none) as log10 too;
    load, beta and theta_M are sampled only when a header gives them an error.
    """

    names: tuple[str, ...]

    def index(self, name: str) -> int | None:
        return self.names.index(name) if name in self.names else None


class VcLogLikelihood:
    """Gaussian log-likelihood of V_c observations, vectorised over parameter vectors.

    ``x`` has shape (n, ndim) in the order of ``layout.names``. The error of each
    point is its stated Vc_err or, without one, ``noise * Vc`` with the relative
    noise scale a parameter. Impossible parameters give -inf; a NaN is a bug and
    propagates to the sampler, which raises.
    """

    def __init__(
        self,
        model: CriticalVelocityModel,
        data: VcObservations,
        fixed: FixedParameters,
        layout: ParameterLayout,
    ):
        self.model = model
        self.data = data
        self.fixed = fixed
        self.layout = layout
        self.outside = 0

    def physical(self, x: np.ndarray) -> dict[str, np.ndarray]:
        x = np.atleast_2d(np.asarray(x, float))
        lay, f = self.layout, self.fixed
        out = {
            "tau": 10.0 ** x[:, lay.index("log10_tau")],
            "alpha": 10.0 ** x[:, lay.index("log10_alpha")],
        }
        for name in ("load", "beta", "theta_M"):
            i = lay.index(name)
            out[name] = x[:, i] if i is not None else np.full(x.shape[0], getattr(f, name))
        i = lay.index("log10_noise")
        out["noise"] = 10.0 ** x[:, i] if i is not None else None
        return out

    def predict(self, x):
        p = self.physical(x)
        pred, outside = self.model.predict(
            self.data.k,
            self.data.up,
            p["tau"],
            p["alpha"],
            load=p["load"][:, None],
            beta=p["beta"][:, None],
            theta_m=self.fixed.theta_m,
            theta_M=p["theta_M"][:, None],
        )
        return pred, p, outside

    def __call__(self, x: np.ndarray) -> np.ndarray:
        single = np.ndim(x) == 1
        pred, p, outside = self.predict(x)
        self.outside += outside
        d = self.data
        if d.Vc_err is not None:
            sigma = np.broadcast_to(d.Vc_err[None, :], pred.shape)
        else:
            sigma = p["noise"][:, None] * d.Vc[None, :]
        r = (d.Vc[None, :] - pred) / sigma
        ll = -0.5 * np.sum(r * r, axis=1) - np.sum(np.log(sigma), axis=1)
        ll -= 0.5 * d.n * math.log(2.0 * math.pi)
        bad = p["theta_M"] <= self.fixed.theta_m
        ll = np.where(bad, -np.inf, ll)
        return float(ll[0]) if single else ll

    def chi2(self, x) -> float:
        """Chi-square of one parameter vector (with the noise scale it implies)."""
        pred, p, _ = self.predict(x)
        d = self.data
        sigma = d.Vc_err if d.Vc_err is not None else p["noise"][0] * d.Vc
        return float(np.sum(((d.Vc - pred[0]) / sigma) ** 2))


# ----------------------------------------------------------------------------------------
# stop-start tables in the posterior


@dataclass(frozen=True)
class StopStartObservations:
    """Stiction spikes (N) against stop time (s) at one stiffness k (N/m) and speed V (m/s)."""

    stop_time: np.ndarray
    spike: np.ndarray
    spike_err: np.ndarray | None
    k: float
    V: float

    @property
    def n(self) -> int:
        return int(self.stop_time.size)

    @classmethod
    def from_table(cls, table) -> StopStartObservations:
        k = np.unique(np.asarray(table.k))
        V = np.unique(np.asarray(table.V))
        if k.size != 1 or V.size != 1:
            raise ValueError("a stop-start table in the posterior needs one k and one V")
        err = None if table.spike_err is None else np.asarray(table.spike_err, float)
        return cls(
            np.asarray(table.stop_time, float),
            np.asarray(table.spike, float),
            err,
            float(k[0]),
            float(V[0]),
        )


class StopStartSurrogate:
    """Simulated spike heights on a grid over (log10 tau, log10 alpha), per stop time.

    The stop-start protocol is simulated (:func:`calib.simulate.protocols.stop_start`)
    at every node of a grid over a box in (log10 tau, log10 alpha) -- calib fit puts it
    around the V_c estimate, where the posterior is, since the onset is sharp in tau --
    with load, beta and theta held at the header values; outside the box the edge
    values are used (and counted); spikes in between come from cubic B-splines in the two
    coordinates (the compiled :func:`calib.simulate.kernel.bspline2d`). Building it
    costs (grid size) x (one protocol run per stop time); its error against direct
    simulation is reported by :meth:`check`.
    """

    def __init__(
        self,
        law,
        obs: StopStartObservations,
        fixed: FixedParameters,
        log_tau_range,
        log_alpha_range,
        shape=(61, 33),
    ):
        from scipy.ndimage import spline_filter

        from calib.models import FrictionParameters
        from calib.simulate.protocols import stop_start

        self.law = get_law(law)
        self.obs = obs
        self.fixed = fixed
        self.log_tau = np.linspace(*log_tau_range, shape[0])
        self.log_alpha = np.linspace(*log_alpha_range, shape[1])
        table = np.empty((shape[0], shape[1], obs.n))
        for i, lt in enumerate(self.log_tau):
            for j, la in enumerate(self.log_alpha):
                p = FrictionParameters(
                    tau=10**lt,
                    alpha=10**la,
                    load=fixed.load,
                    beta=fixed.beta,
                    theta_m=fixed.theta_m,
                    theta_M=fixed.theta_M,
                )
                table[i, j] = stop_start(self.law, p, obs.k, obs.V, obs.stop_time).spike
        self.table = table
        self.coefficients = [
            spline_filter(table[:, :, s], order=3, mode="mirror") for s in range(obs.n)
        ]

    def predict(self, log_tau, log_alpha) -> np.ndarray:
        """Spikes (N), shape (n_params, n_stops); edge values outside the grid."""
        from calib.simulate.kernel import bspline2d

        lt = np.clip(np.atleast_1d(np.asarray(log_tau, float)), self.log_tau[0], self.log_tau[-1])
        la = np.clip(
            np.atleast_1d(np.asarray(log_alpha, float)), self.log_alpha[0], self.log_alpha[-1]
        )
        i = (lt - self.log_tau[0]) / (self.log_tau[1] - self.log_tau[0])
        j = (la - self.log_alpha[0]) / (self.log_alpha[1] - self.log_alpha[0])
        return np.column_stack([bspline2d(c, i, j) for c in self.coefficients])

    def check(self, log_tau: float, log_alpha: float) -> float:
        """Largest |surrogate - direct simulation| at one point, relative to the largest
        measured spike."""
        from calib.models import FrictionParameters
        from calib.simulate.protocols import stop_start

        f = self.fixed
        p = FrictionParameters(
            tau=10**log_tau,
            alpha=10**log_alpha,
            load=f.load,
            beta=f.beta,
            theta_m=f.theta_m,
            theta_M=f.theta_M,
        )
        direct = stop_start(self.law, p, self.obs.k, self.obs.V, self.obs.stop_time).spike
        approx = self.predict(log_tau, log_alpha)[0]
        scale = max(float(np.max(np.abs(self.obs.spike))), 1e-300)
        return float(np.max(np.abs(approx - direct)) / scale)


class StopStartLogLikelihood:
    """Gaussian log-likelihood of spike heights with their stated errors (vectorised)."""

    def __init__(self, surrogate: StopStartSurrogate, layout: ParameterLayout):
        if surrogate.obs.spike_err is None:
            raise ValueError("stop-start data need spike_err to enter the posterior")
        self.surrogate = surrogate
        self.layout = layout
        self.outside = 0  # evaluations beyond the surrogate's box (edge values used)

    def __call__(self, x):
        x = np.atleast_2d(np.asarray(x, float))
        lay = self.layout
        sg = self.surrogate
        lt, la = x[:, lay.index("log10_tau")], x[:, lay.index("log10_alpha")]
        beyond = (lt < sg.log_tau[0]) | (lt > sg.log_tau[-1])
        beyond |= (la < sg.log_alpha[0]) | (la > sg.log_alpha[-1])
        self.outside += int(np.count_nonzero(beyond))
        pred = self.surrogate.predict(x[:, lay.index("log10_tau")], x[:, lay.index("log10_alpha")])
        obs = self.surrogate.obs
        r = (obs.spike[None, :] - pred) / obs.spike_err[None, :]
        return (
            -0.5 * np.sum(r * r, axis=1)
            - np.sum(np.log(obs.spike_err))
            - 0.5 * obs.n * math.log(2.0 * math.pi)
        )

    def chi2(self, x) -> float:
        x = np.atleast_2d(np.asarray(x, float))
        lay = self.layout
        pred = self.surrogate.predict(x[:, lay.index("log10_tau")], x[:, lay.index("log10_alpha")])
        obs = self.surrogate.obs
        return float(np.sum(((obs.spike - pred[0]) / obs.spike_err) ** 2))


class JointLogLikelihood:
    """Sum of independent parts (V_c tables, stop-start tables) sharing one parameter vector.

    ``vc`` is the V_c part (used for predictive bands); ``outside`` counts the V_c
    emulator's edge evaluations.
    """

    def __init__(self, vc: VcLogLikelihood, others: list):
        self.vc = vc
        self.parts = [vc, *others]

    @property
    def outside(self) -> int:
        return self.vc.outside

    @property
    def n_data(self) -> int:
        return self.vc.data.n + sum(p.surrogate.obs.n for p in self.parts[1:])

    def __call__(self, x):
        single = np.ndim(x) == 1
        total = sum(np.atleast_1d(p(x)) for p in self.parts)
        return float(total[0]) if single else total

    def chi2(self, x) -> float:
        return float(sum(p.chi2(x) for p in self.parts))
