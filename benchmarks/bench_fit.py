"""The main job: calib fit data/hexadecane.csv, where its time goes, and the emulator's gain.

Two figures, each measured in this run:

* the model II log-likelihood of 4 parameter sets near the optimum over the 12
  stiffnesses of the file, V_c(up) from the emulator table (what the posterior uses)
  against V_c(up) simulated directly (``CriticalVelocities.exact()``), with the largest
  |ln L| difference between the two in the note;
* the whole job (:func:`calib.jobs.fit_and_report`: both laws' estimators, posteriors,
  evidence ladder, nested sampling, report) against the budget of 60 s, with the time
  of each stage from the job's own progress log (:class:`benchmarks.common.StageClock`;
  a stage includes the bookkeeping until the next message, e.g. the least squares on
  the simulation include the emulator check against direct simulation). ``--quick``
  caps the samplers at 2000 steps (the evidence need not converge then: the time is
  for the stages, not the answer).
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.common import FIT_STAGES, Ratio, StageClock, best_time, load_note

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data" / "hexadecane.csv"
BUDGET = 60.0


def _likelihood_ratio() -> Ratio:
    from calib.fitting import header_values
    from calib.io import load_experiment
    from calib.laws import get_law
    from calib.observables import CriticalVelocities
    from calib.problem import Problem

    experiment = load_experiment([DATA])
    law = get_law("II")
    header = header_values(law, experiment, [])
    vc = CriticalVelocities.from_tables(experiment.vc_tables, up_method="emulator")
    emu = Problem(law, (vc,), header)
    direct = emu.with_observables([vc.exact()])
    rng = np.random.default_rng(0)
    # around the optimum (tau ~ 2 s, 1/alpha ~ 1 um), in the sampled coordinates
    centre = emu.coordinates_of({"tau": 2.0, "alpha": 1e6})
    x = centre + 0.05 * rng.standard_normal((4, emu.ndim))
    emu(x)  # loads the table
    direct(x[:1])
    t_emu = best_time(lambda: emu(x), repeat=20)
    t_direct = best_time(lambda: direct(x), repeat=1)
    diff = float(np.max(np.abs(emu(x) - direct(x))))
    return Ratio(
        name=f"model II log-likelihood of 4 parameter sets ({vc.n} critical velocities)",
        baseline="V_c(up) by direct simulation (CriticalVelocities.exact())",
        baseline_seconds=t_direct,
        candidate="V_c(up) from the emulator table (up_method='emulator')",
        candidate_seconds=t_emu,
        note=f"max |ln L difference| = {diff:.3g} nats; {load_note()}",
    )


def _fit_breakdown(quick: bool) -> Ratio:
    from calib.fitting import FitSettings
    from calib.jobs import fit_and_report

    out = Path(tempfile.mkdtemp(prefix="calib-bench-"))
    load = load_note()
    try:
        settings = FitSettings(max_steps=2000 if quick else 20_000)
        with StageClock(FIT_STAGES, first="loading, observables") as clock:
            fit_and_report([DATA], settings, out_dir=out)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return Ratio(
        name="calib fit data/hexadecane.csv (both laws, posteriors, evidence, report)",
        baseline=f"the {BUDGET:g} s budget",
        baseline_seconds=BUDGET,
        candidate="the whole run" + (" (quick: step cap 2000)" if quick else ""),
        candidate_seconds=clock.total,
        target=1.0,
        note=f"where the time goes: {clock.breakdown()}; {load} at the start",
    )


def run(quick: bool = False) -> list[Ratio]:
    return [_likelihood_ratio(), _fit_breakdown(quick)]
