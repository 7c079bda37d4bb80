"""Estimators: least squares of a law's parameters on a Problem, power laws, and the
stop-start estimators of tau (onset via t*, eq. 5, and the simulated protocol).

Least squares (:func:`fit_least_squares`) work for any law and observables:

* stage ``analytic`` -- the observables' closed forms (for V_c(k): the Hopf velocity,
  general forms of eqs. 17 and 25, for every point, as in the paper);
* stage ``simulation`` -- what the simulation predicts for the measured quantity
  (V_c(up) for upward sweeps: model II is hysteretic, so eq. 25 gives V_H, not V_c(up)).

Fits run in the sampled coordinates of the Problem (log10 of log-scale parameters).
Where the observables give exact derivatives and closed-form guesses (friction
records: the engine's forward sensitivities, :meth:`Observable.residual_jacobian`),
the local fit (Levenberg-Marquardt with the exact Jacobian) starts from the guesses
and from the best node of a grid, and the global search for starts runs only when a
stated check of that optimum fails (:func:`_checks`; the fit's notes say which). Else,
and for the other observables, the fit starts from the best distinct points of a
global search and of a grid over each parameter's search range, ranked at the cheapest
stage, and keeps the best (a local minimum is not reported as the fit). Standard
errors come from the covariance and 95 % intervals from the profile likelihood
(lmfit's ``conf_interval``).
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Sequence

import numpy as np

from calib.errors import CalibError
from calib.problem import Problem
from calib.results import Estimate, PowerLaw, StageFit

#: starting points of a least-squares fit kept from the grid, and their distance apart
N_STARTS = 5
START_SEPARATION = 0.6
#: largest starting grid evaluated at the closed-form stage
MAX_GRID = 20_000


def _check_identifiable(problem: Problem) -> None:
    if len(problem.observables) == 1:
        why = problem.observables[0].identifiability(problem.law)
        if why:
            raise CalibError("; ".join(why))
    n_fit = sum(c.source in FITTED_SOURCES for c in problem.coordinates)
    if problem.n_data < n_fit:
        raise CalibError(
            f"cannot fit {n_fit} parameters of law {problem.law.key} to {problem.n_data} "
            "data point(s)"
        )


#: the coordinates least squares fit: the law's, header parameters set free, and nuisance
#: parameters that enter the prediction
FITTED_SOURCES = ("law", "free", "model")


class _LeastSquares:
    """Residuals of a Problem over the law's fitted coordinates (others held)."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.coords = [c for c in problem.coordinates if c.source in FITTED_SOURCES]
        self.names = [c.name for c in self.coords]
        self.stated = None

    def values(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Physical values for coordinate rows ``x`` (n, n_fit); others at their values."""
        law, p = self.problem.law, self.problem
        x = np.atleast_2d(x)
        out = {c.spec.name: c.spec.from_sampled(x[:, i]) for i, c in enumerate(self.coords)}
        for s in law.specs:
            if s.name not in out:
                out[s.name] = np.full(x.shape[0], p.value_of(s.name))
        return out

    def scaled(self, x: np.ndarray, stage: str):
        """(R (n, n_data), scales (n_data,), all stated) at coordinate rows ``x``."""
        vals = self.values(x)
        parts = [o.residuals(self.problem.law, vals, stage) for o in self.problem.observables]
        R = np.concatenate([r for r, _, _ in parts], axis=1)
        scale = np.concatenate([s for _, s, _ in parts])
        return R, scale, all(st for _, _, st in parts)

    def residual(self, params) -> np.ndarray:
        x = np.array([[params[n].value for n in self.names]])
        R, _, _ = self.scaled(x, self.problem.stage)
        return R[0]

    @property
    def exact(self) -> bool:
        """Whether every observable gives exact derivatives of its residuals."""
        from calib.observables.base import Observable

        return all(
            type(o).residual_jacobian is not Observable.residual_jacobian
            for o in self.problem.observables
        )

    def jacobian(self, params) -> np.ndarray:
        """d residual/d coordinate (n_data, varying coordinates) at lmfit ``params``: the
        observables' exact derivatives (lmfit's ``Dfun``; the columns of the parameters
        that vary, in order, so that profiles which hold one fixed get theirs)."""
        x = np.array([[params[n].value for n in self.names]])
        vals = self.values(x)
        law, stage = self.problem.law, self.problem.stage
        parts = []
        for o in self.problem.observables:
            _, J = o.residual_jacobian(law, vals, stage, self.coords)
            scale, _ = o.noise_scale()
            parts.append(J / scale[:, None])
        J = np.concatenate(parts, axis=0)
        return J[:, [i for i, n in enumerate(self.names) if params[n].vary]]


def grid_starts(problem: Problem, n: int = N_STARTS) -> list[tuple[float, ...]]:
    """Starting points: the best distinct nodes of a grid over the search ranges.

    The grid is ranked by chi^2 at the closed-form stage where every observable has
    one (cheap), else at the problem's stage.
    """
    ls = _LeastSquares(problem)
    axes = []
    for c in ls.coords:
        lo, hi = c.spec.search_range
        if c.spec.scale == "log":
            lo, hi = math.log10(lo), math.log10(hi)
        axes.append(np.linspace(lo, hi, c.spec.grid_points))
    closed = all(o.has_closed_form for o in problem.observables)
    size = math.prod(a.size for a in axes)
    if not closed or size > MAX_GRID:
        # too many nodes to simulate: a scrambled Sobol sample of the box instead
        from scipy.stats import qmc

        count = 64 if not closed else MAX_GRID
        sample = qmc.Sobol(len(axes), scramble=True, seed=0).random(count)
        x = np.column_stack(
            [a[0] + u * (a[-1] - a[0]) for a, u in zip(axes, sample.T, strict=True)]
        )
    else:
        mesh = np.meshgrid(*axes, indexing="ij")
        x = np.column_stack([m.ravel() for m in mesh])
    stage = "analytic" if closed else problem.stage
    with np.errstate(all="ignore"):
        R, _, _ = ls.scaled(x, stage)
    chi = np.sum(R * R, axis=1)
    chi = np.where(np.isfinite(chi), chi, np.inf)
    order = np.argsort(chi)
    picked: list[int] = []
    for i in order:
        if all(math.dist(x[i], x[j]) > START_SEPARATION for j in picked):
            picked.append(i)
        if len(picked) == n:
            break
    return [tuple(x[i]) for i in picked]


def global_starts(problem: Problem, n: int = 3, *, seconds: float = 5.0) -> list[tuple]:
    """The best distinct optima of chi^2 over the whole search box, found globally
    (differential evolution and multi-start local searches, :func:`calib.optimize.find_modes`).

    A local fit from a grid can stay in a secondary optimum: on the shipped hexadecane
    table, model I's grid start led to tau = 3.755 s (chi^2 = 1194), while the global
    search finds tau = 3.326 s (chi^2 = 340). The budget of evaluations is set from
    the observables' nominal cost of one (:meth:`Observable.nominal_cost`), so that the
    search takes about ``seconds``; it is not timed, so the same data give the same
    starts on any machine.
    """
    from calib.optimize import find_modes
    from calib.priors import JointPrior, Uniform

    ls = _LeastSquares(problem)
    bounds = []
    for c in ls.coords:
        lo, hi = c.spec.search_range
        if c.spec.scale == "log":
            lo, hi = math.log10(lo), math.log10(hi)
        bounds.append(Uniform(lo, hi))
    box = JointPrior(tuple(ls.names), tuple(bounds))

    def log_density(x):
        with np.errstate(all="ignore"):
            R, _, _ = ls.scaled(np.atleast_2d(x), problem.stage)
            chi = np.sum(R * R, axis=1)
        return np.where(np.isfinite(chi), -0.5 * chi, -np.inf)

    cost = max(sum(o.nominal_cost() for o in problem.observables), 1e-7)
    budget = max(int(seconds / cost), 400)
    d = len(ls.names)
    popsize = 15
    maxiter = int(min(300, max(10, budget / (2 * popsize * d))))
    result = find_modes(
        log_density,
        box,
        rng=np.random.default_rng(20261214),
        n_starts=min(12, max(2, budget // 4000)),
        n_candidates=min(1024, max(64, budget // 10)),
        popsize=popsize,
        maxiter=maxiter,
        max_local_evaluations=min(4000, max(200, budget // 8)),
    )
    return [tuple(m.location) for m in result.modes[:n]]


def fit_least_squares(
    problem: Problem,
    *,
    start: Sequence[float] | None = None,
    profile: bool = True,
    global_search: bool = True,
) -> StageFit:
    """Least squares of the law's fitted parameters on ``problem`` (module docstring).

    Parameters
    ----------
    problem : Problem
        The law, its observables (data) and header values; its ``stage`` is the stage.
    start : sequence of float, optional
        Start of the local fit in the fitted coordinates; default: the best of the
        global optima (:func:`global_starts`) and of a grid.
    profile : bool
        Compute profile-likelihood 95 % intervals.
    global_search : bool
        Search the whole box globally for starting points (when ``start`` is None).
    """
    _check_identifiable(problem)
    ls = _LeastSquares(problem)
    scales = [o.noise_scale() for o in problem.observables]
    base = np.concatenate([s for s, _ in scales])
    rel = not all(stated for _, stated in scales)
    search_notes: list[str] = []
    if start is not None:
        best = _best_local_fit(ls, [tuple(start)], rel)
    elif global_search and ls.exact and _guess(problem, ls) is not None:
        best, search_notes = _checked_search(problem, ls, rel)
    else:
        starts = (global_starts(problem) if global_search else []) + grid_starts(problem)
        best = _best_local_fit(ls, starts, rel)
    xs = [best.params[n].value for n in ls.names]
    n = problem.n_data
    n_fit = len(ls.names)
    chi_raw = float(best.chisqr)
    if rel:
        noise = math.sqrt(chi_raw / max(n - n_fit, 1))
        chi2 = chi_raw / noise**2
    else:
        noise, chi2 = None, chi_raw
    ci, notes = _intervals(best, ls, rel, profile)
    vals = ls.values(np.array([xs]))
    flagged = tuple(
        f for o in problem.observables for f in o.flags(problem.law, vals, problem.stage)
    )
    loglike = (
        -0.5 * chi2
        - n * 0.5 * math.log(2 * math.pi)
        - float(np.sum(np.log(base * noise if rel else base)))
    )
    n_par = n_fit + (1 if rel else 0)
    labels = dict.fromkeys(
        o.noise_label
        for o, (_, stated) in zip(problem.observables, scales, strict=True)
        if not stated
    )
    return StageFit(
        stage=problem.stage,
        parameters=_estimates(best, ls, xs, ci),
        noise=noise,
        noise_label="; ".join(labels) if rel else "",
        chi2=float(chi2),
        n_points=n,
        aic=float(2 * n_par - 2 * loglike),
        bic=float(n_par * math.log(n) - 2 * loglike),
        correlations=_correlations(best, ls),
        flagged=flagged,
        notes=tuple(search_notes + notes),
        x=tuple(float(v) for v in xs),
        coordinates=tuple(ls.names),
    )


#: evaluations per fitted parameter (+1) a local fit with the exact Jacobian may take
MAX_EVALUATIONS = 40


def _bounds(c) -> tuple[float, float]:
    """A coordinate's bounds in its sampled scale."""
    lo, hi = c.spec.bounds
    if c.spec.scale == "log":
        lo, hi = (math.log10(lo) if lo > 0 else -math.inf), math.log10(hi)
    return lo, hi


