"""Stop-start spikes: slide at V, stop for t_s, restart; the stiction spike against t_s.

The spike is the peak spring force after the restart minus the steady sliding force
(:func:`calib.simulation.protocols.stop_start`). Predictions come from the simulated
protocol (one compiled call per parameter set, ~0.2 ms for 16 stops), or from a
surrogate that follows the onset of the spike.

Why a surrogate must follow the onset. The spike curve has two branches that meet at
a stop time t_c (:func:`calib.simulation.protocols.stop_start_onset`): shorter stops
leave the block sliding through the restart, longer ones let it stick first. The curve
is continuous at t_c, but on both sides it changes like ln(1 + |w|/eps) with
w = ln(t_s/t_c) and eps ~ 1e-6: at the shipped hexadecane parameters it climbs from
11 to 21.7 mN within 0.8 % of t_c. At a fixed stop time, as tau moves t_c across it,
the spike therefore jumps, and a table in (tau, alpha) at fixed stop times is off by
several % of the spike between its nodes, whatever its spacing. In the coordinates
(the law's two sampled parameters, branch, sigma(|w|)) the curve is smooth:
sigma = a ln(1 + |w|/eps) + b |w| is logarithmic close to the onset and linear in
ln t_s far from it. The surrogate tabulates ln t_c on the parameter grid and the spike
on each branch on the (parameter, sigma) grid, all simulated, and interpolates with
not-a-knot cubic tensor splines. Tables are tiered: a fine one over the posterior
region and a coarser one over the whole prior box; a point outside both takes the
edge values (and is counted in :meth:`StopStartSpikes.diagnostics`).
The likelihood is Gaussian with the stated spike errors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from calib.likelihood import LOG_2PI, gaussian_log_likelihood
from calib.observables.base import Observable, Pointwise

#: the onset coordinate: sigma(|w|) = A ln(1 + |w|/EPS) + B |w|, w = ln(t_s/t_c), with
#: nodes at sigma = 0, 1, 2, ... (A nodes per e-fold close to the onset, B per unit of
#: ln t_s far from it). Measured on the hexadecane table: with (A, B) = (3, 8) instead,
#: the largest error between nodes does not change (the parameter spacing sets it);
#: with (1, 2) it grows 6-fold
ONSET_EPS = 1e-7
ONSET_PER_EFOLD = 1.5
ONSET_PER_UNIT = 3.0
#: beyond the data's range of w, on each side (units of ln t_s)
ONSET_MARGIN = 0.5
#: integrator tolerance of the surrogate's simulations (tables and the cells simulated
#: directly; :meth:`StopStartSpikes.exact` keeps the default 1e-9): measured, spikes
#: within 5e-6 mN of rtol = 1e-10 (the noise of the shipped table is 0.47 mN), 4x faster
FAST_RTOL = 1e-7
#: a table cell is simulated directly when the error of ln L at its centre exceeds
#: both of these (nats; fraction of the centre's drop below the best ln L)
CELL_TOLERANCE_NATS = 0.05
CELL_TOLERANCE_RELATIVE = 0.01


def onset_sigma(w_abs, per_efold: float = ONSET_PER_EFOLD, per_unit: float = ONSET_PER_UNIT):
    """The surrogate's stop-time coordinate sigma(|w|), w = ln(t_s/t_c) (module docstring)."""
    return per_efold * np.log1p(np.asarray(w_abs, float) / ONSET_EPS) + per_unit * w_abs


def onset_w(sigma, per_efold: float = ONSET_PER_EFOLD, per_unit: float = ONSET_PER_UNIT):
    """Inverse of :func:`onset_sigma`: |w| >= 0 at sigma >= 0 (safeguarded Newton from
    sigma/per_unit, which lies above the root; the function is concave)."""
    sigma = np.asarray(sigma, float)
    w = sigma / per_unit
    for _ in range(200):
        g = onset_sigma(w, per_efold, per_unit) - sigma
        step = g / (per_efold / (ONSET_EPS + w) + per_unit)
        w = np.maximum(w - step, 0.5 * w)
        if np.all(np.abs(step) <= 1e-14 * (w + ONSET_EPS)):
            break
    return w


