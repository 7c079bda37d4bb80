"""An independent generator of a whole lab run (not calib's simulator): closed-form
numpy, so the truth of every step, hold and normal-stress change is known.

The load point moves at piecewise-constant velocity (its displacement is the exact
integral); the friction follows a simple analytic response in load-point slip:

* steady state mu_ss(v) = MU0 + (A - B) ln(v / V_REF);
* after a velocity change at mu_start: mu = mu_ss + (mu_start + A ln(v/v_prev) - mu_ss)
  exp(-slip / DC) (a direct effect, then an exponential decay over DC);
* during a hold: mu = mu_start - RELAX ln(1 + t / 1 s); shear stress held while the
  normal stress changes, so there mu scales as sigma_start / sigma;
* a reload after a hold: elastic rise with stiffness K_EL (friction per m) to a peak
  of BETA log10(1 + t_hold / 1 s) above steady state, which decays over DC;
* the shear loading at the start and a reload after an unload: elastic, mu rises by
  K_EL per m of slip up to steady state; an unload (v < 0): mu falls by K_EL per m.

Sampling changes between phases (1 s, 0.1 s, 0.01 s, 0.001 s); the displacement has
white noise whose sigma depends on the sampling interval (more at 1 kHz), and
transducer resets (the displacement jumps by RESET at given times). Before contact
and after unloading the normal stress is zero or slightly negative.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MU0, A, B, V_REF, DC = 0.6, 0.006, 0.004, 1e-5, 10e-6
RELAX, BETA, K_EL = 0.004, 0.006, 0.6 / 150e-6
#: displacement noise sigma (m) by sampling interval (s)
DISP_NOISE = {1.0: 0.2e-6, 0.1: 0.3e-6, 0.01: 0.8e-6, 0.001: 2.5e-6}
#: friction noise sigma by sampling interval
MU_NOISE = {1.0: 3e-5, 0.1: 5e-5, 0.01: 1e-4, 0.001: 2e-4}
RESET = -3e-3  # a transducer reset: the displacement jumps by this much, m


@dataclass
class Phase:
    """duration (s), load-point velocity (m/s), normal stress at its start and end (Pa;
    a ramp is linear over ``ramp`` s from ``ramp_at`` s into the phase), sampling (s)."""

    kind: str
    duration: float
    v: float
    dt: float
    sigma: tuple[float, float] = (75e6, 75e6)
    ramp_at: float = 0.0
    ramp: float | None = None
    reset_at: float | None = None  # a transducer reset this many s into the phase


@dataclass
class Run:
    t: np.ndarray
    disp: np.ndarray  # with noise and resets, m
    mu: np.ndarray
    sigma_n: np.ndarray
    phases: list[Phase]
    starts: list[float]  # start time of each phase, s
    first_row: list[int]  # first row of each phase
    reset_times: list[float] = field(default_factory=list)

    def start(self, i: int) -> float:
        return self.starts[i]


def protocol(slow_rows: int = 40_000) -> list[Phase]:
    """The phases of a whole run: loading, velocity steps 2.3 -> 23 -> 230 um/s at 75 MPa
    then at 100 MPa, holds (one with the normal stress raised during it), an unload-reload
    cycle, two transducer resets, unloading. ``slow_rows`` sets the rows of the 2.3 um/s
    slide at 1 kHz (40,000 give a run of about 63,000 rows)."""
    s75, s100 = 75e6, 100e6
    slow = slow_rows * 1e-3
    return [
        Phase("pre-contact", 20.0, 0.0, 1.0, (-0.05e6, -0.05e6)),
        Phase("normal loading", 60.0, 0.0, 1.0, (0.0, s75), 0.0, 60.0),
        Phase("run-in", 200.0, 10e-6, 1.0, (s75, s75)),
        Phase("slide", 120.0, 2.3e-6, 0.1, (s75, s75)),
        Phase("slide", 12.0, 23e-6, 0.01, (s75, s75), reset_at=6.0),
        Phase("slide", 1.2, 230e-6, 0.001, (s75, s75)),
        Phase("slide", 12.0, 23e-6, 0.01, (s75, s75)),
        Phase("hold", 30.0, 0.0, 0.1, (s75, s75)),
        Phase("slide", 30.0, 10e-6, 0.1, (s75, s75)),
        Phase("hold", 157.0, 0.0, 1.0, (s75, s100), 60.0, 20.0),
        Phase("slide", 30.0, 10e-6, 0.1, (s100, s100)),
        Phase("slide", slow, 2.3e-6, 0.001, (s100, s100), reset_at=0.7 * slow),
        Phase("slide", 5.0, 23e-6, 0.001, (s100, s100)),
        Phase("slide", 0.6, 230e-6, 0.001, (s100, s100)),
        Phase("slide", 5.0, 23e-6, 0.001, (s100, s100)),
        Phase("unload", 4.0, -10e-6, 0.01, (s100, s100)),
        Phase("reload", 15.0, 10e-6, 0.01, (s100, s100)),
        Phase("hold", 10.0, 0.0, 0.1, (s100, s100)),
        Phase("normal unloading", 50.0, 0.0, 1.0, (s100, 0.0), 0.0, 50.0),
        Phase("post-contact", 10.0, 0.0, 1.0, (-0.05e6, -0.05e6)),
    ]


def _mu_ss(v: float) -> float:
    return MU0 + (A - B) * np.log(max(v, 1e-12) / V_REF)


def _friction(ph: Phase, tau: np.ndarray, slip: np.ndarray, state: dict) -> np.ndarray:
    """Friction over one phase (tau: time into it, slip: load-point slip since its start);
    ``state`` carries mu at the phase's start, the last sliding velocity, the hold time."""
    mu0 = state["mu"]
    if ph.kind in ("pre-contact", "post-contact", "normal loading"):
        return np.zeros_like(tau)
    if ph.kind == "normal unloading":
        frac = np.clip(1.0 - tau / ph.duration, 0.0, 1.0)
        return mu0 * frac
    if ph.kind == "hold":
        mu = mu0 - RELAX * np.log1p(tau)
        if ph.sigma[0] != ph.sigma[1]:
            mu = mu * ph.sigma[0] / _sigma(ph, tau)
        return mu
    if ph.kind == "unload":
        return mu0 + K_EL * slip  # slip < 0
    ss = _mu_ss(ph.v)
    if ph.kind in ("run-in", "reload"):
        return np.minimum(mu0 + K_EL * slip, ss)
    if state["previous"] == "hold":
        peak = BETA * np.log10(1.0 + state["hold_time"])
        elastic = np.minimum(mu0 + K_EL * slip, ss + peak)
        return np.minimum(elastic, ss + peak * np.exp(-slip / DC))
    direct = mu0 + A * np.log(ph.v / state["v"]) - ss
    return ss + direct * np.exp(-slip / DC)