def _fit_from(ls: _LeastSquares, x0, rel: bool):
    """One local Levenberg-Marquardt fit (lmfit ``leastsq``) from ``x0``, within the
    parameters' bounds in the fitted coordinates, with the observables' exact Jacobian
    when they give one (finite differences otherwise); the covariance is scaled by
    chi^2/dof when the noise is estimated (``rel``)."""
    import lmfit

    params = lmfit.Parameters()
    for c, v in zip(ls.coords, x0, strict=True):
        lo, hi = _bounds(c)
        params.add(c.name, value=float(np.clip(v, lo, hi)), min=lo, max=hi)
    # with the exact Jacobian a fit took 5 to 21 evaluations (measured); one that crawls
    # into a degenerate corner (Dc -> 1e-10 m, a ~ b -> 0: measured from a grid node on a
    # step down, 0.08 s per evaluation there) is stopped at MAX_EVALUATIONS per parameter
    # instead of MINPACK's 2000 (1000 s)
    jac = (
        {"Dfun": ls.jacobian, "max_nfev": MAX_EVALUATIONS * (len(ls.coords) + 1)}
        if ls.exact
        else {}
    )
    return lmfit.minimize(ls.residual, params, method="leastsq", scale_covar=rel, **jac)


def local_fit(ls: _LeastSquares, x0, rel: bool):
    """One local fit from ``x0`` (what the benchmarks time), RuntimeWarnings silenced."""
    return _best_local_fit(ls, [tuple(x0)], rel)


