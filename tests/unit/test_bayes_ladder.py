"""sample_ladder: every rung against closed-form power posteriors, error paths, resume."""

from __future__ import annotations

import numpy as np
import pytest

from calib.bayes.ladder import sample_ladder
from calib.bayes.sampler import LikelihoodNaNError
from calib.errors import InputError
from calib.priors import JointPrior, Normal, Uniform

MEAN = np.array([1.0, -2.0])
COV = np.array([[0.04, 0.018], [0.018, 0.09]])
PRECISION = np.linalg.inv(COV)
PRIOR_SD = 3.0
PRIOR = JointPrior(["a", "b"], [Normal(0.0, PRIOR_SD), Normal(0.0, PRIOR_SD)])
BETAS = np.array([0.0, 1e-3, 0.03, 0.3, 1.0])
SHORT = dict(max_steps=400, min_steps=400, check_every=100, vectorize=True)


def gaussian_loglike(x):
    d = np.atleast_2d(x) - MEAN
    return -0.5 * np.einsum("...i,ij,...j->...", d, PRECISION, d)


def expected_log_likelihood(beta):
    """E_beta[ln L] for the Gaussian power posterior N(mu_b, S_b), S_b^-1 = P0 + beta P."""
    cov = np.linalg.inv(np.eye(2) / PRIOR_SD**2 + beta * PRECISION)
    mean = cov @ (beta * PRECISION @ MEAN)
    d = mean - MEAN
    return -0.5 * (np.trace(PRECISION @ cov) + d @ PRECISION @ d)


@pytest.mark.parametrize("swap_every", [0, 1])
def test_every_rung_matches_its_power_posterior(swap_every):
    result = sample_ladder(
        gaussian_loglike,
        PRIOR,
        BETAS,
        rng=np.random.default_rng(1),
        vectorize=True,
        swap_every=swap_every,
    )
    assert all(r.converged for r in result.rungs), [r.message for r in result.rungs]
    for rung, beta in zip(result.rungs, BETAS, strict=True):
        assert rung.temperature_beta == beta
        like = rung.log_likelihood
        standard_error = np.std(like) / np.sqrt(rung.effective_sample_size)
        assert abs(np.mean(like) - expected_log_likelihood(beta)) < 4 * standard_error, beta
        np.testing.assert_allclose(like, gaussian_loglike(rung.samples))
        np.testing.assert_allclose(rung.log_prior, PRIOR.logpdf(rung.samples))
    assert result.rungs[0].n_steps == 0  # exact prior draws
    assert result.n_steps == result.rungs[-1].n_steps
    if swap_every:
        assert np.all(result.swap_acceptance > 0.1)


def test_nan_likelihood_raises():
    def nan_far_out(x):
        x = np.atleast_2d(x)
        return np.where(x[:, 0] > 5.0, np.nan, gaussian_loglike(x))

    with pytest.raises(LikelihoodNaNError, match=r"returned nan at a=.*bug in the likelihood"):
        sample_ladder(nan_far_out, PRIOR, BETAS, rng=np.random.default_rng(2), **SHORT)


def test_minus_inf_region_is_never_visited():
    def cut(x):
        x = np.atleast_2d(x)
        return np.where(x[:, 1] < -2.5, -np.inf, gaussian_loglike(x))

    result = sample_ladder(cut, PRIOR, BETAS, rng=np.random.default_rng(3), **SHORT)
    for rung in result.rungs:
        assert np.all(rung.samples[:, 1] >= -2.5)
        assert np.all(np.isfinite(rung.log_likelihood))
    assert np.isneginf(result.log_likelihood_prior_draws).any()


def test_outside_prior_never_reaches_the_likelihood():
    calls = []

    def spy(x):
        calls.append(np.array(x))
        return gaussian_loglike(x)

    narrow = JointPrior(["a", "b"], [Uniform(0.9, 1.1), Uniform(-10.0, 10.0)])
    sample_ladder(spy, narrow, BETAS, rng=np.random.default_rng(4), **SHORT)
    assert all(np.all((c[:, 0] >= 0.9) & (c[:, 0] <= 1.1)) for c in calls)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(betas=[0.1, 0.5, 1.0]), r"betas must increase from 0, got \[0.1, 0.5, 1.0\]"),
        (dict(betas=[0.0, 0.5, 2.0]), r"betas must lie in \[0, 1\], got largest 2.0"),
        (dict(nwalkers=3), r"nwalkers=3 is below 2 \* ndim = 4"),
        (dict(resume=True), "resume=True needs a backend_path"),
    ],
)
def test_bad_settings_raise(kwargs, match):
    settings = dict(betas=BETAS) | kwargs
    betas = settings.pop("betas")
    with pytest.raises(InputError, match=match):
        sample_ladder(gaussian_loglike, PRIOR, betas, rng=np.random.default_rng(5), **settings)


