"""The calibration job behind ``calib fit`` and fit pipelines.

Load -> closed-form estimators -> simulation-refined estimators -> emcee
posteriors and evidence per model -> Bayes factor -> summary.json, samples,
predictive bands, report. Every stage writes its results atomically into the
output directory, so an interrupted run keeps what it finished.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from calib import __version__
from calib.errors import CalibError, InputError

#: default priors (SI); tau and alpha are log-uniform, i.e. uniform in log10
DEFAULT_PRIORS = {
    "tau": ("log-uniform", 1e-2, 1e2),  # s
    "alpha": ("log-uniform", 1e4, 1e8),  # 1/m: melting lengths from 10 nm to 100 um
    "noise": ("log-uniform", 1e-3, 1.0),  # relative error of V_c when files state none
}


@dataclass(frozen=True)
class PriorSpec:
    """A prior on one parameter: ``dist`` in {'log-uniform', 'uniform', 'normal',
    'truncated-normal'}, bounds/moments in SI units."""

    dist: str
    low: float | None = None
    high: float | None = None
    mu: float | None = None
    sigma: float | None = None


@dataclass(frozen=True)
class FitSettings:
    """Everything a fit needs besides the data files (SI units).

    Attributes
    ----------
    models : tuple of str
        Friction laws to fit ('I', 'II').
    priors : dict of str -> PriorSpec
        Overrides of the default priors, by parameter name ('tau', 'alpha', 'load',
        'beta', 'theta_M', 'noise').
    walkers, max_steps, n_tau : int, int, float
        emcee settings: walkers per ensemble, step cap, chain length in
        autocorrelation times required for convergence.
    temperatures, exponent : int, float
        Thermodynamic-integration ladder beta_i = (i/(K-1))^exponent.
    seed : int
        Seed of every random draw (numpy Generator).
    workers : int or None; scheduler : str or None
        Local process pool size / dask scheduler address ('local' for a LocalCluster).
    out_dir : Path or None
        Output directory (default reports/<stem of the first file>/).
    resume : bool
        Continue an interrupted run from its HDF5 chains.
    progress : bool
        Progress bars on stderr.
    posterior : bool
        Run the Bayesian stage (posteriors, evidence); estimators only if False.
    """

    models: tuple[str, ...] = ("I", "II")
    priors: dict[str, PriorSpec] = field(default_factory=dict)
    walkers: int = 32
    max_steps: int = 20_000
    n_tau: float = 50.0
    temperatures: int = 20
    exponent: float = 5.0
    seed: int = 1
    workers: int | None = None
    scheduler: str | None = None
    out_dir: Path | None = None
    resume: bool = False
    progress: bool = True
    posterior: bool = True


# ----------------------------------------------------------------------------------------


def _fixed_parameters(experiment, notes: list[str]):
    """load, beta, theta_m, theta_M from the headers (with errors), else the paper's values."""
    from calib.likelihood import FixedParameters

    meta = experiment.metadata
    values, errors = {}, {}
    defaults = {"load": 0.1, "beta": 6e4, "theta_m": 0.0, "theta_M": 1.0}
    for key, default in defaults.items():
        hv = meta.get(key)
        if hv is None or not isinstance(hv.value, float):
            values[key] = default
            if key in ("load", "beta"):
                notes.append(
                    f"no '{key}' in the file headers: using the paper's value {default:g} (SI)"
                )
        else:
            values[key] = float(hv.value)
            errors[key] = hv.error
    return FixedParameters(
        load=values["load"],
        beta=values["beta"],
        theta_m=values["theta_m"],
        theta_M=values["theta_M"],
        load_err=errors.get("load"),
        beta_err=errors.get("beta"),
        theta_M_err=errors.get("theta_M"),
    )