#: checks of a local optimum found without a global search (:func:`_checks`): relative
#: agreement of chi^2 from the two starts, distance from a bound (in the sampled
#: coordinates), largest rms residual over the noise the data show sample to sample
SAME_OPTIMUM = 1e-6
AT_BOUND = 1e-6
RESIDUAL_RATIO = 3.0


def _guess(problem: Problem, ls: _LeastSquares):
    """The closed-form guesses of the observables as a start in the fitted coordinates
    (the first observable that has them; coordinates it does not guess at their
    default, or the middle of their search range), or None when none has any."""
    guess = next((g for o in problem.observables if (g := o.initial_guess(problem.law))), None)
    if not guess:
        return None
    x = []
    for c in ls.coords:
        lo, hi = c.spec.search_range
        value = guess.get(c.spec.name, c.spec.default)
        if value is None or not math.isfinite(value) or (c.spec.scale == "log" and value <= 0):
            value = math.sqrt(lo * hi) if c.spec.scale == "log" else 0.5 * (lo + hi)
        blo, bhi = c.spec.bounds
        x.append(float(c.spec.to_sampled(min(max(value, blo), bhi))))
    return tuple(x)


def _checks(problem: Problem, ls: _LeastSquares, best, other) -> list[str]:
    """Why the optimum of the local fits may not be the global one (empty: none): the two
    starts reached optima whose chi^2 differ by more than :data:`SAME_OPTIMUM`
    (relative), a fitted coordinate sits at its bound, or the rms residual of an
    observable exceeds :data:`RESIDUAL_RATIO` times the noise its data show sample to
    sample (:meth:`FrictionRecordWindow.data_noise`)."""
    why = []
    lo_chi, hi_chi = sorted((float(best.chisqr), float(other.chisqr)))
    if not hi_chi - lo_chi <= SAME_OPTIMUM * max(lo_chi, 1e-300):
        why.append(f"the second start reached another optimum (chi^2 {hi_chi:.6g} vs {lo_chi:.6g})")
    for c in ls.coords:
        value = best.params[c.name].value
        for bound in _bounds(c):
            if math.isfinite(bound) and abs(value - bound) <= AT_BOUND * max(1.0, abs(bound)):
                why.append(f"{c.name} at its bound {bound:g}")
    x = np.array([[best.params[n].value for n in ls.names]])
    vals = ls.values(x)
    for o in problem.observables:
        floor = o.data_noise()
        if floor is None or not floor > 0:
            continue
        r, _, _ = o.residuals(problem.law, vals, problem.stage)
        rms = float(np.sqrt(np.mean(r[0] ** 2)))
        if not rms <= RESIDUAL_RATIO * floor:
            why.append(
                f"rms residual {rms:.3g} above {RESIDUAL_RATIO:g} times the noise the data show "
                f"sample to sample ({floor:.3g})"
            )
    return why


