"""Closed forms of the bifurcation analysis, dimensional and dimensionless.

Equation numbers are those of Batista & Carlson, Phys. Rev. E 58, 4985 (1998).
Two printed results are corrected here, after measurement (SPEC.md section 4):

* The dimensional Hopf points (17) and (25) are right only for theta_M = 1.
  Undoing the scalings (6) and (18) exactly gives, with Delta = theta_M - theta_m,

      V_H(I)  = Delta/(alpha tau) [1 - k/(Delta (sigma alpha - beta/tau))]
      V_H(II) = 1/(alpha tau) [sqrt(sigma Delta^2 alpha tau/(k tau + beta Delta)) - 1]

  which reduce to (17) and (25) at theta_m = 0, theta_M = 1 (tested), and agree
  with the numerically located zero of Tr J of the dimensional system (tested).
* The first Lyapunov coefficient of model II is a1 = (3 alpha/8)(1 + 1/tau), not
  (alpha/8)(3/tau - 1) as printed in (26)/(A11): (A9) was applied with the
  rotation of (A8) the wrong way round. Model II's Hopf bifurcation is therefore
  subcritical for every parameter set.
"""

from __future__ import annotations

import math

import numpy as np

from calib.models import FrictionLaw, FrictionParameters, get_law

# ----------------------------------------------------------------------------------------
# dimensional closed forms (vectorised over k and the parameters)