def _prior_for(name: str, settings: FitSettings, fixed=None):
    """(sampled name, Prior) for a physical parameter, honouring overrides."""
    from calib.bayes import TruncatedNormal, Uniform

    spec = settings.priors.get(name)
    if name in ("tau", "alpha", "noise"):
        _, low, high = DEFAULT_PRIORS[name]
        if spec is not None:
            if spec.dist != "log-uniform":
                raise InputError(
                    f"prior of {name}: only 'log-uniform' is supported (got {spec.dist!r})"
                )
            low, high = spec.low, spec.high
        if not (low and high and 0 < low < high):
            raise InputError(f"prior of {name}: need 0 < low < high, got {low!r}, {high!r}")
        return f"log10_{name}", Uniform(math.log10(low), math.log10(high))
    value = getattr(fixed, name)
    error = getattr(fixed, f"{name}_err")
    if spec is not None:
        if spec.dist == "truncated-normal" or spec.dist == "normal":
            return name, TruncatedNormal(spec.mu, spec.sigma, low=0.0)
        if spec.dist == "uniform":
            return name, Uniform(spec.low, spec.high)
        raise InputError(f"prior of {name}: unsupported distribution {spec.dist!r}")
    return name, TruncatedNormal.positive(value, error)


def _build_problem(law: str, data, fixed, settings: FitSettings):
    from calib.bayes import JointPrior
    from calib.likelihood import CriticalVelocityModel, ParameterLayout, VcLogLikelihood

    names, priors = [], []
    for name in ("tau", "alpha"):
        n, p = _prior_for(name, settings)
        names.append(n)
        priors.append(p)
    if data.Vc_err is None:
        n, p = _prior_for("noise", settings)
        names.append(n)
        priors.append(p)
    for name in ("load", "beta", "theta_M"):
        if getattr(fixed, f"{name}_err") is not None or name in settings.priors:
            n, p = _prior_for(name, settings, fixed)
            names.append(n)
            priors.append(p)
    prior = JointPrior(tuple(names), tuple(priors))
    layout = ParameterLayout(tuple(names))
    ll = VcLogLikelihood(CriticalVelocityModel(law, "emulator"), data, fixed, layout)
    return prior, ll


def _start_point(prior, fit, fixed, data) -> np.ndarray:
    x0 = []
    for name in prior.names:
        if name == "log10_tau":
            x0.append(math.log10(fit.tau.value))
        elif name == "log10_alpha":
            x0.append(math.log10(fit.alpha.value))
        elif name == "log10_noise":
            x0.append(math.log10(max(fit.noise or 0.03, 1e-3)))
        else:
            x0.append(getattr(fixed, name))
    x0 = np.array(x0)
    lo, hi = prior.bounds.T
    span = np.where(np.isfinite(hi - lo), hi - lo, np.abs(x0) + 1.0)
    return np.clip(x0, lo + 1e-6 * span, hi - 1e-6 * span)


_UNITS = {"tau": "s", "alpha": "1/m", "noise": "", "load": "N", "beta": "N*s/m", "theta_M": ""}


def _physical_samples(prior, samples: np.ndarray) -> dict[str, np.ndarray]:
    out = {}
    for i, name in enumerate(prior.names):
        if name.startswith("log10_"):
            out[name[6:]] = 10.0 ** samples[:, i]
        else:
            out[name] = samples[:, i]
    return out


def default_out_dir(files) -> Path:
    return Path("reports") / Path(files[0]).stem


class _Log:
    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        if self.enabled:
            print(
                f"[{time.perf_counter() - self.t0:6.1f} s] {message}", file=sys.stderr, flush=True
            )