def _checked_search(problem: Problem, ls: _LeastSquares, rel: bool):
    """Local fits from the closed-form guess and from the best grid node; the global
    search (:func:`global_starts`) only when :func:`_checks` finds a reason. Returns the
    best fit and the note that says whether the global search ran, and why."""
    first = _best_local_fit(ls, [_guess(problem, ls)], rel)
    second = _best_local_fit(ls, grid_starts(problem, n=1), rel)
    best = first if first.chisqr <= second.chisqr else second
    other = second if best is first else first
    why = _checks(problem, ls, best, other)
    if not why:
        return best, [
            "starting points: the closed-form guesses and the best grid node reached the same "
            "optimum, no bound hit and residuals at the data's noise: no global search"
        ]
    alt = _best_local_fit(ls, global_starts(problem) + grid_starts(problem), rel)
    if alt.chisqr < best.chisqr:
        best = alt
    return best, ["global search for starting points ran: " + "; ".join(why)]


def _best_local_fit(ls: _LeastSquares, starts, rel: bool):
    """The lowest-chi^2 local fit over ``starts`` (the first of equals), with the solvers'
    RuntimeWarnings silenced."""
    best = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for x0 in starts:
            res = _fit_from(ls, x0, rel)
            if best is None or res.chisqr < best.chisqr:
                best = res
    return best


def _intervals(best, ls: _LeastSquares, rel: bool, profile: bool):
    """Profile-likelihood 95 % intervals in the fitted coordinates (NaN where not
    computed), and the notes that say why any are missing."""
    ci = {name: (math.nan, math.nan) for name in ls.names}
    notes = []
    if profile and best.errorbars:
        ci, note = _profile_intervals(best, ls, rel)
        notes += note
    elif not best.errorbars:
        notes.append("covariance not available (the fit is not identifiable near the optimum)")
    return ci, notes


