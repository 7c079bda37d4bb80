"""Evidence by thermodynamic integration: sequential emcee rungs vs the vectorised ladder.

Same toy problem (3 parameters, a cheap vectorised likelihood: a straight line
plus curvature through 12 points), same ladder (K = 20), same convergence
rule; one timing of each in this run. With ``quick`` the step cap is lowered
so both finish in seconds (then neither need converge: the ratio is per step
of work, the ln Z values are shown for reference only).
"""

from __future__ import annotations

import math
import time

import numpy as np

from benchmarks.common import Ratio
from calib.bayes.evidence import thermodynamic_integration
from calib.priors import JointPrior, Normal

X = np.linspace(0.0, 2.0, 12)
NOISE = 0.1


def _problem():
    rng = np.random.default_rng(0)
    design = np.column_stack([np.ones_like(X), X, X**2])
    y = design @ np.array([0.7, 1.3, -0.2]) + NOISE * rng.standard_normal(X.size)

    def log_likelihood(theta):
        residual = y - np.atleast_2d(theta) @ design.T
        return -0.5 * np.sum(residual**2, axis=-1) / NOISE**2 - X.size * math.log(
            math.sqrt(2 * math.pi) * NOISE
        )

    prior = JointPrior(["a", "b", "c"], [Normal(0.0, 5.0)] * 3)
    return log_likelihood, prior


def run(quick: bool) -> list[Ratio]:
    """Time both ladders once each and return their ratio."""
    log_likelihood, prior = _problem()
    settings = dict(vectorize=True, max_steps=600 if quick else 20_000)
    seconds, results = {}, {}
    for method in ("sequential", "ladder"):
        started = time.perf_counter()
        results[method] = thermodynamic_integration(
            log_likelihood,
            prior,
            np.zeros(3),
            rng=np.random.default_rng(1),
            method=method,
            **settings,
        )
        seconds[method] = time.perf_counter() - started
    steps = {m: sum(r.n_steps for r in results[m].rungs) for m in results}
    note = "; ".join(
        f"{m}: ln Z = {results[m].log_evidence:.3f} +- {results[m].error:.3f}, "
        f"converged={results[m].converged}, rung-steps={steps[m]}"
        for m in results
    )
    return [
        Ratio(
            name="thermodynamic integration, 3 parameters, K = 20",
            baseline="one emcee run per rung (method='sequential')",
            baseline_seconds=seconds["sequential"],
            candidate="all rungs in one vectorised stretch move (method='ladder')",
            candidate_seconds=seconds["ladder"],
            note=note,
        )
    ]
