"""Stop-start spikes: slide at V, stop for t_s, restart; the stiction spike against t_s.

The spike is the peak spring force after the restart minus the steady sliding force
(:func:`calib.simulation.protocols.stop_start`). Predictions come from the simulated
protocol, or from a surrogate: the protocol simulated on a grid over a box in the
law's two fitted coordinates, interpolated by cubic B-splines (the compiled
:func:`calib.analysis.interpolate.bspline2d`); outside the box the edge values are used.
The likelihood is Gaussian with the stated spike errors.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from calib.likelihood import gaussian_log_likelihood
from calib.observables.base import Observable


@dataclass(frozen=True)
class SpikeSurrogate:
    """Spikes (N) tabulated on a regular grid over two sampled coordinates."""

    names: tuple[str, str]
    axes: tuple[np.ndarray, np.ndarray]
    table: np.ndarray
    coefficients: tuple[np.ndarray, ...]

    def contains(self, x: np.ndarray) -> np.ndarray:
        (a0, a1), (b0, b1) = (self.axes[0][[0, -1]], self.axes[1][[0, -1]])
        return (x[:, 0] >= a0) & (x[:, 0] <= a1) & (x[:, 1] >= b0) & (x[:, 1] <= b1)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Spikes at coordinates ``x`` (n, 2), shape (n, n_stops); edge values outside."""
        from calib.analysis.interpolate import bspline2d

        ax, ay = self.axes
        lt = np.clip(x[:, 0], ax[0], ax[-1])
        la = np.clip(x[:, 1], ay[0], ay[-1])
        i = (lt - ax[0]) / (ax[1] - ax[0])
        j = (la - ay[0]) / (ay[1] - ay[0])
        return np.column_stack([bspline2d(c, i, j) for c in self.coefficients])


@dataclass(frozen=True, eq=False)
class StopStartSpikes(Observable):
    """Stiction spikes (N) against stop time (s) at one stiffness k (N/m) and speed V (m/s)."""

    stop_time: np.ndarray
    spike: np.ndarray
    spike_err: np.ndarray | None
    k: float
    V: float
    path: str = ""
    surrogate: SpikeSurrogate | None = None

    name: ClassVar[str] = "stop_start"
    label: ClassVar[str] = "stop-start spikes"

    @property
    def n(self) -> int:
        return int(self.stop_time.size)

    @property
    def description(self) -> str:
        return f"stop-start at k = {self.k:.4g} N/m"

    @classmethod
    def from_table(cls, table) -> StopStartSpikes:
        """From a loaded stop-start table with one k and one V."""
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
            str(getattr(table, "path", "")),
        )

    # ----- predictions ------------------------------------------------------------------
    def simulate(self, law, values: Mapping[str, float]) -> np.ndarray:
        """Spikes (N) by the simulated protocol for one parameter set (SI values)."""
        from calib.simulation.protocols import stop_start

        params = law.family_parameters(
            {
                k: float(np.ravel(v)[0])
                for k, v in values.items()
                if k in {s.name for s in law.specs}
            }
        )
        return stop_start(law, params, self.k, self.V, self.stop_time).spike

    def with_surrogate(self, law, fixed: Mapping[str, float], box, shape=(61, 33)):
        """A copy predicting from a surrogate over ``box`` = ((name, lo, hi), (name, lo, hi))
        in the law's sampled coordinates (log10 of log-scale parameters)."""
        from scipy.ndimage import spline_filter

        (n0, lo0, hi0), (n1, lo1, hi1) = box
        s0 = next(s for s in law.specs if s.sampled_name == n0)
        s1 = next(s for s in law.specs if s.sampled_name == n1)
        a0, a1 = np.linspace(lo0, hi0, shape[0]), np.linspace(lo1, hi1, shape[1])
        table = np.empty((shape[0], shape[1], self.n))
        for i, x0 in enumerate(a0):
            for j, x1 in enumerate(a1):
                vals = dict(fixed) | {s0.name: s0.from_sampled(x0), s1.name: s1.from_sampled(x1)}
                table[i, j] = self.simulate(law, vals)
        coefficients = tuple(
            spline_filter(table[:, :, s], order=3, mode="mirror") for s in range(self.n)
        )
        return replace(self, surrogate=SpikeSurrogate((n0, n1), (a0, a1), table, coefficients))

    def _coordinates(self, law, values) -> np.ndarray:
        sg = self.surrogate
        cols = []
        for name in sg.names:
            spec = next(s for s in law.specs if s.sampled_name == name)
            cols.append(spec.to_sampled(np.asarray(values[spec.name], float)))
        return np.column_stack(cols)

    def predict(self, law, values, stage: str) -> np.ndarray:
        if self.surrogate is not None:
            return self.surrogate.predict(self._coordinates(law, values))
        n_sets = np.size(next(iter(values.values())))
        return np.vstack(
            [
                self.simulate(
                    law, {k: np.ravel(v)[min(i, np.size(v) - 1)] for k, v in values.items()}
                )
                for i in range(n_sets)
            ]
        )

    def exact(self) -> StopStartSpikes:
        return self if self.surrogate is None else replace(self, surrogate=None)

    def surrogate_error(self, law, values) -> float:
        """Largest |surrogate - direct simulation| at one parameter set, relative to the
        largest measured spike (0 without a surrogate)."""
        if self.surrogate is None:
            return 0.0
        direct = self.simulate(law, values)
        approx = self.predict(law, {k: np.atleast_1d(v) for k, v in values.items()}, "")[0]
        scale = max(float(np.max(np.abs(self.spike))), 1e-300)
        return float(np.max(np.abs(approx - direct)) / scale)

    def diagnostics(self, law, values) -> dict:
        if self.surrogate is None:
            return {}
        beyond = ~self.surrogate.contains(self._coordinates(law, values))
        return {"stop_start_outside_box": int(np.count_nonzero(beyond))}

    # ----- likelihood -------------------------------------------------------------------
    def log_likelihood(self, law, values, stage: str) -> np.ndarray:
        if self.spike_err is None:
            raise ValueError("stop-start data need spike_err to enter the posterior")
        pred = self.predict(law, values, stage)
        return gaussian_log_likelihood(self.spike[None, :], pred, self.spike_err[None, :])

    def noise_scale(self):
        stated = self.spike_err is not None
        return (self.spike_err if stated else np.ones(self.n)), stated

    def residuals(self, law, values, stage: str):
        pred = self.predict(law, values, stage)
        scale, stated = self.noise_scale()
        return (self.spike[None, :] - pred) / scale[None, :], scale, stated

    def chi2(self, law, values, stage: str) -> float:
        r, _, _ = self.residuals(law, values, stage)
        return float(np.sum(r[0] ** 2))