def _estimates(best, ls: _LeastSquares, xs, ci) -> dict[str, Estimate]:
    """Each fitted parameter's value, standard error and interval in its own units
    (log-scale coordinates mapped back from log10, the error by the delta method)."""
    estimates = {}
    for c, v in zip(ls.coords, xs, strict=True):
        s = best.params[c.name].stderr
        lo, hi = ci[c.name]
        if c.spec.scale == "log":
            value = 10**v
            stderr = math.nan if s is None else float(10**v * math.log(10) * s)
            interval = (10**lo, 10**hi) if math.isfinite(lo) else (math.nan, math.nan)
        else:
            value, stderr = v, (math.nan if s is None else float(s))
            interval = (lo, hi)
        estimates[c.spec.name] = Estimate(value, stderr, interval)
    return estimates


def _correlations(best, ls: _LeastSquares) -> dict[str, float]:
    """The fit's correlation coefficients by ``"name:name"``, where lmfit has them."""
    correlations = {}
    for a, b in itertools.combinations(ls.coords, 2):
        corr = (best.params[a.name].correl or {}).get(b.name)
        if corr is not None:
            correlations[f"{a.spec.name}:{b.spec.name}"] = float(corr)
    return correlations


#: 95 % level of the profile (as lmfit's conf_interval: an F-test when the noise is
#: estimated, chi^2(1) with stated errors); the crossing is found to this fraction of
#: the standard error
PROFILE_LEVEL = 0.95
PROFILE_XTOL = 1e-4


def _profile_level(best, rel: bool) -> float:
    """chi^2 of the profile at the 95 % ends: chi^2_min (1 + F(0.95; 1, n - p)/(n - p))
    when the noise is estimated (lmfit's F-test), chi^2_min + chi^2(0.95; 1) else."""
    from scipy.stats import chi2, f

    if rel:
        nfree = max(int(best.nfree), 1)
        return float(best.chisqr) * (1.0 + f.ppf(PROFILE_LEVEL, 1, nfree) / nfree)
    return float(best.chisqr) + float(chi2.ppf(PROFILE_LEVEL, 1))


def _exact_profile_intervals(best, ls: _LeastSquares, rel: bool):
    """Profile-likelihood 95 % intervals with the exact Jacobian: for each coordinate
    and side, the value c where the profile chi^2 (the others refitted) reaches
    :func:`_profile_level`, found on the signed root sqrt(chi^2(c) - chi^2_min) (linear
    in c for a quadratic profile): the Wald end (1.96 standard errors), then secant
    steps outwards until the level is bracketed, then Brent's method to
    :data:`PROFILE_XTOL` standard errors. Each refit starts from the previous one's
    optimum shifted along the covariance. (lmfit's ``conf_interval`` finds the same
    crossings to a relative 5e-5 of the value -- measured, within 0.01 standard errors
    of these -- restarting every refit from the optimum, with about twice the refits.)
    NaN on a side whose crossing lies beyond the coordinate's bound."""
    chi_min = float(best.chisqr)
    target = math.sqrt(max(_profile_level(best, rel) - chi_min, 0.0))
    names = ls.names
    x_hat = np.array([best.params[n].value for n in names])
    cov = best.covar
    ci = {}
    for i, name in enumerate(names):
        se = best.params[name].stderr
        if not (se and math.isfinite(se) and se > 0 and target > 0):
            ci[name] = (math.nan, math.nan)
            continue
        bounds = _bounds(ls.coords[i])
        ends = []
        for side in (-1.0, 1.0):
            warm = {"x": x_hat}
            seen: dict[float, float] = {}

            def gap(c, i=i, warm=warm, seen=seen):
                if c not in seen:  # brentq evaluates the ends of the bracket again
                    x0 = warm["x"] + cov[:, i] / cov[i, i] * (c - warm["x"][i])
                    res = _profile_fit(ls, best, i, c, x0)
                    warm["x"] = np.array([res.params[n].value for n in names])
                    seen[c] = math.sqrt(max(float(res.chisqr) - chi_min, 0.0)) - target
                return seen[c]

            ends.append(_crossing(gap, x_hat[i], side, se, bounds, target))
        finite = all(math.isfinite(e) for e in ends)
        ci[name] = (ends[0], ends[1]) if finite else (math.nan, math.nan)
    return ci, []


