"""An aging-law friction record made independently of calib's engine, for the tests.

scipy's Radau (rtol 1e-10) on the quasi-static spring-slider with the aging law, in
(ln v, ln theta), drive segment by drive segment, steady sliding at the first velocity
before t = 0. Tests that check calib's fits or measurements on records use it, so that
a bug of calib's own integrator cannot pass for the truth.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

TRUTH = {"mu0": 0.6, "a": 0.010, "b": 0.013, "Dc": 8e-6}
K = 2e4  # 1/m (0.02 1/um): stiff enough for a stable step of a - b < 0
V0 = 1e-6


def aging_record(drive, dt, k=K, params=TRUTH):
    """t, load-point displacement, mu of the aging law (quasi-static), steady sliding at
    the first velocity before t = 0, by Radau on (ln v, ln theta)."""
    mu0, a, b, dc = params["mu0"], params["a"], params["b"], params["Dc"]
    v_init = drive[0][0]

    def rhs(_, y, vlp):
        lnv, lnth = y
        v, theta = math.exp(lnv), math.exp(lnth)
        dlnth = (1.0 - v * theta / dc) / theta
        # d mu/dt = k (vlp - v) = a dlnv/dt + b dlnth/dt
        return [(k * (vlp - v) - b * dlnth) / a, dlnth]

    y = [math.log(v_init), math.log(dc / v_init)]
    t_all, lnv_all, lnth_all = [], [], []
    t0 = 0.0
    for vlp, duration in drive:
        ts = np.arange(math.ceil(t0 / dt - 1e-9), math.floor((t0 + duration) / dt + 1e-9) + 1) * dt
        ts = ts[(ts >= t0) & (ts <= t0 + duration)]
        if t_all and ts.size and abs(ts[0] - t_all[-1][-1]) < 1e-12:
            ts = ts[1:]
        sol = solve_ivp(
            rhs,
            (t0, t0 + duration),
            y,
            method="Radau",
            args=(vlp,),
            rtol=1e-10,
            atol=1e-12,
            dense_output=True,
        )
        assert sol.success, sol.message
        t_all.append(ts)
        lnv_all.append(sol.sol(ts)[0])
        lnth_all.append(sol.sol(ts)[1])
        y = sol.y[:, -1]
        t0 += duration
    t = np.concatenate(t_all)
    v, theta = np.exp(np.concatenate(lnv_all)), np.exp(np.concatenate(lnth_all))
    mu = mu0 + a * np.log(v / V0) + b * np.log(V0 * theta / dc)
    edges = np.cumsum([0.0] + [d for _, d in drive])
    velocities = np.array([vel for vel, _ in drive])
    seg = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(drive) - 1)
    lp = np.concatenate([[0.0], np.cumsum(velocities * np.diff(edges))])[seg] + velocities[seg] * (
        t - edges[seg]
    )
    return t, lp, mu


def write_record(path, t, lp, mu, k=K, header_k=True):
    """Write a record as calib's friction-record CSV (k in the header unless not
    ``header_k``); returns ``path``."""
    header = {"kind": "friction_record", "source": "synthetic: scipy Radau, aging law (test)"}
    if header_k:
        header["k"] = f"{k * 1e-6:.12g} 1/um"
    from calib.io.writers import write_friction_record

    write_friction_record(
        path,
        t,
        lp,
        mu,
        header=header,
        units={"load_point_displacement": "um"},
        digits={"mu": 9, "t": 10, "load_point_displacement": 10},
    )
    return path
