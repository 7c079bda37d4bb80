"""The Gaussian log-likelihood against scipy.stats, for every shape of sigma it is given."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from calib.likelihood import gaussian_log_likelihood


@pytest.mark.parametrize("shape", ["per sample", "per row", "scalar"])
def test_matches_scipy_whatever_the_shape_of_sigma(rng, shape):
    observed = rng.normal(size=50)
    predicted = rng.normal(size=(3, 50))
    row_sigma = np.array([0.5, 1.0, 2.0])
    sigma = {
        "per sample": np.repeat(row_sigma[:, None], 50, axis=1),
        "per row": row_sigma[:, None],
        "scalar": 0.7,
    }[shape]
    full = np.broadcast_to(sigma, predicted.shape)
    want = stats.norm.logpdf(observed[None, :], predicted, full).sum(axis=1)
    got = gaussian_log_likelihood(observed[None, :], predicted, sigma)
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_the_noise_scale_is_constrained(rng):
    # ln L over sigma peaks at the residuals' rms (the N ln sigma term is kept)
    r = rng.normal(0, 2e-4, 1000)
    sigmas = np.geomspace(1e-5, 1e-1, 401)
    ll = gaussian_log_likelihood(r[None, :], np.zeros((sigmas.size, 1)), sigmas[:, None])
    assert sigmas[np.argmax(ll)] == pytest.approx(np.sqrt(np.mean(r**2)), rel=0.03)