def run_fit(files, settings: FitSettings, *, command: str = "") -> Path:
    """Run the whole calibration on ``files``; returns the output directory.

    Writes DIR/summary.json after every stage (an interrupted run keeps what it
    finished), DIR/chains.h5 (emcee HDF5 backend; ``settings.resume`` continues it),
    DIR/samples_<M>.csv, DIR/predictive.csv, DIR/data/ (the data in SI) and the
    report (report.html, report.md, figures/). Holds DIR's lock while it writes
    (:mod:`calib.io.lock`): another run there raises ``OutputDirectoryInUse``.
    """
    from calib.io import load_experiment
    from calib.io.lock import lock_output_dir
    from calib.likelihood import VcObservations
    from calib.report import write_json_atomic

    files = [Path(f) for f in files]
    if not files:
        raise InputError("give at least one data file")
    for f in settings.models:
        if f not in ("I", "II"):
            raise InputError(f"unknown model {f!r}; expected 'I' and/or 'II'")
    log = _Log(settings.progress)
    experiment = load_experiment(files)
    out = Path(settings.out_dir) if settings.out_dir else default_out_dir(files)
    out.mkdir(parents=True, exist_ok=True)
    with lock_output_dir(out, command=command):  # one run per output directory
        notes: list[str] = list(experiment.warnings)
        fixed = _fixed_parameters(experiment, notes)
        vc_tables = list(experiment.vc_tables)
        stop_tables = list(experiment.stop_start_tables)
        if experiment.traces:
            extra_vc, extra_stops = _trace_features(experiment.traces, out, notes)
            vc_tables += extra_vc
            stop_tables += extra_stops
        if not vc_tables and not stop_tables:
            raise CalibError("no critical-velocity or stop-start data among the files")

        summary: dict = {
            "calib_version": __version__,
            "command": command,
            "seed": settings.seed,
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "files": [],
            "warnings": notes,
            "settings": _settings_dict(settings, fixed),
            "estimates": {},
        }
        summary["files"] = _write_data_copies(experiment, out)
        write_json_atomic(out / "summary.json", summary)

        data = VcObservations.from_tables(vc_tables) if vc_tables else None
        fits = {}
        if data is not None:
            fits = _estimate(data, fixed, settings, summary, log)
            write_json_atomic(out / "summary.json", summary)
        if stop_tables:
            _estimate_stop_start(stop_tables, fits, fixed, settings, summary, out, log)
            write_json_atomic(out / "summary.json", summary)

        if settings.posterior and data is not None:
            _bayes(data, fits, fixed, settings, summary, out, log, stop_tables=stop_tables)
            write_json_atomic(out / "summary.json", summary)
        elif settings.posterior:
            notes.append("no critical-velocity data: posteriors and evidence were not computed")

        summary["warnings"] = list(dict.fromkeys(summary["warnings"]))
        write_json_atomic(out / "summary.json", summary)
        log("writing the report")
        from calib.report import build_report

        try:
            build_report(out)
        except CalibError as exc:
            summary["warnings"].append(f"report not written: {exc}")
            write_json_atomic(out / "summary.json", summary)
        return out


def _settings_dict(settings: FitSettings, fixed) -> dict:
    return {
        "models": list(settings.models),
        "priors": {
            name: {"dist": d, "low": lo, "high": hi} for name, (d, lo, hi) in DEFAULT_PRIORS.items()
        }
        | {name: vars(spec) for name, spec in settings.priors.items()},
        "walkers": settings.walkers,
        "max_steps": settings.max_steps,
        "n_tau": settings.n_tau,
        "temperatures": settings.temperatures,
        "exponent": settings.exponent,
        "fixed": {
            "load": fixed.load,
            "beta": fixed.beta,
            "theta_m": fixed.theta_m,
            "theta_M": fixed.theta_M,
            "load_err": fixed.load_err,
            "beta_err": fixed.beta_err,
            "theta_M_err": fixed.theta_M_err,
        },
        "emulator": "V_c(up) from calib/data/vc_up_table.npz (see calib.simulate.emulator)",
    }


def _write_data_copies(experiment, out: Path) -> list[dict]:
    from calib.io import write_stop_start, write_vc_table

    entries = []
    (out / "data").mkdir(exist_ok=True)
    for i, ds in enumerate(experiment.datasets):
        entry = {
            "path": str(ds.path),
            "sha256": ds.sha256,
            "kind": ds.info.kind,
            "n_rows": ds.n_rows,
            "metadata": {
                key: {"value": hv.value, "error": hv.error, "raw": hv.raw, "unit": hv.unit}
                for key, hv in ds.header.items()
            },
        }
        rel = Path("data") / f"data_{i}.csv"
        if ds.info.kind == "vc_table":
            write_vc_table(out / rel, ds.k, ds.Vc, ds.Vc_err, ds.direction)
            entry["si_copy"] = str(rel)
        elif ds.info.kind == "stop_start":
            write_stop_start(out / rel, ds.stop_time, ds.spike, ds.spike_err, k=ds.k, V=ds.V)
            entry["si_copy"] = str(rel)
        entries.append(entry)
    return entries