def _sigma(ph: Phase, tau: np.ndarray) -> np.ndarray:
    s0, s1 = ph.sigma
    if ph.ramp is None or s0 == s1:
        return np.full_like(tau, s0)
    frac = np.clip((tau - ph.ramp_at) / ph.ramp, 0.0, 1.0)
    return s0 + (s1 - s0) * frac


def whole_run(seed: int = 0, slow_rows: int = 40_000, noise: bool = True) -> Run:
    """A whole run (see the module notes); ``noise=False`` gives the noise-free truth
    (still with the resets)."""
    rng = np.random.default_rng(seed)
    phases = protocol(slow_rows)
    ts, xs, mus, sigmas, dnoise, mnoise = [], [], [], [], [], []
    starts, first_rows, reset_times = [], [], []
    t0 = x0 = 0.0
    rows = 0
    state = {"mu": 0.0, "v": 10e-6, "previous": None, "hold_time": 0.0}
    offset = 0.0
    for ph in phases:
        n = round(ph.duration / ph.dt)
        tau = np.arange(n) * ph.dt
        slip = ph.v * tau
        mu = _friction(ph, tau, slip, state)
        x = x0 + slip + offset
        if ph.reset_at is not None:
            x = x + np.where(tau >= ph.reset_at, RESET, 0.0)
            reset_times.append(t0 + ph.reset_at)
        starts.append(t0)
        first_rows.append(rows)
        ts.append(t0 + tau)
        xs.append(x)
        mus.append(mu)
        sigmas.append(_sigma(ph, tau))
        dnoise.append(np.full(n, DISP_NOISE[ph.dt]))
        mnoise.append(np.full(n, MU_NOISE[ph.dt]))
        # the state at the end of the phase (the next one starts a sample later)
        end = np.array([ph.duration])
        state["mu"] = float(_friction(ph, end, ph.v * end, state)[0])
        if ph.reset_at is not None:
            offset += RESET
        if ph.kind == "hold":
            state["previous"], state["hold_time"] = "hold", ph.duration
        elif ph.v != 0:
            state["previous"] = ph.kind
            if ph.v > 0:
                state["v"] = ph.v
        t0 += ph.duration
        x0 += ph.v * ph.duration
        rows += n
    t = np.concatenate(ts)
    disp = np.concatenate(xs)
    mu = np.concatenate(mus)
    sigma_n = np.concatenate(sigmas)
    if noise:
        disp = disp + rng.standard_normal(t.size) * np.concatenate(dnoise)
        mu = mu + rng.standard_normal(t.size) * np.concatenate(mnoise)
        sigma_n = sigma_n + rng.standard_normal(t.size) * 0.02e6
    return Run(t, disp, mu, sigma_n, phases, starts, first_rows, reset_times)


def write_run(path, run: Run, rows: slice | None = None) -> None:
    """The run as lab text (Time (s), Displ (um), Friction, Normal_stress (MPa))."""
    sel = rows or slice(None)
    data = np.column_stack([run.t[sel], run.disp[sel] * 1e6, run.mu[sel], run.sigma_n[sel] / 1e6])
    header = "Time (s)\tDispl (um)\tFriction\tNormal_stress (MPa)"
    np.savetxt(path, data, fmt="%.9g", delimiter="\t", header=header, comments="")
