"""A table of V~_c(up)/V~_H over (tau~, s) for fast likelihoods, with its error measured.

Every dimensionless result depends on (tau~, alpha~) only, and for a set of
parameters the product a = alpha~ tau~ is the same at every stiffness (it is
sigma Delta alpha tau/beta for model I and sigma Delta^2 alpha tau/(beta Delta)
for model II). Hopf points exist where s > 1, with

    model II:  s = a/(tau~ + 1)          (V~_H = (sqrt(s) - 1)/a, eq. 24)
    model I :  s = alpha~ - 1/tau~       (V~_H = (1 - 1/s)/a, eq. 16)

The table holds h = V~_c(up)/V~_H - 1 (the relative width of the hysteresis loop)
on a grid in (log10 tau~, log10(s - 1)), computed with the fast return-map method
(:func:`calib.analysis.transitions.critical_velocity_up`). It is interpolated
by cubic splines; outside the grid the nearest edge value is used and the caller is
told (``inside`` flag). ``calib emulator --rebuild`` rebuilds the table
(shipped as ``calib/data/vc_up_table.npz``); ``tests/unit/test_emulator.py``
measures its error against direct computation at points off the grid.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from calib.laws import Dimensionless, HealingMeltingLaw, get_law

log = logging.getLogger(__name__)

TABLE_PATH = Path(__file__).resolve().parent.parent / "data" / "vc_up_table.npz"
#: the grid: wide enough that the default prior box (tau 0.01-100 s, alpha 1e4-1e8 1/m)
#: maps inside it for SFA stiffnesses (~10 N/m to ~1e5 N/m) at the paper's load and beta
LOG_TAU = np.arange(-6.0, 3.0001, 0.25)
LOG_S1 = np.arange(-3.0, 5.0001, 0.25)
TABLE_TOL = 1e-5
#: a table cell is trusted where its measured error of h (relative to V_H) is at most
#: this; elsewhere V_c(up) is simulated directly. With a 3 % error on V_c this is
#: under a tenth of the noise per point (the fit checks the likelihood against direct
#: simulation at posterior draws and corrects the evidence by the difference).
TRUSTED_ERROR = 2e-3


def nd_from_coordinates(law: HealingMeltingLaw, log_tau: float, log_s1: float) -> Dimensionless:
    """(tau~, alpha~) at a node (log10 tau~, log10(s - 1)) of the table."""
    tau = 10.0**log_tau
    s = 1.0 + 10.0**log_s1
    alpha = law.alpha_from_coordinate(tau, s)
    return Dimensionless(tau=tau, alpha=alpha, mass=0.0, exponent=law.exponent)


def _point(args):
    from calib.analysis.transitions import critical_velocity_up

    name, lt, ls = args
    law = get_law(name)
    nd = nd_from_coordinates(law, lt, ls)
    vh = law.hopf_velocity(nd.tau, nd.alpha)
    t0 = time.perf_counter()
    up, _ = critical_velocity_up(law, nd, tol=TABLE_TOL * vh)
    dt = time.perf_counter() - t0
    if dt > 2.0:
        log.info("slow point %s log_tau=%s log_s1=%s: %.1f s", name, lt, ls, dt)
    return up / vh - 1.0


def build_table(path: Path = TABLE_PATH, workers: int = 2, laws=None) -> Path:
    """Compute the table for every registered law that declares a Hopf coordinate
    (minutes) and save it as .npz (no pickle)."""
    from calib.laws import available_laws
    from calib.simulation.threads import one_thread_worker
    from calib.workers import ProcessPool

    if laws is None:
        laws = [
            n for n in available_laws() if _has_coordinate(get_law(n)) and get_law(n).hysteretic
        ]
    out = {"log_tau": LOG_TAU, "log_s1": LOG_S1}
    t0 = time.time()
    centres_t = 0.5 * (LOG_TAU[:-1] + LOG_TAU[1:])
    centres_s = 0.5 * (LOG_S1[:-1] + LOG_S1[1:])
    for name in laws:
        jobs = [(name, lt, ls) for lt in LOG_TAU for ls in LOG_S1]
        checks = [(name, lt, ls) for lt in centres_t for ls in centres_s]
        with ProcessPool(workers, initializer=one_thread_worker) as pool:
            values = pool.map(_point, jobs, chunksize=1)
            truth = pool.map(_point, checks, chunksize=1)
        h = np.array(values).reshape(LOG_TAU.size, LOG_S1.size)
        out[f"h_{name}"] = h
        # the table's own error, measured: the spline at every cell's centre against a
        # direct computation there (what the likelihood trusts the table for)
        emu = VcUpEmulator.from_table(get_law(name), LOG_TAU, LOG_S1, h)
        i = np.arange(centres_t.size) + 0.5
        j = np.arange(centres_s.size) + 0.5
        ii, jj = np.meshgrid(i, j, indexing="ij")
        from calib.analysis.interpolate import bspline2d

        spline = bspline2d(emu.coefficients, ii.ravel(), jj.ravel()).reshape(ii.shape)
        direct = np.array(truth).reshape(ii.shape)
        out[f"error_{name}"] = np.abs(np.maximum(spline, 0.0) - direct)
        log.info(
            "law %s: %d nodes and %d cell checks, %.0f s",
            name,
            len(jobs),
            len(checks),
            time.time() - t0,
        )
    out["tolerance"] = np.array(TABLE_TOL)
    out["about"] = np.array(
        "V_c(up)/V_H - 1 by calib.analysis.transitions.critical_velocity_up on a grid in "
        "(log10 tau~, log10(s - 1)); regenerate with: calib emulator --rebuild"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **out)
    tmp.replace(path)
    return path


@dataclass(frozen=True)
class VcUpEmulator:
    """Cubic-spline interpolation of h = V~_c(up)/V~_H - 1 for one law.

    The grid is regular, so the spline coefficients are computed once
    (:func:`scipy.ndimage.spline_filter`) and evaluated by the compiled
    :func:`calib.analysis.interpolate.bspline2d`. Nodes where the fast method found no
    value (model I at tau~ >= 50 with large s, just below its theta = 0 trap) take
    the nearest value in their row.
    """

    law: HealingMeltingLaw
    log_tau: np.ndarray
    log_s1: np.ndarray
    h: np.ndarray
    coefficients: np.ndarray
    #: |spline - direct| of h at each cell's centre (relative to V_H), when measured
    cell_error: np.ndarray | None = None

    @classmethod
    def from_table(
        cls, law: HealingMeltingLaw, log_tau, log_s1, h, cell_error=None
    ) -> VcUpEmulator:
        from scipy.ndimage import spline_filter

        h = np.array(h, float)
        for i in range(h.shape[0]):
            bad = ~np.isfinite(h[i])
            if bad.any() and (~bad).any():
                good = np.flatnonzero(~bad)
                dist = np.abs(good[None, :] - np.flatnonzero(bad)[:, None])
                h[i, bad] = h[i, good[dist.argmin(axis=1)]]
        coefficients = spline_filter(np.nan_to_num(h), order=3, mode="mirror")
        err = None if cell_error is None else np.asarray(cell_error, float)
        return cls(law, np.asarray(log_tau), np.asarray(log_s1), h, coefficients, err)

    def relative_width(self, tau, alpha):
        """(h, inside): h at dimensionless (tau~, alpha~) and whether the table is trusted
        there: on the grid (or below it in s, where the loop closes towards k_max, see the
        comment below), in a cell whose measured error is at most :data:`TRUSTED_ERROR`
        of V_H.

        NaN where there is no Hopf point (s <= 1).
        """
        from calib.analysis.interpolate import emulator_lookup

        tau = np.asarray(tau, float)
        s = np.asarray(self.law.hopf_coordinate(tau, np.asarray(alpha, float)), float)
        shape = np.broadcast(tau, s).shape
        # below the grid in s (within ~0.1 % of k_max) the loop closes: h falls towards 0
        # as s -> 1 in every column, and is at most ~4e-4 on the grid's lower edge (the
        # largest value there, at tau~ = 1e-6); its edge value is used, a bound well
        # under the noise of any V_c measurement (direct simulation there crawls: V~_H
        # tends to 0 and the fast method's orbits become very long)
        axes = (
            float(self.log_tau[0]),
            float(self.log_tau[-1]),
            float(self.log_tau[1] - self.log_tau[0]),
            float(self.log_s1[0]),
            float(self.log_s1[-1]),
            float(self.log_s1[1] - self.log_s1[0]),
        )
        cells = np.zeros((0, 0)) if self.cell_error is None else self.cell_error
        h, inside = emulator_lookup(
            self.coefficients,
            np.ascontiguousarray(cells, dtype=float),
            axes,
            np.ascontiguousarray(np.broadcast_to(tau, shape), dtype=float).ravel(),
            np.ascontiguousarray(np.broadcast_to(s, shape), dtype=float).ravel(),
            TRUSTED_ERROR,
        )
        return h.reshape(shape), inside.reshape(shape)

    def critical_velocity_up(self, tau, alpha):
        """V~_c(up) = V~_H (1 + h) (vectorised); NaN where there is no Hopf point."""
        law = self.law
        h, inside = self.relative_width(tau, alpha)
        vh = law.hopf_velocity(tau, alpha)
        return vh * (1.0 + h), inside


def _has_coordinate(law) -> bool:
    return isinstance(law, HealingMeltingLaw) and law.hopf_coordinate(1.0, 2.0) is not None


@lru_cache(maxsize=4)
def load_emulator(law) -> VcUpEmulator | None:
    """The shipped table of one law, or None when the law has none (then V_c(up) is
    simulated directly)."""
    law = get_law(law)
    if not _has_coordinate(law):
        return None
    with np.load(TABLE_PATH, allow_pickle=False) as data:
        key = f"h_{law.name}"
        if key not in data.files:
            return None
        err = data[f"error_{law.name}"] if f"error_{law.name}" in data.files else None
        return VcUpEmulator.from_table(law, data["log_tau"], data["log_s1"], data[key], err)