def hopf_velocity(law, tau, alpha, k, *, load=0.1, beta=6e4, theta_m=0.0, theta_M=1.0):
    """Hopf velocity V_H in m/s (general forms of eqs. 17 and 25); NaN where k >= k_max.

    Parameters
    ----------
    law : FrictionLaw or str
        Model I or II.
    tau : float or array
        Healing time, s.
    alpha : float or array
        Inverse melting length, 1/m.
    k : float or array
        Stiffness, N/m.
    load, beta, theta_m, theta_M : float or array
        sigma (N), beta (N s/m) and the state bounds.
    """
    law = get_law(law)
    tau, alpha, k = np.asarray(tau, float), np.asarray(alpha, float), np.asarray(k, float)
    delta = np.asarray(theta_M, float) - np.asarray(theta_m, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        if law.name == "I":
            v = delta / (alpha * tau) * (1.0 - k / (delta * (load * alpha - beta / tau)))
            v = np.where(load * alpha - beta / tau > 0, v, np.nan)
        elif law.name == "II":
            s = load * delta**2 * alpha * tau / (k * tau + beta * delta)
            v = (np.sqrt(s) - 1.0) / (alpha * tau)
        else:
            return _hopf_velocity_generic(law, tau, alpha, k, load, beta, theta_m, theta_M)
    v = np.where(v > 0, v, np.nan)
    return v[()] if v.ndim == 0 else v


def _hopf_velocity_generic(law, tau, alpha, k, load, beta, theta_m, theta_M):
    tau, alpha, k = np.broadcast_arrays(tau, alpha, k)
    out = np.empty(tau.shape)
    for i in np.ndindex(tau.shape):
        p = FrictionParameters(
            tau=float(tau[i]),
            alpha=float(alpha[i]),
            load=float(load),
            beta=float(beta),
            theta_m=float(theta_m),
            theta_M=float(theta_M),
        )
        nd = law.dimensionless(p, float(k[i]))
        out[i] = law.hopf_velocity(nd.tau, nd.alpha) * law.scales(p, float(k[i])).velocity
    return out[()] if out.ndim == 0 else out


def hopf_velocity_printed(law, tau, alpha, k, *, load=0.1, beta=6e4, theta_M=1.0):
    """Eqs. (17) and (25) exactly as printed (theta_m = 0); right only for theta_M = 1."""
    law = get_law(law)
    with np.errstate(invalid="ignore", divide="ignore"):
        if law.name == "I":
            return theta_M**2 / (alpha * tau) * (1 - k / ((load * alpha - beta / tau) * theta_M))
        return (
            theta_M
            / (alpha * tau)
            * (np.sqrt(alpha * tau * load * theta_M / (k * tau + beta)) - 1.0)
        )


def k_max(law, tau, alpha, *, load=0.1, beta=6e4, theta_m=0.0, theta_M=1.0):
    """Largest stiffness with a Hopf point, N/m (V_H = 0 there; no stick slip above it).

    Model I: Delta (sigma alpha - beta/tau); model II: Delta (sigma Delta alpha - beta/tau).
    """
    law = get_law(law)
    delta = theta_M - theta_m
    if law.name == "I":
        return delta * (load * alpha - beta / tau)
    if law.name == "II":
        return delta * (load * delta * alpha - beta / tau)
    raise NotImplementedError(f"k_max has no closed form for law {law.name}")


def t_star(tau, theta0, *, theta_m=0.0, theta_M=1.0):
    """Time for a film at rest to heal past its midpoint from theta0, s (eq. 5).

    t* = tau/(theta_M - theta_m) ln[(theta_M - theta0)/(theta0 - theta_m)].
    """
    theta0 = np.asarray(theta0, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return tau / (theta_M - theta_m) * np.log((theta_M - theta0) / (theta0 - theta_m))


def steady_state_theta(law, tau, alpha, V, *, load=0.1, beta=6e4, theta_m=0.0, theta_M=1.0):
    """theta_ss at drive V (m/s), dimensional (eqs. 10 and 21 in dimensional units)."""
    law = get_law(law)
    delta = theta_M - theta_m
    # alpha~ tau~ V~ = alpha tau V Delta^(p - 1), whatever k
    a_t_v = alpha * tau * np.asarray(V, float) * delta ** (law.exponent - 1.0)
    if law.name == "I":
        th = np.maximum(1.0 - a_t_v, 0.0)
    elif law.name == "II":
        th = 1.0 / (1.0 + a_t_v)
    else:
        raise NotImplementedError(f"no closed-form steady state for law {law.name}")
    return theta_m + delta * th


# ----------------------------------------------------------------------------------------
# normal forms (dimensionless)


def _sliding_field(law: FrictionLaw, tau: float, alpha: float, V: float):
    """The sliding vector field in the paper's (U, theta) frame, centred at steady state."""
    th_ss = law.steady_state(tau, alpha, V)
    u_ss = -(th_ss + V)
    p = law.exponent

    def field(x, y):
        u = u_ss + x
        th = th_ss + y
        v = -u - th  # slip speed (f = -U)
        melt = th**p if p != 0 else 1.0
        return np.array([-u - th - V, th * ((1.0 - th) / tau - alpha * melt * v)])

    return field


def normal_form_basis(law: FrictionLaw, tau: float, alpha: float, V: float):
    """(S, gamma, Omega) with S^-1 J S = [[gamma, Omega], [-Omega, gamma]] (eqs. A4-A6)."""
    J = np.array(law.jacobian(tau, alpha, V))
    gamma = 0.5 * np.trace(J)
    omega2 = np.linalg.det(J) - gamma**2
    if omega2 <= 0:
        raise ValueError("the steady state is not a focus here (no rotation)")
    omega = math.sqrt(omega2)
    S = np.array([[1.0, 0.0], [-(1.0 + gamma), -omega]])  # (A5)
    return S, gamma, omega


def lyapunov_coefficient_numeric(law: FrictionLaw, tau: float, alpha: float) -> float:
    """First Lyapunov coefficient a1 at the Hopf point, evaluated numerically.

    The nonlinear part of the sliding field is transformed with S of (A5) into the
    (w, z) coordinates of (A8), whose linear part at the Hopf point is
    [[0, Omega], [-Omega, 0]]: the standard form x' = -omega y + f, y' = omega x + g
    with omega = -Omega. The standard coefficient (Guckenheimer & Holmes 3.4.11)

        a1 = (f_xxx + f_xyy + g_xxy + g_yyy)/16
             + [f_xy (f_xx + f_yy) - g_xy (g_xx + g_yy) - f_xx g_xx + f_yy g_yy]/(16 omega)

    is evaluated by central differences (exact up to rounding for models I and II,
    whose fields are cubic polynomials).
    """
    vh = law.hopf_velocity(tau, alpha)
    if not vh > 0:
        return math.nan
    field = _sliding_field(law, tau, alpha, vh)
    S, _, Omega = normal_form_basis(law, tau, alpha, vh)
    S_inv = np.linalg.inv(S)
    J = np.array(law.jacobian(tau, alpha, vh))

    def nonlinear(w, z):
        xy = S @ np.array([w, z])
        return S_inv @ (field(*xy) - J @ xy)

    h = 1e-3

    def d(i, nw, nz):
        # mixed central difference of order (nw, nz) of component i at the origin
        total = 0.0
        for sw, cw in _stencil(nw):
            for sz, cz in _stencil(nz):
                total += cw * cz * nonlinear(sw * h, sz * h)[i]
        return total / h ** (nw + nz)

    fxx, fyy, fxy = d(0, 2, 0), d(0, 0, 2), d(0, 1, 1)
    gxx, gyy, gxy = d(1, 2, 0), d(1, 0, 2), d(1, 1, 1)
    fxxx, fxyy, gxxy, gyyy = d(0, 3, 0), d(0, 1, 2), d(1, 2, 1), d(1, 0, 3)
    omega = -Omega
    return (fxxx + fxyy + gxxy + gyyy) / 16.0 + (
        fxy * (fxx + fyy) - gxy * (gxx + gyy) - fxx * gxx + fyy * gyy
    ) / (16.0 * omega)


def _stencil(order: int):
    """Central-difference stencil (offsets, weights) of a derivative of ``order`` <= 3."""
    return {
        0: ((0, 1.0),),
        1: ((-1, -0.5), (1, 0.5)),
        2: ((-1, 1.0), (0, -2.0), (1, 1.0)),
        3: ((-2, -0.5), (-1, 1.0), (1, -1.0), (2, 0.5)),
    }[order]


def unstable_cycle_radius(law: FrictionLaw, tau: float, alpha: float, V: float) -> float:
    """Normal-form estimate r = sqrt(-gamma/a1) of the unstable cycle near V_H (eq. A12).

    gamma is Tr J/2 at V~ (exact, not linearised in V - V_H) and a1 is the
    law's first Lyapunov coefficient. NaN where no unstable cycle is predicted.
    """
    a1 = law.lyapunov_coefficient(tau, alpha)
    (a, _), (_, dd) = law.jacobian(tau, alpha, V)
    gamma = 0.5 * (a + dd)
    if not (a1 > 0 and gamma < 0):
        return math.nan
    return math.sqrt(-gamma / a1)