def _crossing(gap, x0: float, side: float, se: float, bounds, target: float) -> float:
    """Where ``gap`` (-target at x0, growing outwards on ``side``) crosses 0."""
    from scipy.optimize import brentq

    lo, hi = bounds
    bound = lo if side < 0 else hi
    inner, g_inner = x0, -target
    outer = x0 + side * 1.959963984540054 * se
    for _ in range(12):
        outer = min(max(outer, lo), hi)
        g = gap(outer)
        if g > 0:
            a, b = sorted((inner, outer))
            return brentq(gap, a, b, xtol=PROFILE_XTOL * se)
        if outer == bound:
            return math.nan
        slope = (g - g_inner) / (outer - inner)
        # the secant's crossing, 20 % further out (else: twice as far from x0)
        secant = side * max(1.2 * abs(g / slope), 0.05 * se)
        step = secant if slope * side > 0 else outer - x0
        inner, g_inner = outer, g
        outer = outer + step
    return math.nan


def _profile_fit(ls: _LeastSquares, best, i: int, value: float, x0):
    """The fit with coordinate ``i`` held at ``value``, the others from ``x0``."""
    import lmfit

    params = best.params.copy()
    for j, name in enumerate(ls.names):
        p = params[name]
        p.value = float(np.clip(x0[j], p.min, p.max)) if j != i else float(value)
        p.vary = j != i
    return lmfit.minimize(ls.residual, params, method="leastsq", Dfun=ls.jacobian)


def _profile_intervals(best, ls: _LeastSquares, rel: bool):
    import lmfit

    if ls.exact and best.covar is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                return _exact_profile_intervals(best, ls, rel)
            except (ValueError, lmfit.minimizer.MinimizerException) as exc:
                names = ls.names
                return {n: (math.nan, math.nan) for n in names}, [
                    f"profile-likelihood interval not available: {exc}"
                ]

    ci = {name: (math.nan, math.nan) for name in ls.names}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            jac = {"Dfun": ls.jacobian} if ls.exact else {}
            mini = lmfit.Minimizer(ls.residual, best.params, scale_covar=rel, **jac)
            out = lmfit.conf_interval(
                mini, best, sigmas=[0.95], maxiter=200, prob_func=None if rel else _chi2_profile
            )
        for name in ci:
            lo = [v for p, v in out[name] if p > 0 and v < best.params[name].value]
            hi = [v for p, v in out[name] if p > 0 and v > best.params[name].value]
            if lo and hi:
                ci[name] = (min(lo), max(hi))
    except (ValueError, lmfit.minimizer.MinimizerException) as exc:
        return ci, [f"profile-likelihood interval not available: {exc}"]
    return ci, []


def _chi2_profile(best_fit, new_fit):
    """Likelihood-ratio probability for stated errors: Delta chi^2 ~ chi^2(n fixed).

    lmfit's default is an F-test that rescales by chi^2/dof (right when the noise is
    estimated from the residuals, as without stated errors); with stated errors the
    profile interval must use them as they are, like the covariance errors beside it.
    """
    from scipy.stats import chi2

    n_fixed = max(best_fit.nvarys - new_fit.nvarys, 1)
    return chi2.cdf(max(new_fit.chisqr - best_fit.chisqr, 0.0), n_fixed)


# ----------------------------------------------------------------------------------------
# power law


