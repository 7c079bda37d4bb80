"""Physics-agnostic Bayesian machinery: priors, posterior sampling, evidence, model comparison.

Everything here sees only log-densities: a :class:`~calib.priors.JointPrior`
and a log-likelihood callable ``ln L(x)`` (``-inf`` for impossible parameters).

- :mod:`calib.priors` -- proper priors (Uniform, LogUniform, Normal, TruncatedNormal)
- :mod:`calib.bayes.sampler` -- :func:`sample_posterior` (emcee, run to convergence, resumable)
- :mod:`calib.bayes.evidence` -- :func:`thermodynamic_integration`, Laplace, BIC
- :mod:`calib.bayes.nested` -- :func:`nested_sampling` (dynesty), a second ln Z
- :mod:`calib.bayes.compare` -- Bayes factors and their Kass & Raftery wording
- :mod:`calib.bayes.parallel` -- :func:`make_pool` (multiprocessing or dask)
"""

from calib.bayes.compare import BayesFactor, bayes_factor, kass_raftery
from calib.bayes.evidence import (
    EvidenceResult,
    LaplaceResult,
    bic_evidence,
    laplace_evidence,
    temperature_ladder,
    thermodynamic_integration,
)
from calib.bayes.nested import NestedResult, nested_sampling
from calib.bayes.parallel import make_pool
from calib.bayes.sampler import ChainResult, LikelihoodNaNError, sample_posterior
from calib.priors import JointPrior, LogUniform, Normal, Prior, TruncatedNormal, Uniform

__all__ = [
    "BayesFactor",
    "ChainResult",
    "EvidenceResult",
    "JointPrior",
    "LaplaceResult",
    "LikelihoodNaNError",
    "LogUniform",
    "NestedResult",
    "Normal",
    "Prior",
    "TruncatedNormal",
    "Uniform",
    "bayes_factor",
    "bic_evidence",
    "kass_raftery",
    "laplace_evidence",
    "make_pool",
    "nested_sampling",
    "sample_posterior",
    "temperature_ladder",
    "thermodynamic_integration",
]