def _trace_features(traces, out: Path, notes: list[str]):
    """V_c rows and stop-start rows from traces (:mod:`calib.features`), as loaded tables.

    The tables are written to DIR/data/ in the formats ``calib extract`` writes, so
    what was fitted can be inspected and refitted.
    """
    from calib.features import trace_features
    from calib.io import load_file, write_stop_start, write_vc_table

    vc, stops = [], []
    (out / "data").mkdir(exist_ok=True)
    for trace in traces:
        feats = trace_features(trace)
        notes.extend(f"{trace.path}: {n}" for n in feats.notes)
        stem = Path(trace.path).stem
        if feats.transitions:
            tr = feats.transitions
            path = out / "data" / f"{stem}_vc.csv"
            write_vc_table(
                path,
                [feats.k] * len(tr),
                [t.Vc for t in tr],
                [t.Vc_err for t in tr],
                [t.direction for t in tr],
                comments=(f"critical velocities extracted from {trace.path}",),
            )
            vc.append(load_file(path))
        if feats.stop_spikes:
            sp = feats.stop_spikes
            path = out / "data" / f"{stem}_stopstart.csv"
            write_stop_start(
                path,
                [s.stop_time for s in sp],
                [max(s.spike, 0.0) for s in sp],
                None,
                k=feats.k,
                V=float(np.median([s.V for s in sp])),
                comments=(f"stiction spikes extracted from {trace.path}",),
            )
            stops.append(load_file(path))
        if not feats.transitions and not feats.stop_spikes:
            notes.append(f"{trace.path}: no transition and no stop found in the trace")
    return vc, stops


def _estimate(data, fixed, settings: FitSettings, summary: dict, log) -> dict:
    from calib.estimators import fit_critical_velocities, fit_power_law

    est = summary["estimates"]
    fits = {}
    for law in settings.models:
        log(f"model {law}: closed-form fit (eq. {'17' if law == 'I' else '25'})")
        analytic = fit_critical_velocities(law, data, fixed, stage="analytic")
        log(f"model {law}: simulation-refined fit (V_c(up) from the simulation)")
        simulation = fit_critical_velocities(law, data, fixed, stage="simulation", start=analytic.x)
        # the refined fit may also sit elsewhere: try its own grid of starts too
        alt = fit_critical_velocities(law, data, fixed, stage="simulation", profile=False)
        if alt.chi2 < simulation.chi2 - 1e-6:
            simulation = fit_critical_velocities(law, data, fixed, stage="simulation", start=alt.x)
        check = _direct_check(law, data, fixed, simulation)
        fits[law] = simulation
        est[law] = {
            "analytic": analytic.as_dict(),
            "simulation": simulation.as_dict() | {"emulator_check": check},
            "shift": {
                "tau": simulation.tau.value / analytic.tau.value - 1.0,
                "alpha": simulation.alpha.value / analytic.alpha.value - 1.0,
            },
        }
        for flag in analytic.flagged + simulation.flagged:
            summary["warnings"].append(f"model {law}: {flag}")
    try:
        pl = fit_power_law(data, fits=fits, fixed=fixed)
        est["power_law"] = pl.as_dict()
    except CalibError as exc:
        summary["warnings"].append(f"power law not fitted: {exc}")
    return fits


