"""Convergence checks: R-hat and ESS against independent facts, each check's pass and fail,
and the whole report on a bimodal posterior sampled by the project's own sampler."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.special import logsumexp

from calib.bayes import diagnostics as dg
from calib.bayes.evidence import laplace_evidence, thermodynamic_integration
from calib.bayes.sampler import sample_posterior
from calib.errors import InputError
from calib.optimize import PosteriorDensity, UnitBox, find_modes, overdispersed_starts
from calib.priors import JointPrior, Uniform

# ---------------------------------------------------------------------------
# R-hat and ESS
# ---------------------------------------------------------------------------


def ar1(rng, phi, n, m, sd=1.0):
    """m independent AR(1) chains of length n, stationary variance sd**2."""
    x = np.empty((n, m))
    x[0] = rng.standard_normal(m) * sd
    noise = rng.standard_normal((n, m)) * sd * math.sqrt(1 - phi**2)
    for t in range(1, n):
        x[t] = phi * x[t - 1] + noise[t]
    return x


def reference_chains():
    """A deterministic (n=60, m=4) array: the values below do not depend on any RNG."""
    t = np.arange(60)[:, None]
    c = np.arange(4)[None, :]
    return np.sin(0.7 * t + c) + 0.05 * c + ((37 * t + 11 * c) % 17) / 17.0


def test_split_rhat_hand_computed():
    # chains 1,2,3,4 and 5,6,7,8 split into [1,2] [3,4] [5,6] [7,8]: means 1.5, 3.5, 5.5, 7.5
    # (variance 20/3), within-chain variances 1/2; var+ = (1/2)(1/2) + 20/3 = 83/12
    chains = np.array([[1.0, 5.0], [2.0, 6.0], [3.0, 7.0], [4.0, 8.0]])
    assert dg.split_rhat(chains) == pytest.approx(math.sqrt(83 / 6), rel=1e-12)
    # rank normalisation cannot change the order, so this one is large too
    assert dg.rhat(chains) > 2.0


def test_against_arviz_reference_values():
    """Values computed once with ArviZ 0.23.4 (az.rhat method='rank'/'split', az.ess
    method='bulk'/'tail') on the deterministic arrays: a second implementation."""
    x = reference_chains()
    assert dg.rhat(x) == pytest.approx(0.9872865178761207, rel=1e-10)
    assert dg.split_rhat(x) == pytest.approx(0.9857973826096081, rel=1e-10)
    assert dg.ess_bulk(x) == pytest.approx(111.0736015673914, rel=1e-10)
    assert dg.ess_tail(x) == pytest.approx(200.79529554317153, rel=1e-10)
    x[:, 3] += 1.0
    assert dg.rhat(x) == pytest.approx(1.1582873798229443, rel=1e-10)
    assert dg.split_rhat(x) == pytest.approx(1.1641837784601823, rel=1e-10)
    assert dg.ess_bulk(x) == pytest.approx(83.22944901224368, rel=1e-10)
    assert dg.ess_tail(x) == pytest.approx(123.49871268526894, rel=1e-10)


def test_iid_normal_chains_give_rhat_one_and_full_ess():
    x = np.random.default_rng(1).standard_normal((1000, 8))
    assert abs(dg.rhat(x) - 1.0) < 0.01
    assert abs(dg.split_rhat(x) - 1.0) < 0.01
    # ESS of 8000 iid draws: relative standard error of the estimate ~ a few %
    assert dg.ess_bulk(x) == pytest.approx(8000, rel=0.1)
    assert dg.ess_tail(x) == pytest.approx(8000, rel=0.15)


def test_shifted_means_give_large_rhat():
    x = np.random.default_rng(2).standard_normal((1000, 4))
    x[:, 0] += 2.0  # one chain in another place: B/W ~ 0.75 for 8 split chains
    assert dg.rhat(x) > 1.2
    assert dg.split_rhat(x) > 1.2


def test_folded_rhat_catches_a_chain_with_another_scale():
    """Same mean, different spread: the bulk R-hat is blind, the folded (tail) one is not."""
    x = np.random.default_rng(3).standard_normal((1000, 4))
    x[:, :2] *= 3.0
    assert dg.split_rhat(x) < 1.01
    assert dg.rhat(x) > 1.1


def test_rank_rhat_is_invariant_under_monotone_maps():
    x = ar1(np.random.default_rng(4), 0.5, 300, 4)
    x[:, 1] += 0.3
    assert dg.rhat(np.exp(x)) == pytest.approx(dg.rhat(x), rel=1e-12)
    assert dg.ess_bulk(np.exp(3 * x)) == pytest.approx(dg.ess_bulk(x), rel=1e-12)
    assert dg.split_rhat(np.exp(x)) != pytest.approx(dg.split_rhat(x), rel=1e-3)


def test_ess_of_ar1_matches_closed_form():
    phi = 0.8  # integrated autocorrelation time (1 + phi) / (1 - phi) = 9
    x = ar1(np.random.default_rng(5), phi, 5000, 4)
    assert dg.ess_bulk(x) == pytest.approx(4 * 5000 / 9, rel=0.15)


def test_mean_standard_error_of_correlated_walkers():
    """Error of the grand mean of 16 AR(1) walkers: sd sqrt(tau / N), tau = 19."""
    phi, n, m = 0.9, 4000, 16
    x = ar1(np.random.default_rng(6), phi, n, m)
    expected = math.sqrt((1 + phi) / (1 - phi) / (n * m))
    assert dg.mean_standard_error(x) == pytest.approx(expected, rel=0.3)
    # and never below the independent-draws error
    iid = np.random.default_rng(7).standard_normal((n, m))
    assert dg.mean_standard_error(iid) >= np.std(iid, ddof=1) / math.sqrt(n * m)


def test_frozen_chains():
    constant = np.ones((10, 3)) * np.array([1.0, 2.0, 3.0])
    assert dg.rhat(constant) == math.inf
    assert dg.split_rhat(constant) == math.inf
    assert dg.rhat(np.ones((10, 3))) == math.inf  # nothing moved at all
    assert dg.ess_bulk(constant) == 0.0


def test_bad_chain_arrays_raise():
    with pytest.raises(InputError, match="at least 4 are needed"):
        dg.rhat(np.zeros((3, 2)))
    with pytest.raises(InputError, match="non-finite"):
        dg.rhat(np.array([[1.0, np.nan]] * 5))
    with pytest.raises(InputError, match=r"\(n_draws, n_chains\)"):
        dg.rhat(np.zeros((5, 2, 2)))


# ---------------------------------------------------------------------------
# checks on synthetic ensembles
# ---------------------------------------------------------------------------


def ensembles(rng, k=2, n=400, w=16, q=2, phi=0.5):
    """K ensembles of w AR(1) walkers with q quantities, all of the same N(0, 1)."""
    return [np.stack([ar1(rng, phi, n, w) for _ in range(q)], axis=-1) for _ in range(k)]


def test_rhat_check_passes_mixed_and_fails_split_ensembles():
    draws = ensembles(np.random.default_rng(10))
    check = dg.check_rhat(draws, ["a", "b"])
    assert check.passed, check.message
    assert check.threshold == dg.RHAT_THRESHOLD
    assert np.all(check.rhat_walkers < 1.02) and np.all(check.ensemble_p_values > 1e-3)

    # a whole ensemble in another mode (offset 5 sd in a): rank normalisation bounds R-hat;
    # half the chains wholly above the rest give normal scores |Z| on each side, so
    # B/W = (2/pi) / (1 - 2/pi) and R-hat -> sqrt(pi / (pi - 2)) = 1.66
    draws[1] = draws[1] + np.array([5.0, 0.0])
    check = dg.check_rhat(draws, ["a", "b"])
    assert not check.passed
    assert check.rhat_walkers[0] == pytest.approx(math.sqrt(math.pi / (math.pi - 2)), rel=0.02)
    assert check.rhat_ensembles[0] > 1.5
    assert check.ensemble_p_values[0] < 1e-10
    assert check.rhat_walkers[1] < 1.05
    assert "R-hat of a exceeds 1.05" in check.message
    assert "different regions or modes" in check.message


def test_rhat_check_small_ensemble_offset_is_caught_by_the_ensemble_means():
    """An offset of 0.5 sd: walkers' R-hat ~1.03 (passes), ensemble means' ~1.4 (fails)."""
    draws = ensembles(np.random.default_rng(11), n=2000, phi=0.0)
    draws[1] = draws[1] + np.array([0.5, 0.0])
    check = dg.check_rhat(draws, ["a", "b"])
    assert check.rhat_walkers[0] < dg.RHAT_THRESHOLD
    assert check.rhat_ensembles[0] > 1.2 and check.ensemble_p_values[0] < 1e-6
    assert not check.passed and "ensembles' means differ" in check.message


def test_rhat_check_one_walker_stuck_elsewhere():
    draws = ensembles(np.random.default_rng(12))
    draws[0][:, 3, :] = [4.0, 4.0]  # frozen in a spike
    check = dg.check_rhat(draws, ["a", "b"])
    assert not check.passed
    assert np.all(check.rhat_walkers > dg.RHAT_THRESHOLD)


def test_rhat_check_needs_two_ensembles():
    draws = ensembles(np.random.default_rng(13), k=1)
    check = dg.check_rhat(draws, ["a", "b"])
    assert not check.passed
    assert "needs 2 independent ensembles" in check.message
    assert np.all(np.isnan(check.rhat_ensembles))


def test_ess_check():
    draws = ensembles(np.random.default_rng(14))
    check = dg.check_effective_sample_size(draws, ["a", "b"])
    assert check.passed, check.message
    # 2 x 16 walkers x 400 draws with tau = 3
    np.testing.assert_allclose(check.ess_bulk, 2 * 16 * 400 / 3, rtol=0.2)
    short = [d[:20, :2] for d in draws]
    check = dg.check_effective_sample_size(short, ["a", "b"])
    assert not check.passed and "too few effective draws" in check.message


def test_acceptance_check():
    rng = np.random.default_rng(15)
    fine = [rng.uniform(0.3, 0.5, 16), rng.uniform(0.3, 0.5, 16)]
    check = dg.check_walker_acceptance(fine)
    assert check.passed, check.message
    low = [fine[0].copy(), fine[1]]
    low[0][5] = 0.04  # < 0.2 x median ~0.4
    check = dg.check_walker_acceptance(low)
    assert not check.passed and check.stuck_walkers == ((0, 5),)
    assert "1 walker(s) stuck" in check.message
    frozen = [np.full(16, 0.01), fine[1]]
    check = dg.check_walker_acceptance(frozen)
    assert not check.passed and "frozen" in check.message
    # a walker with a normal overall fraction that never moved after burn-in
    draws = ensembles(rng, n=50)
    draws[1][:, 7] = draws[1][0, 7]
    check = dg.check_walker_acceptance(fine, draws)
    assert not check.passed and (1, 7) in check.stuck_walkers
    assert "1 never moved after burn-in" in check.message


def _ll(draws):
    """A stand-in ln L per draw: -0.5 |x|^2."""
    return -0.5 * np.sum(draws**2, axis=-1)


def test_ladder_agreement_no_false_alarm_on_strongly_correlated_chains():
    """Both sides from the same distribution with tau = 39 (phi = 0.95): 20 seeds, at
    most one false alarm allowed (the threshold aims at ~1 %)."""
    alarms = 0
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        post = ensembles(rng, k=2, n=1500, phi=0.95)
        ladder = ensembles(rng, k=1, n=1500, phi=0.95)[0]
        check = dg.check_ladder_agreement(
            post, [_ll(d) for d in post], ladder, _ll(ladder), ["a", "b"]
        )
        alarms += not check.passed
    assert alarms <= 1


def test_ladder_agreement_catches_a_shifted_rung():
    rng = np.random.default_rng(16)
    post = ensembles(rng, k=2, n=600)
    ladder = ensembles(rng, k=1, n=600)[0] + np.array([0.0, 1.0])
    check = dg.check_ladder_agreement(post, [_ll(d) for d in post], ladder, _ll(ladder), "ab")
    assert not check.passed
    failed = {c.statistic.split(" ")[0] for c in check.comparisons if not c.passed}
    assert failed >= {"P(b", "mean"}
    assert not any(c.parameter == "a" and not c.passed for c in check.comparisons)
    assert "disagree" in check.message and "quantile of b" in check.message


def test_ladder_agreement_bad_shapes_raise():
    post = ensembles(np.random.default_rng(17), k=1)
    with pytest.raises(InputError, match="ladder draws"):
        dg.check_ladder_agreement(post, [_ll(post[0])], post[0][:, :, 0], _ll(post[0]), "ab")


def test_evidence_check_reports_the_hexadecane_disagreement():
    estimates = [
        dg.EvidenceEstimate("thermodynamic integration", -740.0, 0.3),
        dg.EvidenceEstimate("stepping stone", -740.4, 0.2),
        dg.EvidenceEstimate("Laplace", -4385.0, None, dg.LAPLACE_ASSUMPTION),
    ]
    check = dg.check_evidence_agreement(estimates)
    assert not check.passed
    pair = next(p for p in check.pairs if p.second == "Laplace" and p.first.startswith("thermo"))
    assert pair.difference == pytest.approx(3645.0)
    assert pair.combined_error == pytest.approx(0.3)
    assert pair.tolerance == pytest.approx(1.0)  # max(3 x 0.3, 1 nat)
    ti_ss = check.pairs[0]
    assert ti_ss.passed and ti_ss.z == pytest.approx(0.4 / math.hypot(0.3, 0.2))
    assert "Laplace assumes a single Gaussian mode" in check.message
    assert "3.64e+03 nats" in check.message


def test_evidence_check_tolerances():
    close = [
        dg.EvidenceEstimate("thermodynamic integration", -10.0, 0.05),
        dg.EvidenceEstimate("Laplace", -10.9, None),  # within 1 nat although 18 sigma
    ]
    assert dg.check_evidence_agreement(close).passed
    wide = [
        dg.EvidenceEstimate("thermodynamic integration", -10.0, 1.0),
        dg.EvidenceEstimate("stepping stone", -13.5, 1.0),  # 2.5 sigma of 1.41
    ]
    assert dg.check_evidence_agreement(wide).passed
    apart = [wide[0], dg.EvidenceEstimate("stepping stone", -14.5, 1.0)]  # 3.2 sigma
    assert not dg.check_evidence_agreement(apart).passed
    missing = [wide[0], dg.EvidenceEstimate("Laplace", None)]
    check = dg.check_evidence_agreement(missing)
    assert check.passed and check.unavailable == ("Laplace",)
    assert "Laplace gave no estimate" in check.message


def test_best_fit_outside_names_the_cause():
    rng = np.random.default_rng(18)
    names = ("tau", "alpha")
    # the posterior of the report: tau 3.753 s [3.654, 3.855]
    samples = np.column_stack([rng.normal(3.753, 0.051, 4000), rng.normal(6.56e5, 7e3, 4000)])
    density = -0.5 * np.sum(((samples - [3.753, 6.56e5]) / [0.051, 7e3]) ** 2, axis=1) - 390
    best = np.array([3.326, 8.27e5])

    missed = dg.check_best_fit(best, 42.07, samples, density, names)
    assert not missed.passed
    assert [o.parameter for o in missed.outside] == ["tau", "alpha"]
    assert missed.outside[0].low == pytest.approx(3.654, abs=0.01)
    assert "a mode missed by the sampler" in missed.message
    assert "tau = 3.326 not in [3.65" in missed.message

    spike = dg.check_best_fit(best, float(np.max(density)), samples, density, names)
    assert "multimodality or a narrow spike" in spike.outside[0].cause

    prior = JointPrior(names, [Uniform(3.3, 5.0), Uniform(1e5, 1e6)])
    at_bound = np.array([3.3, 6.56e5])
    edge = dg.check_best_fit(
        at_bound, float(np.max(density)), samples, density, names, box=UnitBox.from_prior(prior)
    )
    assert [o.parameter for o in edge.outside] == ["tau"]
    assert "boundary/prior effect" in edge.message

    inside = dg.check_best_fit(np.array([3.75, 6.6e5]), -390.0, samples, density, names)
    assert inside.passed and inside.outside == ()


# ---------------------------------------------------------------------------
# the whole report on a bimodal posterior, sampled by sample_posterior
# ---------------------------------------------------------------------------

CENTRES = np.array([[-3.0, 0.0], [3.0, 1.0]])
SD = 0.3
WEIGHTS = np.array([0.7, 0.3])
BOX = JointPrior(["a", "b"], [Uniform(-6.0, 6.0), Uniform(-6.0, 6.0)])
SAMPLER = dict(nwalkers=16, max_steps=4000, vectorize=True)


def mixture_loglike(x):
    x = np.atleast_2d(x)
    d2 = np.sum((x[:, None, :] - CENTRES[None]) ** 2, axis=-1) / SD**2
    return logsumexp(np.log(WEIGHTS) - 0.5 * d2 - math.log(2 * math.pi * SD**2), axis=1)


@pytest.fixture(scope="module")
def mixture():
    """Mode search and ladder of the mixture, shared by the bimodal tests."""
    density = PosteriorDensity(mixture_loglike, BOX)
    search = find_modes(density, BOX, rng=np.random.default_rng(21))
    evidence = thermodynamic_integration(
        mixture_loglike, BOX, CENTRES[0], rng=np.random.default_rng(22), n_temperatures=10,
        **SAMPLER,
    )  # fmt: skip
    return search, evidence


def test_the_ladder_gets_the_known_mixture_right(mixture):
    """The reference the checks lean on: from the prior, with exchanges, the beta = 1 rung
    holds the modes in their weights 0.7 : 0.3, and ln Z = ln(1/144)."""
    _, evidence = mixture
    assert evidence.converged, evidence.message
    share = np.mean(evidence.posterior.samples[:, 0] < 0)
    assert share == pytest.approx(0.7, abs=0.05)
    assert evidence.log_evidence == pytest.approx(-math.log(144.0), abs=4 * evidence.error + 0.05)


def _report(mixture, starts, seed):
    search, evidence = mixture
    runs = [
        sample_posterior(mixture_loglike, BOX, x0, rng=np.random.default_rng(seed + i), **SAMPLER)
        for i, x0 in enumerate(starts)
    ]
    laplace = laplace_evidence(mixture_loglike, BOX, search.best.location, vectorize=True)
    return runs, dg.assess_convergence(
        runs,
        ladder_posterior=evidence.posterior,
        evidence=dg.evidence_estimates(evidence, laplace),
        modes=search,
        best_fit=search.best.location,
        best_fit_log_density=search.best.log_density,
    )


@pytest.mark.parametrize("mode", [0, 1])
def test_two_ensembles_in_the_same_mode_are_caught(mixture, mode):
    """Both ensembles start in one mode and never leave it: R-hat cannot see the other
    mode, the ladder and the mode search do."""
    runs, report = _report(mixture, [CENTRES[mode], CENTRES[mode]], seed=30 + 10 * mode)
    assert all(r.converged for r in runs)  # the sampler's own rule is satisfied...
    assert all(np.all(np.sign(r.samples[:, 0]) == np.sign(CENTRES[mode, 0])) for r in runs)
    assert report["rhat"].passed  # ...and so is R-hat, both ensembles agree
    assert not report.converged
    assert {"ladder", "modes"} <= set(report.failed)
    missed = 1 - mode
    assert f"holds {WEIGHTS[missed]:.0%} of the mass by Laplace but 0.0% of the draws" in (
        report["modes"].message
    )
    assert "NOT converged" in report.message and "ladder:" in report.message
    if mode == 1:  # the best point, in mode 0, is then outside the intervals
        assert "best_fit" in report.failed
    json.dumps(report.to_dict())


def test_two_ensembles_in_different_modes_are_caught_by_rhat(mixture):
    runs, report = _report(mixture, [CENTRES[0], CENTRES[1]], seed=50)
    assert all(r.converged for r in runs)
    assert not report.converged
    rhat = report["rhat"]
    assert not rhat.passed
    assert rhat.rhat_walkers[0] > 1.5 and rhat.ensemble_p_values[0] < 1e-10
    assert "R-hat of a, b, ln L exceeds 1.05" in rhat.message


def test_unimodal_posterior_passes_every_check():
    """No false alarm: the whole procedure -- mode search, overdispersed starts, two runs,
    the ladder, Laplace -- on a correlated Gaussian, whose ln Z is known."""
    mean = np.array([1.0, -2.0])
    cov = np.array([[0.04, 0.018], [0.018, 0.09]])
    precision = np.linalg.inv(cov)
    prior = JointPrior(["a", "b"], [Uniform(-10.0, 10.0), Uniform(-10.0, 10.0)])

    def loglike(x):
        d = np.atleast_2d(x) - mean
        return -0.5 * np.einsum("...i,ij,...j->...", d, precision, d)

    rng = np.random.default_rng(0)
    density = PosteriorDensity(loglike, prior)
    search = find_modes(density, prior, rng=rng)
    starts = overdispersed_starts(search, density, prior, n_ensembles=2, nwalkers=16, rng=rng)
    runs = [
        sample_posterior(loglike, prior, x0, rng=child, nwalkers=16, max_steps=5000,
                         vectorize=True)
        for x0, child in zip(starts, rng.spawn(2), strict=True)
    ]  # fmt: skip
    evidence = thermodynamic_integration(
        loglike, prior, mean, rng=rng, n_temperatures=10, nwalkers=16, max_steps=5000,
        vectorize=True,
    )  # fmt: skip
    laplace = laplace_evidence(loglike, prior, search.best.location, vectorize=True)
    report = dg.assess_convergence(
        runs,
        ladder_posterior=evidence.posterior,
        evidence=dg.evidence_estimates(evidence, laplace),
        modes=search,
        best_fit=search.best.location,
        best_fit_log_density=search.best.log_density,
    )
    assert report.converged, report.message
    assert report.failed == ()
    assert [c.name for c in report.checks] == [
        "sampler", "rhat", "ess", "acceptance", "ladder", "evidence", "modes", "best_fit",
    ]  # fmt: skip
    assert report.message.startswith("converged: all 8 checks passed")
    # ln Z = ln(2 pi sqrt(det cov) / 400) in closed form; Laplace is exact for a Gaussian
    exact = math.log(2 * math.pi * math.sqrt(np.linalg.det(cov)) / 400.0)
    assert laplace.log_evidence == pytest.approx(exact, abs=1e-4)
    summary = report.to_dict()
    assert summary["converged"] is True and set(summary["checks"]) == set(report.failed) | {
        c.name for c in report.checks
    }
    json.dumps(summary)


def test_report_message_lists_every_failure():
    ok = dg.check_evidence_agreement([dg.EvidenceEstimate("TI", 1.0, 0.1)])
    bad = dg.check_evidence_agreement(
        [dg.EvidenceEstimate("TI", 1.0, 0.1), dg.EvidenceEstimate("SS", 5.0, 0.1)]
    )
    report = dg.ConvergenceReport.from_checks([ok, bad])
    assert not report.converged and report.failed == ("evidence",)
    assert report.message == f"NOT converged: evidence: {bad.message}"
    assert not dg.ConvergenceReport.from_checks([]).converged
    with pytest.raises(KeyError, match="no check 'rhat'"):
        report["rhat"]
