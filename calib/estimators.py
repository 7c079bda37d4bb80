"""Estimators: tau and alpha from V_c(k) (eqs. 17, 25 and the simulation), power laws,
and tau from the stop-start stiction onset via t* (eq. 5).

Stages, reported side by side:

* ``analytic`` -- weighted least squares of the closed-form Hopf velocity
  (general forms of eqs. 17 and 25) to every point, as in the paper;
* ``simulation`` -- the same fit with what the simulation predicts for the measured
  quantity: V_c(up) for upward sweeps (model II is hysteretic, so eq. 25 gives
  V_H, not V_c(up)), V_H for downward sweeps (:mod:`calib.likelihood`).

Fits run in log10 tau and log10 alpha from a grid of starting points and keep the
best (a local minimum is not reported as the fit); standard errors come from the
covariance, and profile-likelihood 95 % intervals from lmfit's ``conf_interval``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from calib.errors import CalibError
from calib.likelihood import (
    CriticalVelocityModel,
    FixedParameters,
    ParameterLayout,
    VcLogLikelihood,
    VcObservations,
)


@dataclass(frozen=True)
class Estimate:
    """A value with its standard error (SI) and a 95 % interval (profile likelihood)."""

    value: float
    stderr: float
    ci95: tuple[float, float] = (math.nan, math.nan)

    def as_dict(self) -> dict:
        return {"value": self.value, "stderr": self.stderr, "ci95": list(self.ci95)}


@dataclass(frozen=True)
class VcFit:
    """Outcome of one least-squares fit of tau, alpha to V_c(k)."""

    model: str
    stage: str
    tau: Estimate
    alpha: Estimate
    noise: float | None  # fitted relative noise when the data state no errors
    chi2: float
    n_points: int
    aic: float
    bic: float
    correlation: float
    flagged: tuple[str, ...] = ()
    x: tuple[float, ...] = ()  # best (log10 tau, log10 alpha)
    notes: tuple[str, ...] = field(default=())

    def as_dict(self) -> dict:
        return {
            "tau": self.tau.as_dict(),
            "alpha": self.alpha.as_dict(),
            "noise": self.noise,
            "chi2": self.chi2,
            "n_points": self.n_points,
            "aic": self.aic,
            "bic": self.bic,
            "correlation_tau_alpha": self.correlation,
            "ci95": {"tau": list(self.tau.ci95), "alpha": list(self.alpha.ci95)},
            "flagged": list(self.flagged),
            "notes": list(self.notes),
        }


def _check_identifiable(data: VcObservations) -> None:
    if data.n < 2:
        raise CalibError(
            f"cannot fit tau and alpha to {data.n} critical-velocity point(s): "
            "at least 2 stiffnesses are needed (3 or more to judge the fit)"
        )
    if np.unique(data.k).size < 2:
        raise CalibError(
            "all critical velocities are at one stiffness: tau and alpha are not "
            "identifiable from V_c(k) at a single k"
        )


def fit_critical_velocities(
    law: str,
    data: VcObservations,
    fixed: FixedParameters,
    *,
    stage: str = "analytic",
    start: tuple[float, float] | None = None,
    profile: bool = True,
) -> VcFit:
    """Weighted least squares of V_c(k) for one law (see the module docstring).

    Parameters
    ----------
    law : {'I', 'II'}
    data : VcObservations
    fixed : FixedParameters
        load (N), beta (N s/m), theta_m, theta_M, held fixed here.
    stage : {'analytic', 'simulation'}
    start : (log10 tau [s], log10 alpha [1/m]), optional
        Start of the local fit; default: the best of a grid of starts.
    """
    import lmfit

    _check_identifiable(data)
    method = "analytic" if stage == "analytic" else "emulator"
    model = CriticalVelocityModel(law, method=method)
    layout = ParameterLayout(("log10_tau", "log10_alpha"))
    ll = VcLogLikelihood(model, data, fixed, layout)
    rel = data.Vc_err is None

    def residual(params):
        x = np.array([[params["log10_tau"].value, params["log10_alpha"].value]])
        pred, _, _ = ll.predict(x)
        sigma = data.Vc if rel else data.Vc_err
        return (data.Vc - pred[0]) / sigma

    def fit_from(x0):
        params = lmfit.Parameters()
        params.add("log10_tau", value=x0[0], min=-6, max=6)
        params.add("log10_alpha", value=x0[1], min=0, max=12)
        return lmfit.minimize(residual, params, method="leastsq", scale_covar=rel)

    starts = _grid_starts(law, data, fixed) if start is None else [start]
    best = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for x0 in starts:
            res = fit_from(x0)
            if best is None or res.chisqr < best.chisqr:
                best = res
    # polish from the best start with the other stage's optimum, if given
    lt, la = best.params["log10_tau"].value, best.params["log10_alpha"].value
    chi_raw = float(best.chisqr)
    if rel:
        noise = math.sqrt(chi_raw / max(data.n - 2, 1))
        chi2 = chi_raw / noise**2
    else:
        noise, chi2 = None, chi_raw

    def stderr_of(name, value_log):
        s = best.params[name].stderr
        return math.nan if s is None else float(10**value_log * math.log(10) * s)

    corr = math.nan
    if best.params["log10_tau"].correl:
        corr = float(best.params["log10_tau"].correl.get("log10_alpha", math.nan))
    ci = {"log10_tau": (math.nan, math.nan), "log10_alpha": (math.nan, math.nan)}
    notes = []
    if profile and best.errorbars:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                mini = lmfit.Minimizer(residual, best.params, scale_covar=rel)
                out = lmfit.conf_interval(
                    mini, best, sigmas=[0.95], maxiter=200, prob_func=None if rel else _chi2_profile
                )
            for name in ci:
                lo = [v for p, v in out[name] if p > 0 and v < best.params[name].value]
                hi = [v for p, v in out[name] if p > 0 and v > best.params[name].value]
                if lo and hi:
                    ci[name] = (10 ** min(lo), 10 ** max(hi))
        except (ValueError, lmfit.minimizer.MinimizerException) as exc:
            notes.append(f"profile-likelihood interval not available: {exc}")
    elif not best.errorbars:
        notes.append("covariance not available (the fit is not identifiable near the optimum)")
    # flag points the fitted law cannot explain: beyond its k_max
    pred, _, _ = ll.predict(np.array([[lt, la]]))
    flagged = tuple(
        f"k = {k:.4g} N/m is at or above this fit's k_max: model {law} predicts no stick slip "
        "there (V_c = 0)"
        for k, v in zip(data.k, pred[0], strict=True)
        if v <= 0
    )
    n = data.n
    loglike = (
        -0.5 * chi2
        - n * 0.5 * math.log(2 * math.pi)
        - float(np.sum(np.log(data.Vc * noise if rel else data.Vc_err)))
    )
    n_par = 3 if rel else 2
    return VcFit(
        model=law,
        stage=stage,
        tau=Estimate(10**lt, stderr_of("log10_tau", lt), ci["log10_tau"]),
        alpha=Estimate(10**la, stderr_of("log10_alpha", la), ci["log10_alpha"]),
        noise=noise,
        chi2=float(chi2),
        n_points=n,
        aic=float(2 * n_par - 2 * loglike),
        bic=float(n_par * math.log(n) - 2 * loglike),
        correlation=corr,
        flagged=flagged,
        x=(float(lt), float(la)),
        notes=tuple(notes),
    )


def _chi2_profile(best_fit, new_fit):
    """Likelihood-ratio probability for stated errors: Delta chi^2 ~ chi^2(n fixed).

    lmfit's default is an F-test that rescales by chi^2/dof (right when the noise is
    estimated from the residuals, as without Vc_err); with stated errors the profile
    interval must use them as they are, like the covariance errors beside it.
    """
    from scipy.stats import chi2

    n_fixed = max(best_fit.nvarys - new_fit.nvarys, 1)
    return chi2.cdf(max(new_fit.chisqr - best_fit.chisqr, 0.0), n_fixed)


def _grid_starts(law, data: VcObservations, fixed: FixedParameters):
    """Starting points: a coarse grid in (log10 tau, log10 alpha) ranked by chi^2."""
    model = CriticalVelocityModel(law, method="analytic")
    layout = ParameterLayout(("log10_tau", "log10_alpha"))
    ll = VcLogLikelihood(model, data, fixed, layout)
    lt, la = np.meshgrid(np.linspace(-3, 3, 25), np.linspace(2, 10, 33), indexing="ij")
    x = np.column_stack([lt.ravel(), la.ravel()])
    pred, _, _ = ll.predict(x)
    sigma = data.Vc if data.Vc_err is None else data.Vc_err
    chi = np.sum(((data.Vc[None, :] - pred) / sigma[None, :]) ** 2, axis=1)
    order = np.argsort(chi)
    picked = []
    for i in order:
        if all(np.hypot(*(x[i] - x[j])) > 0.6 for j in picked):
            picked.append(i)
        if len(picked) == 5:
            break
    return [tuple(x[i]) for i in picked]


@dataclass(frozen=True)
class PowerLaw:
    """V_c ~ k^-gamma over a k range, with the fitted laws' local exponents."""

    gamma: Estimate
    k_range: tuple[float, float]
    n_points: int
    local_exponents: dict

    def as_dict(self) -> dict:
        return {
            "gamma": self.gamma.as_dict(),
            "k_range": list(self.k_range),
            "n_points": self.n_points,
            "local_exponents": self.local_exponents,
        }