def _direct_check(law, data, fixed, fit) -> dict:
    """Compare the emulator with direct simulation at the refined optimum."""
    from calib.likelihood import CriticalVelocityModel

    kwargs = dict(load=fixed.load, beta=fixed.beta, theta_m=fixed.theta_m, theta_M=fixed.theta_M)
    emu, outside = CriticalVelocityModel(law, "emulator").predict(
        data.k, data.up, fit.tau.value, fit.alpha.value, **kwargs
    )
    direct, _ = CriticalVelocityModel(law, "simulation").predict(
        data.k, data.up, fit.tau.value, fit.alpha.value, **kwargs
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(emu[0] - direct[0]) / np.where(direct[0] > 0, direct[0], np.nan)
    return {
        "max_relative_difference": float(np.nanmax(rel)) if np.isfinite(rel).any() else None,
        "points_outside_table": int(outside),
    }


def _estimate_stop_start(tables, fits, fixed, settings, summary, out, log):
    from calib.estimators import (
        Estimate,
        fit_stop_start_onset,
        fit_stop_start_simulation,
        tau_from_onset,
    )

    est = summary["estimates"]
    table = tables[0]
    if len(tables) > 1:
        summary["warnings"].append("several stop-start tables: only the first is used so far")
    log("stop-start: onset of the stiction spike")
    onset, onset_err, amp, width, chi = fit_stop_start_onset(
        table.stop_time, table.spike, table.spike_err
    )
    law = "II" if "II" in settings.models else settings.models[0]
    fit = fits.get(law)
    alpha = fit.alpha.value if fit else 1e6
    if fit is None:
        summary["warnings"].append(
            "stop-start without critical-velocity data: alpha is not measured, the paper's "
            "1/alpha = 1 um is assumed for theta_ss at the stopping speed"
        )
    V = float(np.asarray(table.V)[0])
    entry = {
        "onset_time": {"value": onset, "stderr": onset_err},
        "model": law,
        "amplitude": amp,
        "width_ln_time": width,
        "chi2_step": chi,
    }
    try:
        tau, tau_err, th0 = tau_from_onset(onset, onset_err, law, alpha, V, fixed)
        entry["tau_from_tstar"] = {"value": tau, "stderr": tau_err}
        entry["theta_at_stop"] = th0
    except CalibError as exc:
        summary["warnings"].append(f"stop-start: {exc}")
        tau = fit.tau.value if fit else 2.0
    log("stop-start: simulation-based fit of tau")
    sim, chi_sim = fit_stop_start_simulation(table, law, alpha, tau, fixed)
    entry["tau_simulation"] = sim.as_dict() if isinstance(sim, Estimate) else sim
    entry["chi2_simulation"] = chi_sim
    est["stop_start"] = entry
    # model curves for the report
    from calib.models import FrictionParameters
    from calib.simulate.protocols import stop_start

    t = np.geomspace(np.min(table.stop_time) / 2, np.max(table.stop_time) * 2, 60)
    cols = {"stop_time [s]": t}
    k = float(np.asarray(table.k)[0])
    for name, f in fits.items():
        p = FrictionParameters(
            tau=sim.value if name == law else f.tau.value,
            alpha=f.alpha.value,
            load=fixed.load,
            beta=fixed.beta,
            theta_m=fixed.theta_m,
            theta_M=fixed.theta_M,
        )
        cols[f"spike_{name} [N]"] = stop_start(name, p, k, V, t).spike
    _write_columns(out / "stop_start_fit.csv", cols)


def _joint_likelihood(law, prior, ll, fit, stop_tables, fixed, summary, log):
    """Add the stop-start tables (with stated errors) to the V_c likelihood, if any."""
    from calib.likelihood import (
        JointLogLikelihood,
        StopStartLogLikelihood,
        StopStartObservations,
        StopStartSurrogate,
    )

    parts = []
    for table in stop_tables:
        if table.spike_err is None:
            summary["warnings"].append(
                f"{table.path}: no spike_err column, so the stop-start table is fitted by the "
                "estimators only, not in the posterior"
            )
            continue
        try:
            obs = StopStartObservations.from_table(table)
        except ValueError as exc:
            summary["warnings"].append(f"{table.path}: {exc}; not in the posterior")
            continue
        sampled = [n for n in ("load", "beta", "theta_M") if n in prior.names]
        if sampled:
            summary["warnings"].append(
                f"model {law}: the stop-start part of the posterior holds {', '.join(sampled)} "
                "at the header values"
            )
        # a fine grid on a box around the refined V_c estimate, where the posterior is:
        # the onset is sharp in tau, so a grid over the whole prior would be too coarse
        bounds = dict(zip(prior.names, prior.bounds, strict=True))
        lt0, la0 = fit.x
        lt = (max(lt0 - 0.6, bounds["log10_tau"][0]), min(lt0 + 0.6, bounds["log10_tau"][1]))
        la = (max(la0 - 0.3, bounds["log10_alpha"][0]), min(la0 + 0.3, bounds["log10_alpha"][1]))
        log(f"model {law}: stop-start surrogate ({table.path})")
        surrogate = StopStartSurrogate(law, obs, fixed, lt, la, shape=(49, 25))
        parts.append(StopStartLogLikelihood(surrogate, ll.layout))
    return JointLogLikelihood(ll, parts), parts


def _bayes(data, fits, fixed, settings: FitSettings, summary, out, log, stop_tables=()):
    from calib.bayes import (
        bayes_factor,
        bic_evidence,
        laplace_evidence,
        make_pool,
        sample_posterior,
        thermodynamic_integration,
    )

    rng = np.random.default_rng(settings.seed)
    bars = settings.progress and sys.stderr.isatty()  # bars on a terminal, stage lines always
    models = summary.setdefault("models", {})
    evidences = {}
    chains = out / "chains.h5"
    predictive = {}
    with make_pool(settings.workers, settings.scheduler) as pool:
        pool_arg = pool if getattr(pool, "size", 1) > 1 else None
        for law, child in zip(settings.models, rng.spawn(len(settings.models)), strict=True):
            prior, vc_ll = _build_problem(law, data, fixed, settings)
            ll, ss_parts = _joint_likelihood(
                law, prior, vc_ll, fits[law], stop_tables, fixed, summary, log
            )
            x0 = _start_point(prior, fits[law], fixed, data)
            post_rng, ev_rng = child.spawn(2)
            log(f"model {law}: posterior (emcee, {settings.walkers} walkers)")
            post = sample_posterior(
                ll,
                prior,
                x0,
                rng=post_rng,
                nwalkers=settings.walkers,
                max_steps=settings.max_steps,
                n_tau=settings.n_tau,
                backend_path=chains,
                backend_group=f"{law}/posterior",
                resume=settings.resume,
                progress=f"model {law} posterior" if bars else False,
                pool=pool_arg,
                vectorize=True,
            )
            log(f"model {law}: evidence ({settings.temperatures} temperatures)")
            # the ladder's checkpoint (all rungs' chains, ~100 MB) only serves --resume:
            # it is removed once the evidence is done; its results go to summary.json
            ladder_file = out / f"ladder_{law}.h5"
            ev = thermodynamic_integration(
                ll,
                prior,
                x0,
                rng=ev_rng,
                n_temperatures=settings.temperatures,
                exponent=settings.exponent,
                nwalkers=settings.walkers,
                max_steps=settings.max_steps,
                n_tau=settings.n_tau,
                backend_path=ladder_file,
                backend_group=f"{law}/evidence",
                resume=settings.resume,
                progress=bars,
                pool=pool_arg,
                vectorize=True,
            )
            evidences[law] = ev
            ladder_file.unlink(missing_ok=True)
            lap = laplace_evidence(ll, prior, x0, vectorize=True)
            phys = _physical_samples(prior, post.samples)
            best_i = int(np.argmax(post.log_likelihood + post.log_prior))
            best_x = post.samples[best_i]
            if (
                lap.x_map is not None
                and np.all(np.isfinite(lap.x_map))
                and float(ll(lap.x_map)) > float(post.log_likelihood[best_i])
            ):
                best_x = lap.x_map
            best = _physical_samples(prior, best_x[None, :])
            params = {}
            for name, values in phys.items():
                q = np.quantile(values, [0.025, 0.5, 0.975])
                params[name] = {
                    "unit": _UNITS.get(name, ""),
                    "median": float(q[1]),
                    "q025": float(q[0]),
                    "q975": float(q[2]),
                    "best_fit": float(best[name][0]),
                }
            max_ll = float(max(np.max(post.log_likelihood), float(ll(best_x))))
            converged = bool(post.converged and ev.converged)
            models[law] = {
                "parameters": params,
                "log_evidence": ev.log_evidence,
                "log_evidence_err": ev.error,
                "chi2": ll.chi2(best_x),
                "n_data": ll.n_data,
                "likelihood_parts": ["critical velocities"]
                + [f"stop-start at k = {p.surrogate.obs.k:.4g} N/m" for p in ss_parts],
                "converged": converged,
                "diagnostics": {
                    "acceptance_fraction": float(post.acceptance_fraction),
                    "autocorr_time": dict(
                        zip(prior.names, map(float, post.autocorr_time), strict=True)
                    ),
                    "n_steps": int(post.n_steps),
                    "chain_over_tau": float(post.chain_over_tau),
                    "message": post.message,
                    "evidence_message": ev.message,
                    "emulator_points_outside_table": int(ll.outside),
                },
                "evidence": {
                    "thermodynamic": {
                        "value": ev.log_evidence,
                        "err": ev.error,
                        "mc_err": ev.mc_error,
                        "discretisation_err": ev.discretisation_error,
                    },
                    "stepping_stone": {"value": ev.stepping_stone, "err": ev.stepping_stone_error},
                    "laplace": lap.log_evidence,
                    "bic": bic_evidence(max_ll, prior.ndim, ll.n_data),
                    "ladder": {
                        "beta": list(map(float, ev.betas)),
                        "mean_log_likelihood": list(map(float, ev.mean_log_likelihood)),
                        "err": list(map(float, ev.mean_log_likelihood_error)),
                    },
                },
            }
            if not converged:
                summary["warnings"].append(
                    f"model {law}: the sampler did NOT converge ({post.message}; {ev.message})"
                )
            _write_samples(out / f"samples_{law}.csv", prior, post)
            predictive[law] = _predictive(law, vc_ll, post, data, rng=child)
            for part in ss_parts:
                med = np.median(post.samples, axis=0)
                error = part.surrogate.check(
                    med[prior.names.index("log10_tau")], med[prior.names.index("log10_alpha")]
                )
                models[law]["diagnostics"]["stop_start_surrogate_error"] = error
                models[law]["diagnostics"]["stop_start_outside_box"] = int(part.outside)
                obs = part.surrogate.obs
                noise = float(np.median(obs.spike_err)) / float(np.max(obs.spike))
                if error > noise / 3:
                    summary["warnings"].append(
                        f"model {law}: the stop-start surrogate differs from direct simulation "
                        f"by {100 * error:.2g} % of the largest spike at the posterior median "
                        f"(the data's noise is {100 * noise:.2g} %): its grid is too coarse there"
                    )
            from calib.report import write_json_atomic

            write_json_atomic(out / "summary.json", summary)
    if "I" in evidences and "II" in evidences:
        bf = bayes_factor(evidences["II"], evidences["I"], name_a="II", name_b="I")
        summary["log_bayes_factor_II_vs_I"] = bf.log_bayes_factor
        summary["log_bayes_factor_err"] = bf.error
        summary["preferred_model"] = bf.favoured
        summary["bayes_factor_wording"] = bf.wording
    _write_predictive(out / "predictive.csv", predictive, fits, data, fixed)


def _write_columns(path, cols: dict) -> None:
    """A CSV of named columns (full float precision), written atomically."""
    from calib.report import atomic_write_text

    arrays = [np.asarray(v, float) for v in cols.values()]
    lines = [",".join(cols)]
    lines += [",".join(repr(float(a[i])) for a in arrays) for i in range(arrays[0].size)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _write_samples(path, prior, post):
    phys = _physical_samples(prior, post.samples)
    cols = {f"{n} [{_UNITS[n]}]" if _UNITS.get(n) else n: v for n, v in phys.items()}
    cols["log_likelihood"] = post.log_likelihood
    _write_columns(path, cols)


def _k_grid(data):
    return np.geomspace(data.k.min() / 1.5, data.k.max() * 1.5, 60)


def _predictive(law, ll, post, data, rng, n_draws: int = 300):
    from calib.likelihood import VcLogLikelihood, VcObservations

    k = _k_grid(data)
    idx = rng.choice(post.samples.shape[0], size=min(n_draws, post.samples.shape[0]), replace=False)
    x = post.samples[idx]
    out = {}
    for direction, up in (("up", True), ("down", False)):
        grid = VcObservations(k, np.ones_like(k), None, np.full(k.size, up))
        pred, _, _ = VcLogLikelihood(ll.model, grid, ll.fixed, ll.layout).predict(x)
        out[direction] = np.quantile(pred, [0.025, 0.5, 0.975], axis=0)
    return out


def _write_predictive(path, predictive, fits, data, fixed):
    from calib.likelihood import CriticalVelocityModel

    k = _k_grid(data)
    cols = {"k [N/m]": k}
    for law, bands in predictive.items():
        for direction, (lo, mid, hi) in bands.items():
            cols[f"Vc_{direction}_{law}_median [m/s]"] = mid
            cols[f"Vc_{direction}_{law}_q025 [m/s]"] = lo
            cols[f"Vc_{direction}_{law}_q975 [m/s]"] = hi
            fit = fits[law]
            analytic, _ = CriticalVelocityModel(law, "analytic").predict(
                k,
                np.full(k.size, direction == "up"),
                fit.tau.value,
                fit.alpha.value,
                load=fixed.load,
                beta=fixed.beta,
                theta_m=fixed.theta_m,
                theta_M=fixed.theta_M,
            )
            cols[f"Vc_{direction}_{law}_analytic [m/s]"] = analytic[0]
    _write_columns(path, cols)


# ----------------------------------------------------------------------------------------
# text presentation


def format_summary(summary: dict) -> str:
    """A readable fit report for the terminal."""
    lines = []
    est = summary.get("estimates", {})
    lines.append(f"calib {summary.get('calib_version')} -- seed {summary.get('seed')}")
    for f in summary.get("files", []):
        lines.append(f"  data: {f['path']} ({f['kind']}, {f['n_rows']} rows)")
    for law in ("I", "II"):
        if law not in est:
            continue
        e = est[law]
        lines.append(f"\nmodel {law}")
        lines.append(f"  {'stage':<12}{'tau [s]':>22}{'1/alpha [um]':>22}{'chi2/n':>12}")
        for stage in ("analytic", "simulation"):
            s = e[stage]
            tau, a = s["tau"], s["alpha"]
            inv = 1e6 / a["value"]
            inv_err = inv * a["stderr"] / a["value"] if a["stderr"] == a["stderr"] else math.nan
            lines.append(
                f"  {stage:<12}{tau['value']:>12.4g} +- {tau['stderr']:<7.2g}"
                f"{inv:>12.4g} +- {inv_err:<7.2g}{s['chi2']:>7.1f}/{s['n_points']}"
            )
        lines.append(
            f"  shift (simulation vs closed form): tau {100 * e['shift']['tau']:+.1f} %, "
            f"alpha {100 * e['shift']['alpha']:+.1f} %"
        )
        m = summary.get("models", {}).get(law)
        if m:
            t, a = m["parameters"]["tau"], m["parameters"]["alpha"]
            lines.append(
                f"  posterior: tau = {t['median']:.4g} s [{t['q025']:.4g}, {t['q975']:.4g}], "
                f"1/alpha = {1e6 / a['median']:.4g} um [{1e6 / a['q975']:.4g}, "
                f"{1e6 / a['q025']:.4g}] (95 %)"
            )
            lines.append(
                f"  ln Z = {m['log_evidence']:.3f} +- {m['log_evidence_err']:.3f} "
                f"(stepping stone {m['evidence']['stepping_stone']['value']:.3f}, "
                f"Laplace {_fmt(m['evidence']['laplace'])}, BIC {_fmt(m['evidence']['bic'])})"
                + ("" if m["converged"] else "   NOT CONVERGED")
            )
    pl = est.get("power_law")
    if pl:
        g = pl["gamma"]
        lines.append(
            f"\npower law V_c ~ k^-gamma: gamma = {g['value']:.3f} +- {g['stderr']:.3f} "
            f"(95 %: {g['ci95'][0]:.3f} .. {g['ci95'][1]:.3f}); local exponents "
            + ", ".join(f"{k}: {_fmt(v)}" for k, v in pl["local_exponents"].items())
        )
    ss = est.get("stop_start")
    if ss:
        lines.append(
            f"stop-start: onset tau_N = {ss['onset_time']['value']:.4g} s; tau from t* = "
            f"{_fmt(ss.get('tau_from_tstar', {}).get('value'))} s; simulation-based tau = "
            f"{_fmt(ss.get('tau_simulation', {}).get('value'))} s"
        )
    if "log_bayes_factor_II_vs_I" in summary:
        lines.append(
            f"\nln B(II vs I) = {summary['log_bayes_factor_II_vs_I']:.2f} +- "
            f"{summary['log_bayes_factor_err']:.2f}: {summary['bayes_factor_wording']}"
        )
    for w in summary.get("warnings", []):
        lines.append(f"warning: {w}")
    return "\n".join(lines)


def _fmt(x) -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.4g}"
