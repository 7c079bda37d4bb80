"""Transitions between stick slip and steady sliding (dimensionless).

* V_c(down) -- lowering V, small perturbations of steady sliding grow: the Hopf
  point V_H, where Tr J = 0 (closed form per law; exact, no integration).
* V_c(up) -- raising V, the block no longer resticks: the largest V at which a
  stable stick-slip cycle exists. calib finds it on the stick-to-stick return map
  P (kernel.return_map): a stick onset lies on the line f = theta, so P is a map
  of one number. A stable cycle is a root of G(theta) = P(theta) - theta where G
  crosses from + to -; it exists while min_theta G < 0. V_c(up) is the root of
  m(V) = min_theta G(theta; V), found by bracketing from V_H and a secant /
  bisection hybrid (m jumps to "no returning orbit" for model I, where the cycle
  disappears at V_H itself). Orbits that do not stick again count as G = +1.
* No Hopf point (k >= k_max for models I and II): steady sliding is stable at every
  V, and neither model has a stable stick-slip cycle there either (the return-map
  scan over the whole stick window finds none: tests/functional/test_phase_box.py).
  The answer is then immediate: no V_c at all, ``stable_at_all_velocities``.
* The paper's protocol (ramps with a dwell) is in :mod:`calib.simulation.protocols`
  and converges to these values as the dwell grows (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.laws import Dimensionless, HealingMeltingLaw
from calib.simulation import kernel as _k

#: tolerance in V~ of the fast V_c(up) and the integrator tolerance it uses
FAST_VC_TOL = 5e-5
FAST_RTOL = 1e-7
#: tolerance in theta~ of the minimum of the return-map margin
GOLDEN_TOL = 1e-6


@dataclass(frozen=True)
class CriticalVelocities:
    """Dimensionless transition velocities at one (tau~, alpha~).

    ``up`` and ``down`` are NaN when no stick slip exists at any V (no Hopf point:
    k >= k_max for models I and II); ``stable_at_all_velocities`` says so.
    ``tolerance`` is the accuracy in V~ that the method aims at; ``evaluations``
    and ``steps`` count the return-map evaluations and their integration steps.
    """

    hopf: float
    up: float
    down: float
    method: str
    tolerance: float
    evaluations: int = 0
    steps: int = 0
    stable_at_all_velocities: bool = False


def stick_window(V: float, tau: float) -> tuple[float, float]:
    """Range of theta~ where a sliding block can stick at drive V~: theta (1 - theta)/tau > V."""
    disc = 1.0 - 4.0 * V * tau
    if disc <= 0:
        return (math.nan, math.nan)
    r = math.sqrt(disc)
    return (0.5 * (1.0 - r), 0.5 * (1.0 + r))


class _ReturnMap:
    def __init__(self, nd: Dimensionless, rtol: float):
        self.nd = nd
        self.rtol = rtol
        self.atol = rtol * 1e-3
        self.evaluations = 0
        self.steps = 0
        # a generous cap: many periods of small oscillation (2 pi sqrt(tau) .. )
        self.t_max = 2000.0 * (1.0 + nd.tau + 1.0 / max(nd.alpha, 1e-12))

    def __call__(self, theta: float, V: float) -> float:
        self.evaluations += 1
        nd = self.nd
        # loading from theta_m to theta_M takes up to 1/V: allow several of those
        t_max = self.t_max + 20.0 / max(V, 1e-300)
        th, _, _, steps = _k.return_map(
            theta, V, nd.tau, nd.alpha, float(nd.exponent), self.rtol, self.atol, t_max
        )
        self.steps += int(steps)
        return th

    def margin(self, V: float, guess: float | None = None) -> tuple[float, float]:
        """m(V) = min over stick onsets of P(theta) - theta (+1 where no return), and argmin."""
        lo, hi = stick_window(V, self.nd.tau)
        if not lo < hi:
            return 1.0, math.nan

        def g(theta):
            p = self(theta, V)
            return 1.0 if math.isnan(p) else p - theta

        eps = 1e-9
        a, b = lo + eps, hi - eps
        if guess is not None and math.isfinite(guess):
            # warm start: golden-section search on a small bracket around the last
            # minimum. The well drifts with V and the window shrinks, so a guess at or
            # past the window's edge is moved inside rather than dropped. A negative
            # minimum proves a stable cycle; a positive one may be the wrong local
            # minimum, so it is checked by a scan that also crowds the guess
            w = 0.05 * (b - a)
            inset = 1e-7 * (b - a)  # wells can hug the edge to ~1e-6 of the window
            xm = min(max(guess, a + inset), b - inset)
            xa, xb = max(a, xm - w), min(b, xm + w)
            ga, gm, gb = g(xa), g(xm), g(xb)
            warm = min((gm, xm), (ga, xa), (gb, xb))
            if gm <= ga and gm <= gb and gm < 1.0:  # (1.0 at all three: nothing returned)
                warm = _golden(g, xa, xm, xb, ga, gm, gb, tol=GOLDEN_TOL)
            if warm[0] < 0:
                # the sign is what the search needs; the value steers its secant steps.
                # Unbracketed, the minimum sits at the window's edge: no refinement
                return warm
            scanned = self._scan(g, a, b, around=xm, uniform=False)
            return scanned if scanned[0] <= warm[0] else warm
        return self._scan(g, a, b)

    def _scan(self, g, a, b, around=None, uniform=True):
        # Near V_c(up) the stable cycle's stick onset sits near the window's upper
        # edge, in a well of G a few 1e-3 of the window wide that drifts inwards as V
        # grows: a uniform scan steps over it (and found V_c(up) low by ~5e-5 relative
        # at tau~ = 0.06, alpha~ = 26.7, against the paper's ramps), so points also
        # crowd both edges and the last minimum
        width = b - a
        parts = [
            np.linspace(a, b, 13 if uniform else 2),
            a + width * np.geomspace(1e-6, 0.05, 4),
            b - width * np.geomspace(1e-6, 0.05, 8),
        ]
        if around is not None:
            step = width * np.geomspace(1e-6, 0.05, 7)
            parts += [around - step, around + step]
        xs = np.unique(np.clip(np.concatenate(parts), a, b))
        gs = np.array([g(x) for x in xs])
        i = int(np.argmin(gs))
        ia, ib = max(i - 1, 0), min(i + 1, xs.size - 1)
        if ia == i or ib == i:
            return float(gs[i]), float(xs[i])
        return _golden(g, xs[ia], xs[i], xs[ib], gs[ia], gs[i], gs[ib], tol=GOLDEN_TOL)


def _golden(g, a, m, b, ga, gm, gb, tol):
    """Brent-free golden-section refinement of a bracketed minimum (a < m < b)."""
    invphi = (math.sqrt(5.0) - 1.0) / 2.0
    best_x, best_g = m, gm
    for _ in range(60):
        if b - a < tol:
            break
        # parabolic step through the three points, fall back to golden section
        denom = (m - a) * (gm - gb) - (m - b) * (gm - ga)
        x = math.nan
        if denom != 0.0:
            x = m - 0.5 * ((m - a) ** 2 * (gm - gb) - (m - b) ** 2 * (gm - ga)) / denom
        if not (a < x < b) or abs(x - m) < 0.1 * tol:
            x = m + (1 - invphi) * (b - m) if (b - m) > (m - a) else m - (1 - invphi) * (m - a)
        gx = g(x)
        if gx < best_g:
            best_x, best_g = x, gx
        if x > m:
            if gx < gm:
                a, ga, m, gm = m, gm, x, gx
            else:
                b, gb = x, gx
        else:
            if gx < gm:
                b, gb, m, gm = m, gm, x, gx
            else:
                a, ga = x, gx
        if abs(gx - gm) < 1e-12 and b - a < 1e3 * tol:
            break
    return best_g, best_x


def critical_velocity_up(
    law: HealingMeltingLaw,
    nd: Dimensionless,
    *,
    tol: float = FAST_VC_TOL,
    rtol: float = FAST_RTOL,
    hint: float | None = None,
) -> tuple[float, int]:
    """V~_c(up): the largest V~ with a stable stick-slip cycle (overdamped block).

    Returns (V~_c(up), number of return-map evaluations). NaN, at once and with no
    evaluation, where the closed form has no Hopf point (steady sliding is stable at
    every V: k >= k_max for models I and II); see :func:`critical_velocities` for
    the flag that says so. ``hint`` is a guess of V~_c(up)/V~_H - 1 (e.g. from a
    neighbouring stiffness); it only changes where the bracket search starts, never
    the result beyond ``tol``.
    """
    up, pmap = _critical_velocity_up(law, nd, tol=tol, rtol=rtol, hint=hint)
    return up, 0 if pmap is None else pmap.evaluations


def _critical_velocity_up(law, nd, *, tol, rtol, hint):
    """(V~_c(up), the return map used, or None when there is no Hopf point)."""
    if nd.mass != 0.0:
        raise NotImplementedError("the fast V_c(up) method is for the overdamped block (M = 0)")
    vh = law.hopf_velocity(nd.tau, nd.alpha)
    if not vh > 0:
        # Steady sliding is stable at every V. Searching the stick window for a cycle
        # anyway (as calib once did, halving V from 1/(4 tau~) down to 1e-4 of it) found
        # none anywhere and cost seconds to minutes per point, each orbit relaxing to
        # steady sliding until the time cap.
        return math.nan, None
    pmap = _ReturnMap(nd, rtol)
    v_ceiling = 1.0 / (4.0 * nd.tau)  # above it the block can never stick
    # lower end: a velocity with a stable stick-slip cycle
    v_lo = vh * (1.0 - 1e-3)
    m_lo, x_lo = pmap.margin(v_lo)
    shrink = 0
    while not m_lo < 0:
        # no cycle just below V_H: look lower, down to 1e-4 of it; below that there
        # is no stick slip to find
        v_lo *= 0.5
        shrink += 1
        if shrink > 13:
            return math.nan, pmap
        m_lo, x_lo = pmap.margin(v_lo)
    # upper end: geometric steps until the cycle is gone
    step = 0.02 * v_lo
    if hint is not None and hint > 0 and v_lo > 0.5 * vh:
        v_try = vh * (1.0 + 0.9 * hint)
        m_try, x_try = pmap.margin(v_try, x_lo)
        if m_try < 0:
            v_lo, m_lo, x_lo = v_try, m_try, x_try
            step = max(0.2 * hint * vh, 4 * tol)
    v_hi = v_lo
    m_hi = m_lo
    guess = x_lo
    while m_hi < 0:
        v_lo, m_lo, x_lo = v_hi, m_hi, guess
        v_hi = min(v_hi + step, v_ceiling)
        m_hi, guess = pmap.margin(v_hi, x_lo)
        step *= 2.0
        if v_hi >= v_ceiling and m_hi < 0:
            return v_ceiling, pmap
    # refine: Illinois regula falsi where both margins are real numbers (model II's
    # fold), bisection where the upper one is "no returning orbit" (model I)
    w_lo, w_hi = m_lo, m_hi  # margins used in the secant, halved when one end sticks
    kept = 0
    for _ in range(200):
        if v_hi - v_lo <= tol:
            break
        if m_hi < 1.0 and m_lo < 0.0 and m_hi > 0.0:
            v = v_lo - w_lo * (v_hi - v_lo) / (w_hi - w_lo)
            v = min(max(v, v_lo + 1e-3 * (v_hi - v_lo)), v_hi - 1e-3 * (v_hi - v_lo))
        else:
            v = 0.5 * (v_lo + v_hi)
        m, x = pmap.margin(v, x_lo)
        if m < 0:
            v_lo, m_lo, x_lo = v, m, x
            w_lo = m
            if kept == -1:
                w_hi *= 0.5
            kept = -1
        else:
            v_hi, m_hi = v, m
            w_hi = m
            if kept == 1:
                w_lo *= 0.5
            kept = 1
        if m_hi < 1.0 and m_lo < 0.0 and abs(m) < 1e-9:
            break
    # the first velocity known to have no stable cycle: "no longer resticks". Below V_H
    # steady sliding is unstable, so V_c(up) >= V_H whatever the search found (it can
    # miss cycles whose stick onsets crowd the window edge, within ~0.1 % of k_max)
    if v_hi < vh:
        v_hi = vh
    return v_hi, pmap


def critical_velocities(
    law: HealingMeltingLaw,
    nd: Dimensionless,
    *,
    tol: float = FAST_VC_TOL,
    rtol: float = FAST_RTOL,
    hint: float | None = None,
) -> CriticalVelocities:
    """V~_H, V~_c(up) (fast return-map method) and V~_c(down) = V~_H.

    Without a Hopf point all three are NaN and ``stable_at_all_velocities`` is True,
    found from the closed form alone.
    """
    vh = law.hopf_velocity(nd.tau, nd.alpha)
    up, pmap = _critical_velocity_up(law, nd, tol=tol, rtol=rtol, hint=hint)
    return CriticalVelocities(
        hopf=vh,
        up=up,
        down=vh if vh > 0 else math.nan,
        method="fast",
        tolerance=tol,
        evaluations=0 if pmap is None else pmap.evaluations,
        steps=0 if pmap is None else pmap.steps,
        stable_at_all_velocities=pmap is None,
    )


def critical_velocities_sweep(
    law: HealingMeltingLaw, nds, *, tol: float = FAST_VC_TOL, rtol: float = FAST_RTOL
) -> list[CriticalVelocities]:
    """:func:`critical_velocities` at a sequence of (tau~, alpha~), e.g. a phase diagram
    in order of k: each search starts from the previous point's relative loop width."""
    out = []
    hint = None
    for nd in nds:
        cv = critical_velocities(law, nd, tol=tol, rtol=rtol, hint=hint)
        out.append(cv)
        if cv.hopf > 0 and cv.up > 0:
            hint = cv.up / cv.hopf - 1.0
    return out