def fit_power_law(
    data: VcObservations,
    k_range=None,
    fits: dict | None = None,
    fixed: FixedParameters | None = None,
) -> PowerLaw:
    """Weighted linear fit of ln V_c = c - gamma ln k (95 % t interval).

    ``fits`` maps model names to their :class:`VcFit`; each one's local exponent
    -d ln V_c/d ln k at the geometric middle of the range is reported beside gamma.
    """
    from scipy import stats

    k, v = data.k, data.Vc
    lo, hi = (k.min(), k.max()) if k_range is None else k_range
    sel = (k >= lo) & (k <= hi) & (v > 0)
    if np.count_nonzero(sel) < 3 or np.unique(k[sel]).size < 3:
        raise CalibError("a power law V_c ~ k^-gamma needs at least 3 stiffnesses in its range")
    x = np.log(k[sel])
    y = np.log(v[sel])
    w = np.ones_like(x) if data.Vc_err is None else (v[sel] / data.Vc_err[sel]) ** 2
    W = np.sum(w)
    xm, ym = np.sum(w * x) / W, np.sum(w * y) / W
    sxx = np.sum(w * (x - xm) ** 2)
    slope = np.sum(w * (x - xm) * (y - ym)) / sxx
    resid = y - (ym + slope * (x - xm))
    dof = x.size - 2
    if data.Vc_err is None:
        s2 = np.sum(w * resid**2) / max(dof, 1)
        se = math.sqrt(s2 / sxx)
        t = stats.t.ppf(0.975, max(dof, 1))
    else:
        se = math.sqrt(1.0 / sxx)
        t = 1.959963984540054
    gamma = -slope
    local = {}
    if fits and fixed is not None:
        km = math.sqrt(lo * hi)
        for name, fit in fits.items():
            model = CriticalVelocityModel(
                name, method="analytic" if fit.stage == "analytic" else "emulator"
            )
            ks = np.array([km / 1.01, km * 1.01])
            pred, _ = model.predict(
                ks,
                np.ones(2, bool),
                fit.tau.value,
                fit.alpha.value,
                load=fixed.load,
                beta=fixed.beta,
                theta_m=fixed.theta_m,
                theta_M=fixed.theta_M,
            )
            p = pred[0]
            local[name] = (
                float(-(math.log(p[1]) - math.log(p[0])) / (math.log(ks[1]) - math.log(ks[0])))
                if np.all(p > 0)
                else None
            )
    return PowerLaw(
        gamma=Estimate(float(gamma), float(se), (float(gamma - t * se), float(gamma + t * se))),
        k_range=(float(lo), float(hi)),
        n_points=int(x.size),
        local_exponents=local,
    )


