"""A table of V~_c(up)/V~_H over (tau~, s) for fast likelihoods, with its error measured.

Every dimensionless result depends on (tau~, alpha~) only, and for a set of
parameters the product a = alpha~ tau~ is the same at every stiffness (it is
sigma Delta alpha tau/beta for model I and sigma Delta^2 alpha tau/(beta Delta)
for model II). Hopf points exist where s > 1, with

    model II:  s = a/(tau~ + 1)          (V~_H = (sqrt(s) - 1)/a, eq. 24)
    model I :  s = alpha~ - 1/tau~       (V~_H = (1 - 1/s)/a, eq. 16)

The table holds h = V~_c(up)/V~_H - 1 (the relative width of the hysteresis loop)
on a grid in (log10 tau~, log10(s - 1)), computed with the fast return-map method
(:func:`calib.simulate.transitions.critical_velocity_up`). It is interpolated
by cubic splines; outside the grid the nearest edge value is used and the caller is
told (``inside`` flag). ``python -m calib.simulate.emulator`` rebuilds the table
(shipped as ``calib/data/vc_up_table.npz``); ``tests/unit/test_emulator.py``
measures its error against direct computation at points off the grid.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from calib.models import Dimensionless, FrictionLaw, get_law

TABLE_PATH = Path(__file__).resolve().parent.parent / "data" / "vc_up_table.npz"
LOG_TAU = np.arange(-3.0, 2.0001, 0.25)
LOG_S1 = np.arange(-1.5, 3.0001, 0.25)
TABLE_TOL = 1e-5


def hopf_coordinate(law: FrictionLaw, tau, alpha):
    """s(tau~, alpha~): > 1 where a Hopf point exists (module docstring)."""
    tau = np.asarray(tau, float)
    alpha = np.asarray(alpha, float)
    if law.name == "II":
        return alpha * tau / (tau + 1.0)
    if law.name == "I":
        return alpha - 1.0 / tau
    raise NotImplementedError(f"no emulator coordinate for law {law.name}")


def nd_from_coordinates(law: FrictionLaw, log_tau: float, log_s1: float) -> Dimensionless:
    tau = 10.0**log_tau
    s = 1.0 + 10.0**log_s1
    alpha = s * (tau + 1.0) / tau if law.name == "II" else s + 1.0 / tau
    return Dimensionless(tau=tau, alpha=alpha, mass=0.0, exponent=law.exponent)


def _point(args):
    from calib.simulate.transitions import critical_velocity_up

    name, lt, ls = args
    law = get_law(name)
    nd = nd_from_coordinates(law, lt, ls)
    vh = law.hopf_velocity(nd.tau, nd.alpha)
    t0 = time.perf_counter()
    up, _ = critical_velocity_up(law, nd, tol=TABLE_TOL * vh)
    dt = time.perf_counter() - t0
    if dt > 2.0:
        print(
            f"  slow point {name} log_tau={lt} log_s1={ls}: {dt:.1f} s", file=sys.stderr, flush=True
        )
    return up / vh - 1.0


def build_table(path: Path = TABLE_PATH, workers: int = 2) -> Path:
    """Compute the table for models I and II (minutes) and save it as .npz (no pickle)."""
    from multiprocessing import Pool

    out = {"log_tau": LOG_TAU, "log_s1": LOG_S1}
    t0 = time.time()
    for name in ("I", "II"):
        jobs = [(name, lt, ls) for lt in LOG_TAU for ls in LOG_S1]
        with Pool(workers) as pool:
            values = pool.map(_point, jobs, chunksize=1)
        out[f"h_{name}"] = np.array(values).reshape(LOG_TAU.size, LOG_S1.size)
        print(f"model {name}: {len(jobs)} points, {time.time() - t0:.0f} s", file=sys.stderr)
    out["tolerance"] = np.array(TABLE_TOL)
    out["about"] = np.array(
        "V_c(up)/V_H - 1 by calib.simulate.transitions.critical_velocity_up on a grid in "
        "(log10 tau~, log10(s - 1)); regenerate with: python -m calib.simulate.emulator"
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
    :func:`calib.simulate.kernel.bspline2d`. Nodes where the fast method found no
    value (model I at tau~ >= 50 with large s, just below its theta = 0 trap) take
    the nearest value in their row.
    """

    law_name: str
    log_tau: np.ndarray
    log_s1: np.ndarray
    h: np.ndarray
    coefficients: np.ndarray

    @classmethod
    def from_table(cls, law_name: str, log_tau, log_s1, h) -> VcUpEmulator:
        from scipy.ndimage import spline_filter

        h = np.array(h, float)
        for i in range(h.shape[0]):
            bad = ~np.isfinite(h[i])
            if bad.any() and (~bad).any():
                good = np.flatnonzero(~bad)
                dist = np.abs(good[None, :] - np.flatnonzero(bad)[:, None])
                h[i, bad] = h[i, good[dist.argmin(axis=1)]]
        coefficients = spline_filter(np.nan_to_num(h), order=3, mode="mirror")
        return cls(law_name, np.asarray(log_tau), np.asarray(log_s1), h, coefficients)

    @property
    def law(self) -> FrictionLaw:
        return get_law(self.law_name)

    def relative_width(self, tau, alpha):
        """(h, inside): h at dimensionless (tau~, alpha~) and whether the point is on the grid.

        NaN where there is no Hopf point (s <= 1).
        """
        from calib.simulate.kernel import bspline2d

        law = self.law
        tau = np.asarray(tau, float)
        alpha = np.asarray(alpha, float)
        s = hopf_coordinate(law, tau, alpha)
        with np.errstate(invalid="ignore", divide="ignore"):
            x = np.log10(tau)
            y = np.log10(s - 1.0)
        x0, x1 = self.log_tau[0], self.log_tau[-1]
        y0, y1 = self.log_s1[0], self.log_s1[-1]
        inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        i = (np.clip(np.nan_to_num(x, nan=x0), x0, x1) - x0) / (self.log_tau[1] - x0)
        j = (np.clip(np.nan_to_num(y, nan=y0), y0, y1) - y0) / (self.log_s1[1] - y0)
        h = bspline2d(self.coefficients, i.ravel(), j.ravel()).reshape(i.shape)
        h = np.where(s > 1.0, np.maximum(h, 0.0), np.nan)
        return h, inside

    def critical_velocity_up(self, tau, alpha):
        """V~_c(up) = V~_H (1 + h) (vectorised); NaN where there is no Hopf point."""
        law = self.law
        h, inside = self.relative_width(tau, alpha)
        vh = hopf_velocity_nd(law, tau, alpha)
        return vh * (1.0 + h), inside


def hopf_velocity_nd(law: FrictionLaw, tau, alpha):
    """V~_H of eqs. (16) and (24), vectorised over (tau~, alpha~); NaN where there is none."""
    tau = np.asarray(tau, float)
    alpha = np.asarray(alpha, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        if law.name == "II":
            s = alpha * tau / (tau + 1.0)
            v = (np.sqrt(s) - 1.0) / (alpha * tau)
        elif law.name == "I":
            v = (1.0 - 1.0 / (alpha - 1.0 / tau)) / (alpha * tau)
            v = np.where(alpha - 1.0 / tau > 0, v, np.nan)
        else:
            v = np.vectorize(law.hopf_velocity)(tau, alpha)
    return np.where(v > 0, v, np.nan)


@lru_cache(maxsize=4)
def load_emulator(law_name: str) -> VcUpEmulator:
    """The shipped table of one law ('I' or 'II')."""
    law = get_law(law_name)
    with np.load(TABLE_PATH, allow_pickle=False) as data:
        return VcUpEmulator.from_table(
            law.name, data["log_tau"], data["log_s1"], data[f"h_{law.name}"]
        )


def main() -> int:
    path = build_table()
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
