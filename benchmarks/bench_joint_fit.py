"""The joint fit: calib fit data/hexadecane.csv data/hexadecane_stopstart.csv, where its
time goes, and the stop-start surrogate against direct simulation.

Two figures, each measured in this run:

* one stop-start likelihood call (32 parameter sets of the posterior region) from the
  surrogate in onset coordinates against the compiled protocol simulated directly, with
  the surrogate's largest error at random sets of the posterior region and random stop
  times (half of them within 5 % of each set's onset) in the note;
* the whole job (both laws: estimators, surrogates, posteriors, evidence ladder, nested
  sampling, report) against the issue's budget of 45 s, as ``calib fit`` runs it (the
  laws side by side, ``--workers auto``) and in one process (``--workers 1``), with the
  time of each stage of the latter (from the job's progress log,
  :class:`benchmarks.common.StageClock`) and the machine's load in the note.
  ``--quick`` caps the samplers at 2000 steps (then the evidence need not converge: the
  time is for the stages, not the answer).
"""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.common import FIT_STAGES, Ratio, StageClock, best_time, load_note

ROOT = Path(__file__).resolve().parent.parent
FILES = [ROOT / "data" / "hexadecane.csv", ROOT / "data" / "hexadecane_stopstart.csv"]
BUDGET = 45.0


def _surrogate_ratio() -> Ratio:
    from calib.io import load_file
    from calib.laws import get_law
    from calib.observables import StopStartSpikes

    law = get_law("II")
    obs = StopStartSpikes.from_table(load_file(FILES[1]))
    held = {s.name: s.default for s in law.specs if s.role == "header"}
    lt, la = math.log10(2.0), 6.0
    box = (("log10_tau", lt - 0.06, lt + 0.06), ("log10_alpha", la - 0.04, la + 0.04))
    fast = obs.with_surrogate(law, held, [box], [(9, 9)], densities=[(3.0, 8.0)])
    rng = np.random.default_rng(1)
    x = np.column_stack([lt + rng.uniform(-0.05, 0.05, 32), la + rng.uniform(-0.03, 0.03, 32)])
    values = held | {"tau": 10 ** x[:, 0], "alpha": 10 ** x[:, 1]}
    values = {k: np.broadcast_to(v, (32,)) for k, v in values.items()}
    exact = obs.exact()
    fast.predict(law, values, "simulation")
    t_fast = best_time(lambda: fast.predict(law, values, "simulation"), repeat=20)
    t_direct = best_time(lambda: exact.predict(law, values, "simulation"), repeat=3)
    worst = 0.0
    for row in x:
        vals = held | {"tau": 10 ** row[0], "alpha": 10 ** row[1]}
        t_c = obs.onset(law, vals)
        times = np.exp(rng.uniform(math.log(0.5), math.log(200.0), 16))
        times[:8] = t_c * np.exp(rng.normal(0.0, 0.05, 8))
        direct, _, _ = obs.branches(law, vals, times)
        approx = fast.surrogate.predict(row[None, :], np.log(times))[0]
        worst = max(worst, float(np.max(np.abs(approx - direct))))
    noise = float(np.median(obs.spike_err))
    return Ratio(
        name="stop-start predictions of 32 parameter sets (16 stops, model II)",
        baseline="the compiled protocol simulated for each set",
        baseline_seconds=t_direct,
        candidate="the surrogate in onset coordinates",
        candidate_seconds=t_fast,
        note=f"largest surrogate error at 32 random sets x 16 random stop times: "
        f"{worst * 1e3:.3g} mN = {worst / noise:.2g} of the data's noise ({noise * 1e3:.2g} mN)",
    )


def _batch_ratio() -> Ratio:
    """Stop-start predictions by direct simulation (what the fit does where the surrogate's
    cells are unreliable), one parameter set at a time against one batched call on this
    process's threads (the result is the same to the bit, tested)."""
    from calib.bayes.parallel import available_cpus
    from calib.io import load_file
    from calib.laws import get_law
    from calib.observables import StopStartSpikes
    from calib.observables.stop_start import FAST_RTOL

    law = get_law("I")
    obs = StopStartSpikes.from_table(load_file(FILES[1]))
    held = {s.name: s.default for s in law.specs if s.role == "header"}
    rng = np.random.default_rng(2)
    n = 200  # random sets over tau 1-30 s, alpha 10^4.5-10^6 (SI), around model I's fit
    values = held | {"tau": 10 ** rng.uniform(0.0, 1.5, n), "alpha": 10 ** rng.uniform(4.5, 6.0, n)}
    values = {k: np.broadcast_to(v, (n,)) for k, v in values.items()}
    rows = np.arange(n)

    def one_at_a_time():
        for i in rows:
            obs.simulate(law, {k: float(v[i]) for k, v in values.items()}, FAST_RTOL)

    obs._simulate_batch(law, values, rows[:8], FAST_RTOL)
    t_batch = best_time(lambda: obs._simulate_batch(law, values, rows, FAST_RTOL), repeat=3)
    t_single = best_time(one_at_a_time, repeat=3)
    return Ratio(
        name=f"stop-start protocol for {n} parameter sets of model I (16 stops)",
        baseline="one compiled call per set",
        baseline_seconds=t_single,
        candidate=f"one batched call, rows on {available_cpus()} CPU threads",
        candidate_seconds=t_batch,
        note=f"{1e6 * t_batch / n:.0f} us a set batched; {load_note()}",
    )


def _fit_breakdown(quick: bool) -> list[Ratio]:
    """The job as ``calib fit`` runs it (``--workers auto``: the laws side by side), and
    with ``--workers 1``, whose stages the log shows one after the other."""
    from calib.bayes.parallel import available_cpus
    from calib.fitting import FitSettings
    from calib.jobs import fit_and_report

    ratios = []
    for workers in ("auto", None):
        out = Path(tempfile.mkdtemp(prefix="calib-bench-"))
        load = load_note()
        try:
            settings = FitSettings(max_steps=2000 if quick else 20_000, workers=workers)
            with StageClock(FIT_STAGES, first="loading, observables") as clock:
                fit_and_report(FILES, settings, out_dir=out)
        finally:
            shutil.rmtree(out, ignore_errors=True)
        if workers == "auto":
            how = f"the default (--workers auto, {available_cpus()} CPUs: the laws side by side)"
            note = f"{load} at the start"
        else:
            how = "--workers 1 (everything in one process)"
            note = f"where the time goes: {clock.breakdown()}; {load} at the start"
        ratios.append(
            Ratio(
                name="calib fit data/hexadecane.csv data/hexadecane_stopstart.csv (both laws, "
                f"report), {how}",
                baseline=f"the {BUDGET:g} s budget of issue 13",
                baseline_seconds=BUDGET,
                candidate="the whole run" + (" (quick: step cap 2000)" if quick else ""),
                candidate_seconds=clock.total,
                target=1.0,
                note=note,
            )
        )
    return ratios


def run(quick: bool = False) -> list[Ratio]:
    return [_surrogate_ratio(), _batch_ratio(), *_fit_breakdown(quick)]