# ----------------------------------------------------------------------------------------
# stop-start


@dataclass(frozen=True)
class StopStartFit:
    """Onset of the stiction spike and tau from t* = tau_N (eq. 5)."""

    onset_time: Estimate  # tau_N, s
    tau_from_tstar: Estimate  # s
    theta_at_stop: float
    amplitude: float  # N
    width: float  # in ln(stop time)
    tau_simulation: Estimate | None = None
    chi2: float = math.nan
    n_points: int = 0

    def as_dict(self) -> dict:
        out = {
            "onset_time": self.onset_time.as_dict(),
            "tau_from_tstar": self.tau_from_tstar.as_dict(),
            "theta_at_stop": self.theta_at_stop,
            "amplitude": self.amplitude,
            "width_ln_time": self.width,
            "chi2": self.chi2,
            "n_points": self.n_points,
        }
        if self.tau_simulation is not None:
            out["tau_simulation"] = self.tau_simulation.as_dict()
        return out


def _step(log_t, amplitude, log_onset, width):
    return amplitude / (1.0 + np.exp(-(log_t - log_onset) / width))


def fit_stop_start_onset(stop_time, spike, spike_err=None):
    """Fit a smooth step in ln(stop time) to spike heights: returns (tau_N, its stderr,
    amplitude, width, chi2). tau_N is the stop time at half the step."""
    from scipy.optimize import curve_fit

    t = np.asarray(stop_time, float)
    y = np.asarray(spike, float)
    if t.size < 4:
        raise CalibError("the stop-start onset fit needs at least 4 stop times")
    lt = np.log(t)
    amp0 = max(float(np.max(y)), 1e-30)
    half = lt[np.argmin(np.abs(y - 0.5 * amp0))]
    sigma = None if spike_err is None else np.asarray(spike_err, float)
    best = None
    for w0 in (0.1, 0.3, 1.0):
        try:
            popt, pcov = curve_fit(
                _step,
                lt,
                y,
                p0=(amp0, half, w0),
                sigma=sigma,
                absolute_sigma=sigma is not None,
                bounds=([0, lt.min() - 5, 1e-3], [10 * amp0, lt.max() + 5, 10.0]),
                maxfev=20000,
            )
        except RuntimeError:
            continue
        r = (y - _step(lt, *popt)) / (1.0 if sigma is None else sigma)
        chi = float(np.sum(r * r))
        if best is None or chi < best[2]:
            best = (popt, pcov, chi)
    if best is None:
        raise CalibError("the stop-start data show no step (no stiction onset) to fit")
    popt, pcov, chi = best
    se_log = math.sqrt(pcov[1, 1]) if np.isfinite(pcov[1, 1]) else math.nan
    onset = math.exp(popt[1])
    return onset, onset * se_log, float(popt[0]), float(popt[2]), chi


