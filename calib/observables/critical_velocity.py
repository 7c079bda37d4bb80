"""Critical velocities V_c(k): where steady sliding turns into stick slip.

V_c(up), raising V, is the first velocity at which the block no longer resticks; V_c(down),
lowering V, the first at which perturbations of steady sliding grow (Batista & Carlson,
Phys. Rev. E 58, 4985 (1998), Fig. 3 caption and Sec. IV). In model II they differ:
V_c(down) = V_H < V_c(up), and fitting eq. (25) to V_c(up) data biases the estimates
(measured on a synthetic model II table: tau 36 % low).

Predictions per sweep direction:

* raising V, the measured V_c is V_c(up): the last velocity with a stable stick-slip
  cycle, from the simulation (the emulator table of :mod:`calib.analysis.emulator`
  where the law has one and the point lies on it, direct simulation otherwise);
* lowering V, it is V_c(down) = V_H, the Hopf point (the law's closed form).

The ``analytic`` stage uses V_H for both directions, as the paper does; for model II
that is biased on upward data. Where a law has no Hopf point at some k (k >= k_max)
its boundary V_c(k) has reached zero, and 0 is predicted there.

The likelihood is Gaussian with the stated errors, or with a relative error
``noise * V_c`` (a nuisance parameter, log-uniform) when the files state none.

A transition found in a stepped sweep is interval-censored: it is known to lie between
two drive velocities, (V_lo, V_hi] (the ``Vc_lo``, ``Vc_hi`` columns that ``calib
extract`` writes). Such a row scores P(V_lo < V_c <= V_hi) under the model, with a
relative measurement error ``noise * V_c`` of the velocities (the nuisance parameter);
it is not a Gaussian at either end of the bracket. Least squares, which need a point,
use the bracket's midpoint with its uniform error (V_hi - V_lo)/sqrt(12).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from calib.laws.base import ParameterSpec, PriorSpec
from calib.likelihood import (
    LOG_2PI,
    gaussian_log_likelihood,
    interval_log_likelihood,
    log_interval_probability,
)
from calib.observables.base import Observable, Pointwise

#: relative error of V_c when the files state none (a nuisance parameter)
NOISE = ParameterSpec(
    "noise",
    "dimensionless",
    "relative error of V_c (the files state none)",
    bounds=(0.0, math.inf),
    scale="log",
    prior=PriorSpec("log-uniform", 1e-3, 1.0),
    symbol="s_rel",
)
#: every nuisance parameter an observable of this module may estimate
NUISANCES = (NOISE,)

#: how V_c(up) is predicted at the simulation stage
UP_METHODS = ("emulator", "direct")
#: tolerance of a direct V_c(up), relative to V_H (a tiny fraction of any V_c error)
DIRECT_TOL = 1e-4


@dataclass(frozen=True, eq=False)
class CriticalVelocities(Observable):
    """Critical velocities ``Vc`` (m/s) measured at stiffnesses ``k`` (N/m).

    ``up`` marks points found raising V; ``Vc_err`` are stated errors (m/s) or None;
    ``Vc_lo``, ``Vc_hi`` (m/s) bracket interval-censored rows (NaN in other rows), or
    None; ``up_method`` is how V_c(up) is simulated: 'emulator' (the table, with direct
    simulation where a point is off it) or 'direct'.
    """

    k: np.ndarray
    Vc: np.ndarray
    Vc_err: np.ndarray | None
    up: np.ndarray
    source: tuple[str, ...] = ()
    up_method: str = "emulator"
    Vc_lo: np.ndarray | None = None
    Vc_hi: np.ndarray | None = None

    name: ClassVar[str] = "critical_velocity"
    label: ClassVar[str] = "critical velocities"

    def __post_init__(self):
        if self.up_method not in UP_METHODS:
            raise ValueError(f"up_method must be one of {UP_METHODS}, got {self.up_method!r}")
        for a in (self.k, self.Vc, self.Vc_err, self.up, self.Vc_lo, self.Vc_hi):
            if a is not None:
                a.setflags(write=False)

    @property
    def n(self) -> int:
        return int(self.k.size)

    @property
    def censored(self) -> np.ndarray:
        """Rows known only by their bracket (Vc_lo, Vc_hi]."""
        if self.Vc_lo is None or self.Vc_hi is None:
            return np.zeros(self.n, bool)
        return np.isfinite(self.Vc_lo) & np.isfinite(self.Vc_hi)

    @property
    def description(self) -> str:
        n = int(np.count_nonzero(self.censored))
        return self.label + (f" ({n} interval-censored)" if n else "")

    @classmethod
    def from_tables(cls, tables, up_method: str = "emulator") -> CriticalVelocities:
        """Concatenate loaded V_c tables (:class:`calib.io.VcTable`)."""
        ks, vs, es, ups, src, los, his = [], [], [], [], [], [], []
        all_err = all(t.Vc_err is not None for t in tables)
        any_bracket = any(getattr(t, "Vc_lo", None) is not None for t in tables)
        for t in tables:
            nan = np.full(t.k.size, np.nan)
            ks.append(np.asarray(t.k, float))
            vs.append(np.asarray(t.Vc, float))
            es.append(np.asarray(t.Vc_err, float) if t.Vc_err is not None else nan)
            ups.append(np.asarray([d != "down" for d in t.direction], bool))
            src.extend([str(t.path)] * t.k.size)
            lo, hi = getattr(t, "Vc_lo", None), getattr(t, "Vc_hi", None)
            los.append(np.asarray(lo, float) if lo is not None else nan)
            his.append(np.asarray(hi, float) if hi is not None else nan)
        err = np.concatenate(es) if all_err else None
        return cls(
            np.concatenate(ks),
            np.concatenate(vs),
            err,
            np.concatenate(ups),
            tuple(src),
            up_method,
            np.concatenate(los) if any_bracket else None,
            np.concatenate(his) if any_bracket else None,
        )

    def at(self, k, up, up_method: str | None = None) -> CriticalVelocities:
        """The same observable at other stiffnesses (for predictive bands); no data."""
        k = np.asarray(k, float)
        return CriticalVelocities(
            k,
            np.ones_like(k),
            None,
            np.broadcast_to(np.asarray(up, bool), k.shape).copy(),
            (),
            up_method or self.up_method,
        )

    def exact(self) -> CriticalVelocities:
        from dataclasses import replace

        return self if self.up_method == "direct" else replace(self, up_method="direct")

    def nuisance(self) -> tuple[ParameterSpec, ...]:
        """The relative error of V_c, when the files state none or rows are censored (the
        bracket rows need the velocities' measurement error)."""
        return () if self.Vc_err is not None and not self.censored.any() else (NOISE,)

    # ----- predictions ------------------------------------------------------------------
    def _dimensionless(self, law, values):
        return law.dimensionless_arrays(
            self.k,
            values["tau"],
            values["alpha"],
            np.asarray(values["load"])[:, None],
            np.asarray(values["beta"])[:, None],
            np.asarray(values["theta_m"])[:, None],
            np.asarray(values["theta_M"])[:, None],
        )

    def predict(self, law, values: Mapping[str, np.ndarray], stage: str) -> np.ndarray:
        """Predicted V_c (m/s), shape (n_sets, n)."""
        tau_nd, alpha_nd, scale = self._dimensionless(law, values)
        up = np.broadcast_to(np.asarray(self.up, bool)[None, :], tau_nd.shape)
        vh = law.hopf_velocity(tau_nd, alpha_nd)
        pred = np.array(vh, float, copy=True)
        if stage != "analytic" and up.any():
            pred[up] = self._up_nd(law, tau_nd[up], alpha_nd[up], vh[up])
        return np.where(np.isfinite(pred), pred, 0.0) * scale

    def _up_nd(self, law, tau, alpha, vh):
        """V~_c(up) at dimensionless points: V_H for a law without hysteresis; else the
        emulator where its table covers a point and direct simulation where it does not
        (never an extrapolated edge value)."""
        from calib.analysis.emulator import load_emulator

        if not law.hysteretic:
            return vh
        emulator = load_emulator(law) if self.up_method == "emulator" else None
        if emulator is not None:
            vup, inside = emulator.critical_velocity_up(tau, alpha)
            off = ~inside & np.isfinite(vup)
        else:
            vup = np.full(tau.shape, np.nan)
            off = np.isfinite(vh)
        if off.any():
            vup = np.array(vup, copy=True)
            vup[off] = direct_critical_velocity_up(law, tau[off], alpha[off])
        return vup

    def diagnostics(self, law, values) -> dict:
        """How many upward predictions at ``values`` lie off the emulator's table."""
        from calib.analysis.emulator import load_emulator

        emulator = load_emulator(law) if self.up_method == "emulator" else None
        if emulator is None or not self.up.any() or not law.hysteretic:
            return {"emulator_points_outside_table": 0}
        tau_nd, alpha_nd, _ = self._dimensionless(law, values)
        up = np.broadcast_to(self.up[None, :], tau_nd.shape)
        vup, inside = emulator.critical_velocity_up(tau_nd[up], alpha_nd[up])
        return {"emulator_points_outside_table": int(np.count_nonzero(~inside & np.isfinite(vup)))}

    # ----- likelihood -------------------------------------------------------------------
    def _sigma(self, values, shape):
        """The Gaussian error of point rows: stated, or the relative noise times V_c."""
        if self.Vc_err is not None:
            return np.broadcast_to(self.Vc_err[None, :], shape)
        return np.asarray(values["noise"])[:, None] * self.Vc[None, :]

    def log_likelihood(self, law, values, stage: str) -> np.ndarray:
        pred = self.predict(law, values, stage)
        censored = self.censored
        if not censored.any():
            return gaussian_log_likelihood(self.Vc[None, :], pred, self._sigma(values, pred.shape))
        point = ~censored
        total = np.zeros(pred.shape[0])
        if point.any():
            sigma = self._sigma(values, pred.shape)[:, point]
            total = gaussian_log_likelihood(self.Vc[None, point], pred[:, point], sigma)
        p = pred[:, censored]
        sigma = np.asarray(values["noise"])[:, None] * np.maximum(p, 1e-300)
        return total + interval_log_likelihood(
            self.Vc_lo[None, censored], self.Vc_hi[None, censored], p, sigma
        )

    def pointwise(self, law, values, stage: str) -> Pointwise:
        """Each point's ln L (Gaussian, or the interval probability of a censored point)."""
        pred = self.predict(law, values, stage)
        sigma = np.array(self._sigma(values, pred.shape), dtype=float)
        terms = np.empty(pred.shape)
        point, censored = ~self.censored, self.censored
        r = (self.Vc[None, point] - pred[:, point]) / sigma[:, point]
        terms[:, point] = -0.5 * r * r - np.log(sigma[:, point]) - 0.5 * LOG_2PI
        if censored.any():
            p = pred[:, censored]
            sigma[:, censored] = np.asarray(values["noise"])[:, None] * np.maximum(p, 1e-300)
            terms[:, censored] = log_interval_probability(
                self.Vc_lo[None, censored], self.Vc_hi[None, censored], p, sigma[:, censored]
            )
        return Pointwise(terms, pred, sigma, np.asarray(self.Vc, float))

    has_closed_form: ClassVar[bool] = True

    noise_label = "relative noise of V_c fitted from the residuals"

    def noise_scale(self):
        return (self.Vc_err, True) if self.Vc_err is not None else (self.Vc, False)

    def residuals(self, law, values, stage: str):
        pred = self.predict(law, values, stage)
        scale, stated = self.noise_scale()
        return (self.Vc[None, :] - pred) / scale[None, :], scale, stated

    def identifiability(self, law) -> list[str]:
        if np.unique(self.k).size < 2:
            return [
                "all critical velocities are at one stiffness: at least 2 stiffnesses are "
                f"needed (3 or more to judge the fit) to identify law {law.key} from V_c(k)"
            ]
        return []

    def flags(self, law, values, stage: str) -> list[str]:
        pred = self.predict(law, values, stage)[0]
        return [
            f"k = {k:.4g} N/m is at or above this fit's k_max: law {law.key} predicts no stick "
            "slip there (V_c = 0)"
            for k, v in zip(self.k, pred, strict=True)
            if v <= 0
        ]

    def chi2(self, law, values, stage: str) -> float:
        pred = self.predict(law, values, stage)[0]
        sigma = self.Vc_err if self.Vc_err is not None else float(values["noise"][0]) * self.Vc
        return float(np.sum(((self.Vc - pred) / sigma) ** 2))


def direct_critical_velocity_up(law, tau, alpha) -> np.ndarray:
    """V~_c(up) by the fast return-map method at each dimensionless (tau~, alpha~)."""
    from calib.analysis.transitions import FAST_VC_TOL, critical_velocity_up
    from calib.laws import Dimensionless

    out = np.full(np.shape(tau), np.nan)
    for i, (t, a) in enumerate(zip(np.ravel(tau), np.ravel(alpha), strict=True)):
        vh = law.hopf_velocity(t, a)
        if vh > 0:
            # a tolerance relative to V_H (the fast method's default is absolute in V~)
            out.flat[i] = critical_velocity_up(
                law,
                Dimensionless(float(t), float(a), 0.0, float(law.exponent)),
                tol=min(FAST_VC_TOL, DIRECT_TOL * float(vh)),
            )[0]
    return out