def fit_power_law(data, k_range=None, fits: dict | None = None) -> PowerLaw:
    """Weighted linear fit of ln V_c = c - gamma ln k (95 % t interval).

    ``data`` is a :class:`calib.observables.CriticalVelocities`; ``fits`` maps law keys
    to (Problem, StageFit): each law's local exponent -d ln V_c/d ln k at the geometric
    middle of the range, from its fit, is reported beside gamma.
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
    km = math.sqrt(lo * hi)
    ks = np.array([km / 1.01, km * 1.01])
    for key, (problem, fit) in (fits or {}).items():
        grid = data.at(ks, True)
        vals = _LeastSquares(problem.with_observables([grid])).values(np.array([fit.x]))
        p = grid.predict(problem.law, vals, fit.stage)[0]
        local[key] = (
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
# stop-start (healing-melting laws)


def _step(log_t, amplitude, log_onset, width):
    return amplitude / (1.0 + np.exp(-(log_t - log_onset) / width))


def fit_stop_start_onset(stop_time, spike, spike_err=None):
    """Fit a smooth step in ln(stop time) to spike heights: returns (tau_N, its stderr,
    amplitude, width, chi2). tau_N is the stop time at half the step; when the step is
    sharper than a quarter of the spacing of the stops around it (the simulated spike
    jumps at its onset, so sparse stops often see that), tau_N is the middle in ln t_s of
    the two stops that bracket the half height, its error that of a uniform distribution
    over the bracket."""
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
    # a step sharper than the stop times resolve (the simulated spike jumps at its onset)
    # only says between which two stops it lies: then the middle of that bracket in
    # ln t_s, with the error of a uniform distribution over it
    order = np.argsort(lt)
    above = np.flatnonzero(y[order] >= 0.5 * popt[0])
    if above.size and above[0] > 0:
        a, b = lt[order][above[0] - 1], lt[order][above[0]]
        if popt[2] < 0.25 * (b - a) or not se_log < (b - a):
            onset = math.exp(0.5 * (a + b))
            se_log = (b - a) / math.sqrt(12.0)
    return onset, onset * se_log, float(popt[0]), float(popt[2]), chi


def tau_from_onset(onset, onset_err, law, params, V):
    """Solve t*(tau; theta_0 = theta_ss(V)) = tau_N for tau (eq. 5); theta_ss depends on tau.

    ``params`` (the law's FrictionParameters) give alpha, load, beta and the state
    bounds; tau is solved for. Returns (tau, stderr, theta_0). The error propagates
    that of tau_N only.
    """
    from scipy.optimize import brentq

    def theta0(tau):
        return float(law.steady_state_theta(params.replace(tau=tau), V))

    def g(log_tau):
        tau = 10**log_tau
        t = law.t_star(tau, theta0(tau), theta_m=params.theta_m, theta_M=params.theta_M)
        return float(t) - onset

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
    return tau, se, theta0(tau)


def _log_tau_grid(law, tau0: float | None, points: int = 161) -> np.ndarray:
    """log10 tau grid over the law's search range of tau (and around ``tau0``)."""
    spec = next(s for s in law.specs if s.name == "tau")
    lo, hi = (math.log10(v) for v in spec.search_range)
    if tau0 is not None and math.isfinite(tau0) and tau0 > 0:
        lo, hi = min(lo, math.log10(tau0) - 1), max(hi, math.log10(tau0) + 1)
    return np.linspace(lo, hi, points)


def tau_from_onset_calibrated(spikes, law, params, onset: float, onset_err: float, amplitude):
    """tau whose simulated protocol has its onset at the measured one: the mapping from
    onset to tau that the simulation shows, not t* (eq. 5).

    The onset of the simulated spike curve is the stop time t_c where it changes branch
    (:func:`calib.simulation.protocols.stop_start_onset`): the restarted block sticks
    before its first force maximum from t_c on, and the spike jumps there (it rises like
    ln(1 + |ln(t_s/t_c)|/1e-6) on both sides), so the half height of the fitted step
    (tau_N) lies at t_c. Measured, t_c is not t*(theta_ss): on the hexadecane table t* = 0
    (theta_ss = 1/2) while t_c = 1.9 tau; on a model II table at k = 3 kN/m,
    V = 0.6 um/s, t_c = 2.2 to 2.9 tau for tau from 2 to 10 s, where t*/tau goes from
    0.18 to 1.8. t_c(tau) is not monotonic (below a tau of ~1.6 s there it grows again as
    the film stays almost healed), so t_c(tau) = tau_N may have two roots: the one whose
    simulated spike amplitude is nearer the measured ``amplitude`` (N) is taken.

    The other parameters are held at ``params``. Returns (tau, stderr from that of the
    onset, t_c/t* at the solution (None when t* <= 0)).
    """
    from scipy.optimize import brentq

    def t_c(log_tau):
        return spikes.onset(law, params.replace(tau=10**log_tau).as_dict())

    grid = _log_tau_grid(law, params.tau, 81)
    values = np.array([t_c(x) for x in grid]) - onset
    ok = np.isfinite(values)
    idx = np.nonzero(ok[:-1] & ok[1:] & (np.sign(values[:-1]) != np.sign(values[1:])))[0]
    if idx.size == 0:
        raise CalibError(
            "no healing time tau gives a simulated stop-start protocol with its onset at "
            f"the measured {onset:.4g} s with these parameters"
        )
    roots = [brentq(lambda x: t_c(x) - onset, grid[i], grid[i + 1], xtol=1e-10) for i in idx]
    mismatch = [
        abs(float(np.max(spikes.simulate(law, params.replace(tau=10**lt).as_dict()))) - amplitude)
        for lt in roots
    ]
    lt = roots[int(np.argmin(mismatch))]
    h = 1e-4
    slope = (t_c(lt + h) - t_c(lt - h)) / (2 * h)  # d t_c / d log10 tau
    tau = 10**lt
    se = tau * math.log(10) * abs(onset_err / slope) if slope else math.nan
    theta0 = float(law.steady_state_theta(params.replace(tau=tau), spikes.V))
    t_star = float(law.t_star(tau, theta0, theta_m=params.theta_m, theta_M=params.theta_M))
    return tau, se, (onset / t_star if t_star > 0 else None)


def fit_stop_start_simulation(spikes, law, params, tau0: float | None = None, *, alpha=False):
    """Fit tau (and alpha with ``alpha=True``) to the spike heights with the simulated
    stop-start protocol, the other parameters held at ``params``.

    The spike curve is steep at its onset, so chi^2(tau) has steps and local minima
    (from a start at tau from t*, a local fit ended at 2.3 s against a truth of 3.0 s):
    chi^2 is first evaluated on a grid over the whole search range (the compiled protocol
    costs ~0.2 ms a parameter set), then the best grid points are refined. With
    ``alpha`` the grid is two-dimensional (log10 tau, log10 alpha). Errors: from the
    Gauss-Newton curvature (scaled by chi^2/dof without stated errors); the 95 %
    interval from the profile Delta chi^2 = 3.84 (tau only).

    Returns (Estimate of tau, chi^2, Estimate of alpha or None).
    """
    from scipy.optimize import least_squares, minimize_scalar

    y = spikes.spike
    err = spikes.spike_err
    scale = err if err is not None else np.ones_like(y)

    def residual(x):
        values = params.replace(tau=10 ** x[0])
        if alpha:
            values = values.replace(alpha=10 ** x[1])
        return (y - spikes.simulate(law, values.as_dict())) / scale

    def chi(x):
        r = residual(np.atleast_1d(x))
        return float(r @ r)

    grid_tau = _log_tau_grid(law, tau0)
    if alpha:
        spec = next(s for s in law.specs if s.name == "alpha")
        lo, hi = (math.log10(v) for v in spec.search_range)
        grid_alpha = np.linspace(lo, hi, 81)
        grid_tau = grid_tau[::2]
        points = np.array([(a, b) for a in grid_tau for b in grid_alpha])
    else:
        points = grid_tau[:, None]
    chis = np.array([chi(p) for p in points])
    best = None
    for k in np.argsort(chis)[:4]:
        x0 = points[k]
        if alpha:
            res = least_squares(residual, x0, x_scale=0.05, diff_step=1e-4)
            x, c = res.x, 2 * res.cost
        else:
            step = grid_tau[1] - grid_tau[0]
            res = minimize_scalar(
                chi, bounds=(x0[0] - step, x0[0] + step), method="bounded",
                options={"xatol": 1e-10},
            )  # fmt: skip
            x, c = np.array([res.x]), float(res.fun)
        if best is None or c < best[1]:
            best = (x, c)
    x, chi_min = best
    dof = max(y.size - x.size, 1)
    s2 = 1.0 if err is not None else chi_min / dof
    # curvature of chi^2 by central differences in the sampled coordinates
    h = 1e-4
    n = x.size
    H = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            ei, ej = np.eye(n)[i] * h, np.eye(n)[j] * h
            H[i, j] = (
                chi(x + ei + ej) - chi(x + ei - ej) - chi(x - ei + ej) + chi(x - ei - ej)
            ) / (4 * h * h)
    try:
        cov = 2.0 * np.linalg.inv(H) * s2
        se = np.sqrt(np.where(np.diag(cov) > 0, np.diag(cov), np.nan))
    except np.linalg.LinAlgError:
        se = np.full(n, np.nan)
    ci = (math.nan, math.nan)
    if not alpha:
        ci = _profile_interval_1d(chi, float(x[0]), chi_min + 3.841458820694124 * s2, grid_tau)
    tau = 10 ** float(x[0])
    tau_est = Estimate(tau, float(tau * math.log(10) * se[0]), ci)
    alpha_est = None
    if alpha:
        a = 10 ** float(x[1])
        alpha_est = Estimate(a, float(a * math.log(10) * se[1]))
    return tau_est, float(chi_min), alpha_est


def _profile_interval_1d(chi, x0: float, level: float, grid: np.ndarray):
    """The interval in 10**x around x0 where chi(x) <= level (bisection from the grid)."""
    from scipy.optimize import brentq

    step = grid[1] - grid[0]
    ends = []
    for direction in (-1.0, 1.0):
        a, b = x0, x0
        for _ in range(200):
            b = a + direction * step / 4
            if chi(b) > level:
                break
            a = b
        else:
            return (math.nan, math.nan)
        ends.append(10 ** brentq(lambda x: chi(x) - level, min(a, b), max(a, b), xtol=1e-10))
    return (float(ends[0]), float(ends[1]))