def tau_from_onset(onset, onset_err, law, alpha, V, fixed: FixedParameters):
    """Solve t*(tau; theta_0 = theta_ss(V)) = tau_N for tau (eq. 5); theta_ss depends on tau.

    Returns (tau, stderr, theta_0). The error propagates that of tau_N only.
    """
    from scipy.optimize import brentq

    from calib.analysis import steady_state_theta, t_star

    def g(log_tau):
        tau = 10**log_tau
        th0 = steady_state_theta(
            law,
            tau,
            alpha,
            V,
            load=fixed.load,
            beta=fixed.beta,
            theta_m=fixed.theta_m,
            theta_M=fixed.theta_M,
        )
        return float(t_star(tau, th0, theta_m=fixed.theta_m, theta_M=fixed.theta_M)) - onset

    grid = np.linspace(-4, 4, 161)
    vals = np.array([g(x) for x in grid])
    ok = np.isfinite(vals)
    idx = np.nonzero(ok[:-1] & ok[1:] & (np.sign(vals[:-1]) != np.sign(vals[1:])))[0]
    if idx.size == 0:
        raise CalibError(
            "no healing time tau reproduces the stop-start onset via t* (eq. 5) at this V: "
            "the film is too melted (theta_ss near theta_m) or too healed at the stopping speed"
        )
    i = idx[0]
    lt = brentq(g, grid[i], grid[i + 1], xtol=1e-12)
    tau = 10**lt
    h = 1e-5
    d = (g(lt + h) - g(lt - h)) / (2 * h)  # d(t*)/d(log10 tau)
    se = tau * math.log(10) * abs(onset_err / d) if d != 0 else math.nan
    th0 = float(
        steady_state_theta(
            law,
            tau,
            alpha,
            V,
            load=fixed.load,
            beta=fixed.beta,
            theta_m=fixed.theta_m,
            theta_M=fixed.theta_M,
        )
    )
    return tau, se, th0


def fit_stop_start_simulation(table, law, alpha, tau0, fixed: FixedParameters):
    """Fit tau to the spike heights with the simulated stop-start protocol (alpha fixed)."""
    from scipy.optimize import least_squares

    from calib.models import FrictionParameters
    from calib.simulate.protocols import stop_start

    t = np.asarray(table.stop_time)
    y = np.asarray(table.spike)
    err = np.asarray(table.spike_err) if table.spike_err is not None else None
    k = float(np.asarray(table.k)[0])
    V = float(np.asarray(table.V)[0])

    def residual(x):
        p = FrictionParameters(
            tau=10 ** x[0],
            alpha=alpha,
            load=fixed.load,
            beta=fixed.beta,
            theta_m=fixed.theta_m,
            theta_M=fixed.theta_M,
        )
        model = stop_start(law, p, k, V, t).spike
        r = y - model
        return r / err if err is not None else r

    best = None
    for x0 in (math.log10(tau0), math.log10(tau0) - 0.5, math.log10(tau0) + 0.5):
        res = least_squares(residual, [x0], diff_step=1e-3, bounds=([-4], [4]))
        if best is None or res.cost < best.cost:
            best = res
    lt = float(best.x[0])
    J = best.jac
    dof = max(t.size - 1, 1)
    s2 = 1.0 if err is not None else 2 * best.cost / dof
    try:
        cov = np.linalg.inv(J.T @ J) * s2
        se = 10**lt * math.log(10) * math.sqrt(cov[0, 0])
    except np.linalg.LinAlgError:
        se = math.nan
    return Estimate(10**lt, float(se)), float(2 * best.cost)