@dataclass(frozen=True)
class TensorSpline:
    """A not-a-knot cubic tensor-product spline through values on a grid (2 or 3 axes),
    evaluated by the compiled :func:`calib.analysis.interpolate.tensor_spline2` / ``3``
    (points are clipped to the grid)."""

    knots: tuple[np.ndarray, ...]
    coefficients: np.ndarray

    @classmethod
    def through(cls, axes, values) -> TensorSpline:
        from scipy.interpolate import make_interp_spline

        c = np.asarray(values, float)
        knots = []
        for axis, nodes in enumerate(axes):
            s = make_interp_spline(nodes, c, k=3, axis=axis)
            knots.append(np.ascontiguousarray(s.t))
            c = np.moveaxis(s.c, 0, axis)
        return cls(tuple(knots), np.ascontiguousarray(c))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        from calib.analysis.interpolate import tensor_spline2, tensor_spline3

        x = np.ascontiguousarray(x, dtype=float)
        if len(self.knots) == 2:
            return tensor_spline2(*self.knots, self.coefficients, x)
        return tensor_spline3(*self.knots, self.coefficients, x)


@dataclass(frozen=True)
class SpikeTable:
    """Spikes (N) simulated on a grid over two sampled coordinates, in onset coordinates.

    ``onset`` holds ln t_c (t_c in s) at the nodes, ``left``/``right`` the spike on the
    sliding/sticking branch at the nodes of (coordinate 0, coordinate 1, sigma), sigma
    = 0, 1, ... from the onset outwards. ``order`` 3 interpolates by not-a-knot cubic
    tensor splines (``splines``: ln t_c, left, right); ``order`` 1 multilinearly, which
    never leaves the range of the nodes around a point (for coarse tables that span
    regime boundaries, where a cubic rings).
    """

    names: tuple[str, str]
    axes: tuple[np.ndarray, np.ndarray]
    onset: np.ndarray
    left: np.ndarray
    right: np.ndarray
    order: int = 3
    per_efold: float = ONSET_PER_EFOLD
    per_unit: float = ONSET_PER_UNIT
    splines: tuple[TensorSpline, ...] = ()
    #: cells (n0 - 1, n1 - 1) where the cubic was measured unreliable and the
    #: multilinear interpolation is used (``linear``) or, unreliable too, the points are
    #: simulated directly (``bad``); see :meth:`StopStartSpikes._unreliable_cells`
    bad: np.ndarray | None = None
    linear: np.ndarray | None = None

    def __post_init__(self):
        if self.order == 3 and not self.splines:
            sig_l = np.arange(self.left.shape[2], dtype=float)
            sig_r = np.arange(self.right.shape[2], dtype=float)
            splines = (
                TensorSpline.through(self.axes, self.onset),
                TensorSpline.through((*self.axes, sig_l), self.left),
                TensorSpline.through((*self.axes, sig_r), self.right),
            )
            object.__setattr__(self, "splines", splines)

    def contains(self, x: np.ndarray) -> np.ndarray:
        a, b = self.axes
        return (x[:, 0] >= a[0]) & (x[:, 0] <= a[-1]) & (x[:, 1] >= b[0]) & (x[:, 1] <= b[-1])

    def cells(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices (i, j) of the grid cells holding points ``x`` (clipped to the grid)."""
        out = []
        for k, a in enumerate(self.axes):
            u = (x[:, k] - a[0]) / (a[1] - a[0])
            out.append(np.clip(np.floor(u), 0, a.size - 2).astype(np.int64))
        return out[0], out[1]

    def unreliable(self, x: np.ndarray) -> np.ndarray:
        """Whether points ``x`` fall in cells measured unreliable."""
        if self.bad is None or not self.bad.any():
            return np.zeros(x.shape[0], dtype=bool)
        i, j = self.cells(x)
        return self.bad[i, j]

    def predict(self, x: np.ndarray, log_stop_time: np.ndarray) -> np.ndarray:
        """Spikes (N) at coordinates ``x`` (n, 2) and ln stop times, shape (n, n_stops);
        edge values outside the grid (one compiled call,
        :func:`calib.analysis.interpolate.onset_spline` or ``onset_linear``)."""
        out = self._interpolate(x, log_stop_time, self.order)
        if self.order == 3 and self.linear is not None and self.linear.any():
            i, j = self.cells(x)
            sel = self.linear[i, j]
            if sel.any():
                out[sel] = self._interpolate(x[sel], log_stop_time, 1)
        return out

    def _interpolate(self, x, log_stop_time, order: int) -> np.ndarray:
        from calib.analysis.interpolate import onset_linear, onset_spline

        x = np.ascontiguousarray(x, dtype=float)
        log_stop_time = np.ascontiguousarray(log_stop_time, dtype=float)
        if order == 1:
            (a0, a1) = self.axes
            return onset_linear(
                a0[0],
                a0[1] - a0[0],
                a1[0],
                a1[1] - a1[0],
                self.onset,
                self.left,
                self.right,
                x,
                log_stop_time,
                ONSET_EPS,
                self.per_efold,
                self.per_unit,
            )
        onset, left, right = self.splines
        return onset_spline(
            *onset.knots,
            onset.coefficients,
            left.knots[2],
            left.coefficients,
            right.knots[2],
            right.coefficients,
            x,
            log_stop_time,
            ONSET_EPS,
            self.per_efold,
            self.per_unit,
        )


@dataclass(frozen=True)
class SpikeSurrogate:
    """Tiered spike tables: the first table that contains a point predicts there."""

    tables: tuple[SpikeTable, ...]

    @property
    def names(self) -> tuple[str, str]:
        return self.tables[0].names

    def contains(self, x: np.ndarray) -> np.ndarray:
        inside = np.zeros(x.shape[0], dtype=bool)
        for t in self.tables:
            inside |= t.contains(x)
        return inside

    def table_of(self, x: np.ndarray) -> np.ndarray:
        """Index of the table that predicts at each point (the last, by its edge values,
        for points outside every table)."""
        which = np.full(x.shape[0], len(self.tables) - 1)
        for k in range(len(self.tables) - 1, -1, -1):
            which[self.tables[k].contains(x)] = k
        return which

    def unreliable(self, x: np.ndarray) -> np.ndarray:
        """Whether points ``x`` fall in a cell that their table measured unreliable."""
        which = self.table_of(x)
        out = np.zeros(x.shape[0], dtype=bool)
        for k, t in enumerate(self.tables):
            sel = which == k
            if np.any(sel):
                out[sel] = t.unreliable(x[sel])
        return out

    def predict(self, x: np.ndarray, log_stop_time: np.ndarray) -> np.ndarray:
        return self.predict_flagged(x, log_stop_time)[0]

    def predict_flagged(self, x: np.ndarray, log_stop_time: np.ndarray):
        """(spikes (n, n_stops), whether each point lies in a cell measured unreliable)."""
        out = np.empty((x.shape[0], log_stop_time.size))
        bad = np.zeros(x.shape[0], dtype=bool)
        which = self.table_of(x)
        for k, t in enumerate(self.tables):
            sel = which == k
            if sel.all():
                return t.predict(x, log_stop_time), t.unreliable(x)
            if sel.any():
                out[sel] = t.predict(x[sel], log_stop_time)
                bad[sel] = t.unreliable(x[sel])
        return out, bad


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
    def _log_stop_time(self) -> np.ndarray:
        return np.log(self.stop_time)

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
    def simulate(self, law, values: Mapping[str, float], rtol: float | None = None) -> np.ndarray:
        """Spikes (N) by the simulated protocol for one parameter set (SI values), at the
        integrator's default tolerance or ``rtol``."""
        from calib.simulation.integrate import DEFAULT_RTOL
        from calib.simulation.protocols import stop_start_branches

        params = self._params(law, values)
        nd = law.dimensionless(params, self.k)
        sc = law.scales(params, self.k)
        spikes, _, _, _ = stop_start_branches(
            law, nd, self.V / sc.velocity, self.stop_time / sc.time, rtol=rtol or DEFAULT_RTOL
        )
        return spikes * sc.force

    def branches(self, law, values: Mapping[str, float], stop_times) -> tuple:
        """Dimensionless spikes, branch flags and (force scale N, t_c s) at stop times (s)."""
        from calib.simulation.protocols import stop_start_branches, stop_start_onset_dimensionless

        params = self._params(law, values)
        nd = law.dimensionless(params, self.k)
        sc = law.scales(params, self.k)
        V = self.V / sc.velocity
        onset = stop_start_onset_dimensionless(law, nd, V) * sc.time
        spikes, stuck, _, _ = stop_start_branches(
            law, nd, V, np.asarray(stop_times, float) / sc.time
        )
        return spikes * sc.force, stuck, onset

    def _params(self, law, values):
        names = {s.name for s in law.specs}
        return law.family_parameters(
            {k: float(np.ravel(v)[0]) for k, v in values.items() if k in names}
        )

    def onset(self, law, values: Mapping[str, float]) -> float:
        """The stop time t_c (s) where the spike curve changes branch (module docstring)."""
        from calib.simulation.protocols import stop_start_onset

        return stop_start_onset(law, self._params(law, values), self.k, self.V)

    def spike_table(
        self,
        law,
        fixed: Mapping[str, float],
        box,
        shape,
        density=(ONSET_PER_EFOLD, ONSET_PER_UNIT),
        order: int = 3,
    ) -> SpikeTable:
        """A :class:`SpikeTable` over ``box`` = ((name, lo, hi), (name, lo, hi)) in the
        law's sampled coordinates (log10 of log-scale parameters), ``shape`` nodes, the
        others held at ``fixed``; it covers this table's stop times with a margin.
        ``density`` = (nodes per e-fold of |w| near the onset, per unit of ln t_s far
        from it) sets the stop-time axis (:func:`onset_sigma`); ``order`` the
        interpolation (:class:`SpikeTable`)."""
        from calib.simulation.protocols import stop_start_onset_batch, stop_start_peaks_batch

        (n0, lo0, hi0), (n1, lo1, hi1) = box
        s0 = next(s for s in law.specs if s.sampled_name == n0)
        s1 = next(s for s in law.specs if s.sampled_name == n1)
        a0, a1 = np.linspace(lo0, hi0, shape[0]), np.linspace(lo1, hi1, shape[1])
        lt_min, lt_max = math.log(np.min(self.stop_time)), math.log(np.max(self.stop_time))
        g0, g1 = np.meshgrid(a0, a1, indexing="ij")
        n_nodes = g0.size
        nodes = dict(fixed) | {
            s0.name: s0.from_sampled(g0.ravel()),
            s1.name: s1.from_sampled(g1.ravel()),
        }
        nodes = {k: np.broadcast_to(np.asarray(v, float), (n_nodes,)) for k, v in nodes.items()}
        tau, alpha, V, mass, time_scale, force = self._batch_scalings(
            law, nodes, np.arange(n_nodes)
        )
        t_c = stop_start_onset_batch(law, tau, alpha, V, rtol=FAST_RTOL, mass=mass) * time_scale
        # an onset beyond the data (the film never sticks, or sticks at once) puts every
        # stop time on one branch; the coordinate only needs to say which
        onset = np.clip(
            t_c, math.exp(lt_min - 2 * ONSET_MARGIN), math.exp(lt_max + 2 * ONSET_MARGIN)
        ).reshape(shape)
        log_onset = np.log(onset)
        w_left = max(log_onset.max() - lt_min, 0.0) + ONSET_MARGIN
        w_right = max(lt_max - log_onset.min(), 0.0) + ONSET_MARGIN
        n_left = math.ceil(float(onset_sigma(w_left, *density))) + 1
        n_right = math.ceil(float(onset_sigma(w_right, *density))) + 1
        wl = onset_w(np.arange(n_left, dtype=float), *density)
        wr = onset_w(np.arange(n_right, dtype=float), *density)
        lo, hi = lt_min - ONSET_MARGIN, lt_max + ONSET_MARGIN
        # only stop times near the data's are simulated (a stop far longer costs long
        # integrations for nothing); beyond them a branch is held at its last value
        lt_c = log_onset.ravel()
        n_l = 1 + np.array([np.flatnonzero((c - wl >= lo) | (wl == 0)).max() for c in lt_c])
        n_r = 1 + np.array([np.flatnonzero((c + wr <= hi) | (wr == 0)).max() for c in lt_c])
        width = int(np.max(n_l + n_r))
        times = np.empty((n_nodes, width))
        for r in range(n_nodes):  # each row padded with its longest stop (no extra hold)
            row = np.concatenate([lt_c[r] - wl[: n_l[r]], lt_c[r] + wr[: n_r[r]]])
            times[r, : row.size] = row
            times[r, row.size :] = row[-1]
        stops = np.exp(times) / time_scale[:, None]
        spikes = stop_start_peaks_batch(law, tau, alpha, V, stops, rtol=FAST_RTOL, mass=mass)
        spikes = spikes * force[:, None]
        left = np.empty((n_nodes, n_left))
        right = np.empty((n_nodes, n_right))
        for r in range(n_nodes):
            left[r, : n_l[r]] = spikes[r, : n_l[r]]
            left[r, n_l[r] :] = spikes[r, n_l[r] - 1]
            right[r, : n_r[r]] = spikes[r, n_l[r] : n_l[r] + n_r[r]]
            right[r, n_r[r] :] = spikes[r, n_l[r] + n_r[r] - 1]
        left = left.reshape(*shape, n_left)
        right = right.reshape(*shape, n_right)
        table = SpikeTable((n0, n1), (a0, a1), log_onset, left, right, order, *density)
        if self.spike_err is None:
            return table
        bad, linear = self._unreliable_cells(law, fixed, table, (s0, s1))
        return replace(table, bad=bad, linear=linear)

    def _unreliable_cells(self, law, fixed, table: SpikeTable, specs):
        """(cells to simulate directly, cells to interpolate multilinearly) of ``table``:
        where its centre's ln L (this table's data) is off the simulated one by more than
        ``max(CELL_TOLERANCE_NATS, CELL_TOLERANCE_RELATIVE * D)``, D the centre's drop of
        ln L below the best centre's -- by the cubic, then by the multilinear too.

        A point where ln L lies D below its best is visited by the power posteriors with
        beta <~ a few / D, so an error that is a small fraction of D moves every rung by a
        small fraction of a nat; an error comparable to D -- where the tables interpolate
        across a regime boundary, e.g. where the film is melted for good -- can make a
        spurious optimum (measured: 2.4e4 nats better than the truth) and is simulated
        directly instead.
        """
        (a0, a1), (s0, s1) = table.axes, specs
        c0, c1 = 0.5 * (a0[1:] + a0[:-1]), 0.5 * (a1[1:] + a1[:-1])
        centres = np.array([(x0, x1) for x0 in c0 for x1 in c1])
        at = dict(fixed) | {
            s0.name: s0.from_sampled(centres[:, 0]),
            s1.name: s1.from_sampled(centres[:, 1]),
        }
        at = {k: np.broadcast_to(np.asarray(v, float), (len(centres),)) for k, v in at.items()}
        exact = self._simulate_batch(law, at, np.arange(len(centres)), FAST_RTOL)
        ll_exact = gaussian_log_likelihood(self.spike[None, :], exact, self.spike_err[None, :])
        tolerance = np.maximum(
            CELL_TOLERANCE_NATS, CELL_TOLERANCE_RELATIVE * (np.max(ll_exact) - ll_exact)
        )

        def passes(order):
            fast = table._interpolate(centres, np.log(self.stop_time), order)
            ll = gaussian_log_likelihood(self.spike[None, :], fast, self.spike_err[None, :])
            return np.abs(ll - ll_exact) <= tolerance

        cubic = passes(table.order)
        linear = ~cubic & passes(1) if table.order == 3 else np.zeros_like(cubic)
        bad = ~cubic & ~linear
        return bad.reshape(c0.size, c1.size), linear.reshape(c0.size, c1.size)

    def with_surrogate(
        self,
        law,
        fixed: Mapping[str, float],
        boxes,
        shapes,
        orders=None,
        densities=None,
        coarser: SpikeSurrogate | None = None,
    ):
        """A copy predicting from tiered :class:`SpikeTable` s, one per box, shape,
        interpolation order (default cubic) and stop-time density (default
        :data:`ONSET_PER_EFOLD`, :data:`ONSET_PER_UNIT`), finest first (see
        :meth:`spike_table`), then the tables of ``coarser`` (built before, e.g. over the
        prior box for a global search)."""
        orders = orders or [3] * len(boxes)
        densities = densities or [(ONSET_PER_EFOLD, ONSET_PER_UNIT)] * len(boxes)
        tables = tuple(
            self.spike_table(law, fixed, box, shape, density, order)
            for box, shape, order, density in zip(boxes, shapes, orders, densities, strict=True)
        )
        if coarser is not None:
            if coarser.names != tables[0].names:
                raise ValueError(f"coarser tables over {coarser.names}, not {tables[0].names}")
            tables += coarser.tables
        return replace(self, surrogate=SpikeSurrogate(tables))

    def _coordinates(self, law, values) -> np.ndarray:
        sg = self.surrogate
        cols = []
        for name in sg.names:
            spec = next(s for s in law.specs if s.sampled_name == name)
            cols.append(spec.to_sampled(np.asarray(values[spec.name], float)))
        return np.column_stack(cols)

    def predict(self, law, values, stage: str) -> np.ndarray:
        if self.surrogate is None:
            return self._simulate_sets(law, values, None)
        x = self._coordinates(law, values)
        out, unreliable = self.surrogate.predict_flagged(x, self._log_stop_time)
        trapped = self._melted_for_good(law, values)
        out[trapped] = 0.0
        direct = unreliable & ~trapped
        if np.any(direct):  # cells where the tables were measured unreliable
            out[direct] = self._simulate_batch(law, values, np.flatnonzero(direct), FAST_RTOL)
        return out

    def _batch_scalings(self, law, values, rows):
        """(tau~, alpha~, V~, m~, time scale s, force scale N) of the parameter sets
        ``rows`` (what :meth:`simulate` computes one set at a time): vectorised, or by
        the law one set at a time where the block has mass."""
        names = ("tau", "alpha", "load", "beta", "theta_m", "theta_M")
        n = np.size(next(iter(values.values())))
        defaults = law.defaults()
        cols = {
            k: np.broadcast_to(np.asarray(values.get(k, defaults[k]), float), (n,))[rows]
            for k in (*names, "mass")
        }
        if np.any(cols["mass"] != 0):
            sets = [
                law.family_parameters({k: float(v[i]) for k, v in cols.items()})
                for i in range(len(cols["mass"]))
            ]
            nd = [law.dimensionless(params, self.k) for params in sets]
            sc = [law.scales(params, self.k) for params in sets]
            return tuple(
                np.array(column, float)
                for column in (
                    [d.tau for d in nd],
                    [d.alpha for d in nd],
                    [self.V / c.velocity for c in sc],
                    [d.mass for d in nd],
                    [c.time for c in sc],
                    [c.force for c in sc],
                )
            )
        tau, alpha, scale = law.dimensionless_arrays(np.array([self.k]), *(cols[k] for k in names))
        time_scale = cols["beta"] / self.k
        force = cols["load"] * (cols["theta_M"] - cols["theta_m"])
        return (
            tau[:, 0],
            alpha[:, 0],
            self.V / scale[:, 0],
            np.zeros_like(time_scale),
            time_scale,
            force,
        )

    def _simulate_batch(self, law, values, rows, rtol) -> np.ndarray:
        """Spikes (N) of the parameter sets ``rows`` by the compiled protocol, the sets
        simulated in one call (:func:`calib.simulation.protocols.stop_start_peaks_batch`;
        what :meth:`simulate` does one set at a time)."""
        from calib.simulation.protocols import stop_start_peaks_batch

        tau, alpha, V, mass, time_scale, force = self._batch_scalings(law, values, rows)
        stops = self.stop_time[None, :] / time_scale[:, None]
        spikes = stop_start_peaks_batch(law, tau, alpha, V, stops, rtol=rtol, mass=mass)
        return spikes * force[:, None]

    def _melted_for_good(self, law, values) -> np.ndarray:
        """Parameter sets whose film is melted for good at V (above the law's trap
        velocity, e.g. model I's 1/(alpha tau): theta_ss = theta_m, which the state never
        leaves): no healing, so no spike -- the simulation gives 0 to rounding. Exact,
        and what tables cannot interpolate across (ln L jumps by 3e4 nats at the line)."""
        names = ("tau", "alpha", "load", "beta", "theta_m", "theta_M")
        n = np.size(next(iter(values.values())))
        defaults = law.defaults() if any(k not in values for k in names) else {}
        cols = [np.asarray(values[k] if k in values else defaults[k], float) for k in names]
        tau, alpha, scale = law.dimensionless_arrays(np.array([self.k]), *cols)
        with np.errstate(divide="ignore", invalid="ignore"):
            trap = np.asarray(law.trap_velocity(tau[:, 0], alpha[:, 0]), float)
        return np.broadcast_to(self.V / scale[:, 0] >= trap, (n,))

    def _simulate_sets(self, law, values, rows, rtol=None) -> np.ndarray:
        n_sets = np.size(next(iter(values.values())))
        rows = range(n_sets) if rows is None else rows
        return np.vstack(
            [
                self.simulate(
                    law,
                    {k: np.ravel(v)[min(i, np.size(v) - 1)] for k, v in values.items()},
                    rtol,
                )
                for i in rows
            ]
        ).reshape(len(rows), self.n)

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
        # outside the first (posterior) table, where the coarser ones predict
        beyond = ~self.surrogate.tables[0].contains(self._coordinates(law, values))
        return {"stop_start_outside_box": int(np.count_nonzero(beyond))}

    # ----- likelihood -------------------------------------------------------------------
    def log_likelihood(self, law, values, stage: str) -> np.ndarray:
        if self.spike_err is None:
            raise ValueError("stop-start data need spike_err to enter the posterior")
        pred = self.predict(law, values, stage)
        return gaussian_log_likelihood(self.spike[None, :], pred, self.spike_err[None, :])

    def pointwise(self, law, values, stage: str) -> Pointwise | None:
        """Each spike's Gaussian ln L (None without stated errors: not in the posterior)."""
        if self.spike_err is None:
            return None
        pred = self.predict(law, values, stage)
        sigma = np.broadcast_to(np.asarray(self.spike_err, float)[None, :], pred.shape)
        r = (self.spike[None, :] - pred) / sigma
        terms = -0.5 * r * r - np.log(sigma) - 0.5 * LOG_2PI
        return Pointwise(terms, pred, np.array(sigma), np.asarray(self.spike, float))

    noise_label = "noise of the spikes fitted from the residuals [N]"

    def nominal_cost(self) -> float:
        # the compiled protocol: measured 1.2e-4 s per set over 16 stops
        return 1e-5 * self.n + 1e-5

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
