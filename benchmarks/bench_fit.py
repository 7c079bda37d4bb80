"""The main job: calib fit data/hexadecane.csv, where its time goes, and the emulator's gain."""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import Ratio, best_time

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data" / "hexadecane.csv"


def _likelihood_ratio() -> Ratio:
    from calib.io import load_experiment
    from calib.likelihood import (
        CriticalVelocityModel,
        FixedParameters,
        ParameterLayout,
        VcLogLikelihood,
        VcObservations,
    )

    exp = load_experiment([DATA])
    data = VcObservations.from_tables(exp.vc_tables)
    layout = ParameterLayout(("log10_tau", "log10_alpha"))
    rng = np.random.default_rng(0)
    x = np.column_stack(
        [np.log10(2.0) + 0.05 * rng.standard_normal(4), 6 + 0.05 * rng.standard_normal(4)]
    )
    emu = VcLogLikelihood(CriticalVelocityModel("II", "emulator"), data, FixedParameters(), layout)
    direct = VcLogLikelihood(
        CriticalVelocityModel("II", "simulation"), data, FixedParameters(), layout
    )
    emu(x)
    direct(x[:1])
    t_emu = best_time(lambda: emu(x), repeat=20)
    t_direct = best_time(lambda: direct(x), repeat=1)
    diff = np.max(np.abs(emu(x) - direct(x)))
    return Ratio(
        name="model II log-likelihood of 4 parameter sets (12 stiffnesses)",
        baseline="V_c(up) by direct return-map simulation",
        baseline_seconds=t_direct,
        candidate="V_c(up) from the emulator table",
        candidate_seconds=t_emu,
        note=f"max |ln L difference| = {diff:.3g} nats",
    )


def _fit_breakdown(quick: bool) -> Ratio:
    from calib import fit as fit_module
    from calib.fitting import FitSettings, run_fit

    timings: dict[str, float] = {}

    def timed(name, func):
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return func(*args, **kwargs)
            finally:
                timings[name] = timings.get(name, 0.0) + time.perf_counter() - t0

        return wrapper

    originals = {}
    for name in ("_estimate", "_bayes"):
        originals[name] = getattr(fit_module, name)
        setattr(fit_module, name, timed(name, originals[name]))
    import calib.reporting

    originals["build_report"] = calib.reporting.build_report
    calib.reporting.build_report = timed("report", originals["build_report"])
    out = Path(tempfile.mkdtemp(prefix="calib-bench-"))
    try:
        settings = FitSettings(out_dir=out, progress=False, max_steps=2000 if quick else 20_000)
        t0 = time.perf_counter()
        run_fit([DATA], settings)
        total = time.perf_counter() - t0
    finally:
        for name, func in originals.items():
            if name == "build_report":
                calib.reporting.build_report = func
            else:
                setattr(fit_module, name, func)
        shutil.rmtree(out, ignore_errors=True)
    parts = ", ".join(f"{k.strip('_')} {v:.1f} s" for k, v in timings.items())
    return Ratio(
        name="calib fit data/hexadecane.csv (both models, posteriors, evidence, report)",
        baseline="the 60 s budget of the issue",
        baseline_seconds=60.0,
        candidate="the whole run" + (" (quick: step cap 2000)" if quick else ""),
        candidate_seconds=total,
        target=1.0,
        note=f"where the time goes: {parts}",
    )


def run(quick: bool = False) -> list[Ratio]:
    return [_likelihood_ratio(), _fit_breakdown(quick)]