class Interrupt(Exception):
    pass


def test_resume_continues_an_interrupted_ladder(tmp_path):
    path = tmp_path / "ladder.h5"
    kwargs = dict(max_steps=500, min_steps=500, check_every=100, vectorize=True)
    reference = sample_ladder(
        gaussian_loglike, PRIOR, BETAS, rng=np.random.default_rng(6), **kwargs
    )

    calls = {"n": 0}

    def dies_after_250_steps(x):
        calls["n"] += 1
        if calls["n"] > 2 + 2 * 250:  # prior draws, start, then two half-steps per step
            raise Interrupt
        return gaussian_loglike(x)

    with pytest.raises(Interrupt):
        sample_ladder(
            dies_after_250_steps,
            PRIOR,
            BETAS,
            rng=np.random.default_rng(6),
            backend_path=path,
            **kwargs,
        )
    resumed = sample_ladder(
        gaussian_loglike,
        PRIOR,
        BETAS,
        rng=np.random.default_rng(99),  # ignored on resume: the stored state carries on
        backend_path=path,
        resume=True,
        **kwargs,
    )
    assert resumed.n_steps == 500
    for a, b in zip(resumed.rungs, reference.rungs, strict=True):
        np.testing.assert_array_equal(a.samples, b.samples)
        np.testing.assert_array_equal(a.log_likelihood, b.log_likelihood)
    np.testing.assert_array_equal(resumed.swap_acceptance, reference.swap_acceptance)

    with pytest.raises(InputError, match=r"cannot resume .*: it holds 5 rungs x 32 walkers"):
        sample_ladder(
            gaussian_loglike,
            PRIOR,
            BETAS,
            rng=np.random.default_rng(6),
            backend_path=path,
            resume=True,
            nwalkers=16,
            **kwargs,
        )


def test_a_ladder_killed_before_its_first_check_starts_again_on_resume(tmp_path):
    """Killed (no clean-up runs) before anything but the prior draws was stored --
    measured: Ctrl-C in the first seconds of a fit's ladder on parallel workers, after
    which --resume died on the missing generator state: resuming starts afresh, as the
    same run from the start would."""
    from calib.bayes.ladder import _Store

    path = tmp_path / "ladder.h5"
    kwargs = dict(max_steps=300, min_steps=300, check_every=100, vectorize=True)
    draws = PRIOR.sample(np.random.default_rng(0), 8)
    store = _Store(path, "evidence/ladder")  # what a killed run leaves: the group, created
    store.create(BETAS, 32, PRIOR.ndim, draws, gaussian_loglike(draws))
    assert not store.exists()
    resumed = sample_ladder(
        gaussian_loglike,
        PRIOR,
        BETAS,
        rng=np.random.default_rng(6),
        backend_path=path,
        resume=True,
        **kwargs,
    )
    fresh = sample_ladder(gaussian_loglike, PRIOR, BETAS, rng=np.random.default_rng(6), **kwargs)
    for a, b in zip(resumed.rungs, fresh.rungs, strict=True):
        np.testing.assert_array_equal(a.samples, b.samples)
    assert store.exists()  # written through now
    import h5py

    with h5py.File(path, "a") as f:  # what a write killed half-way leaves
        f["evidence/ladder"].attrs["iteration"] = -1
    assert not store.exists()
    path.write_bytes(b"not an HDF5 file")  # a file left unreadable
    assert not store.exists()
    store.create(BETAS, 32, PRIOR.ndim, draws, gaussian_loglike(draws))  # replaces it


def test_error_budget_stops_rungs_sooner_and_is_reported():
    """A rung converges for the evidence once its share of the Monte Carlo error of ln Z is
    below the budget: a larger budget stops the ladder sooner, on the same chain, and
    every rung that converged that way names the budget it met."""
    seen = []

    def budget(mean, var):
        seen.append((mean.shape, var.shape))
        return 0.5

    runs = {
        name: sample_ladder(
            gaussian_loglike,
            PRIOR,
            BETAS,
            rng=np.random.default_rng(3),
            vectorize=True,
            max_steps=5000,
            error_budget=fn,
        )
        for name, fn in (("floor", None), ("budget", budget))
    }
    assert all(r.converged for r in runs["budget"].rungs)
    assert runs["budget"].n_steps < runs["floor"].n_steps
    assert seen and seen[0] == ((len(BETAS),), (len(BETAS),))  # rung 0 included
    evidence_rungs = [r for r in runs["budget"].rungs[1:] if "for the evidence" in r.message]
    assert evidence_rungs and all("< 0.5 nats" in r.message for r in evidence_rungs)


def test_a_rung_over_the_settled_budget_is_reopened_before_the_ladder_stops():
    """Rungs that converged for the evidence under an earlier, larger budget are checked
    again when the last rung converges: one whose share of the Monte Carlo error is
    above the settled budget is reopened (the ladder then runs on); a rung that met
    the posterior's criterion (n_tau autocorrelation times) stays converged."""
    from calib.bayes.ladder import _Chain, _LadderState, _reopen_over_budget, _Rule

    rng = np.random.default_rng(0)
    n, n_rungs, walkers = 600, 3, 8
    chain = _Chain(n_rungs, walkers, 1)
    spread = np.array([1.0, 30.0, 30.0])  # ln L noise of each rung
    for _ in range(n + 1):
        chain.append(
            rng.normal(size=(n_rungs, walkers, 1)),
            spread[:, None] * rng.normal(size=(n_rungs, walkers)),
            np.zeros((n_rungs, walkers)),
        )
    state = _LadderState(
        chain=chain,
        prior_draws=np.zeros((4, 1)),
        prior_log_like=np.zeros(4),
        generator=rng,
        accepted=np.zeros((n_rungs, walkers), dtype=np.int64),
        swaps_tried=np.zeros(2, dtype=np.int64),
        swaps_taken=np.zeros(2, dtype=np.int64),
        converged_at=np.array([500, 500, 300]),
        # rung 2's last tau estimate makes n > n_tau * tau (the posterior's criterion)
        previous_tau=np.array([[100.0], [100.0], [5.0]]),
        tau_at=np.full(n_rungs, 500),
        budget=np.full(n_rungs, 10.0),
    )
    weights = np.full(n_rungs, 0.3)
    rule = _Rule(50.0, 0.01, 5000, 500, 100, 1, error_budget=lambda m, v: 0.0)
    _reopen_over_budget(state, n, weights, rule, False, 1.0)
    assert state.converged_at.tolist() == [500, 500, 300]  # every share is below 1 nat
    _reopen_over_budget(state, n, weights, rule, False, 0.01)
    # shares: 0.3 x 1 / sqrt(300 x 8) = 0.006 < 0.01 for rung 0; ~0.18 for rungs 1, 2
    assert state.converged_at.tolist() == [500, -1, 300]
    assert np.all(state.budget == 0.01)


def test_error_budget_is_the_share_of_the_quadratures_discretisation_error():
    """_ErrorBudget (what the ladder is given) against the discretisation error that
    thermodynamic_integration reports for the same rungs."""
    from types import SimpleNamespace

    from calib.bayes.evidence import MC_SHARE_OF_QUADRATURE, _ErrorBudget, _Quadrature

    rng = np.random.default_rng(7)
    betas = np.linspace(0.0, 1.0, 8) ** 5
    rungs = [
        SimpleNamespace(log_likelihood=rng.normal(-50.0 / (b + 0.05), 3.0, 400),
                        effective_sample_size=200.0)
        for b in betas
    ]  # fmt: skip
    quadrature = _Quadrature.of(rungs, betas, 5.0, None)
    mean = np.array([np.mean(r.log_likelihood) for r in rungs])
    var = np.array([np.var(r.log_likelihood) for r in rungs])
    expected = MC_SHARE_OF_QUADRATURE * quadrature.discretisation_error / np.sqrt(len(betas) - 1)
    assert quadrature.discretisation_error > 1.0
    assert _ErrorBudget(betas, 5.0)(mean, var) == pytest.approx(expected, rel=1e-12)
