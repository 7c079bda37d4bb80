"""Holds measured on friction records agree with the simulated slide-hold-slide.

The records are made here with scipy's Radau (rtol 1e-10) on the quasi-static
spring-slider with the aging law (as tests/functional/test_record_fit.py does), never
through calib's engine; the reference values come from
:func:`calib.simulation.rsf_protocols.slide_hold_slide` (calib's own integrator, refined
extremes): two implementations measuring the same quantities.
"""

from __future__ import annotations

import numpy as np
import pytest
from aging_radau import TRUTH, V0, K, aging_record, write_record  # independent generator

from calib.analysis.healing import measure_holds
from calib.io.segments import detect_segments
from calib.simulation.rsf_protocols import healing_curve, slide_hold_slide

VALUES = TRUTH | {"k": K, "v0": V0}


def shs_drive(holds, slide=200.0):
    """Slides of ``slide`` s (25 Dc/v: steady again before the next hold) between holds."""
    drive = [(V0, slide)]
    for h in holds:
        drive += [(0.0, h), (V0, slide)]
    return drive


@pytest.fixture(scope="module")
def record():
    return aging_record(shs_drive([10.0, 30.0, 100.0]), 0.1)


def test_noise_free_holds_match_the_simulated_slide_hold_slide(record):
    t, lp, mu = record
    history = detect_segments(t, displacement=lp)
    m = measure_holds(t, mu, history)
    assert [round(h.hold_time, 6) for h in m.holds] == [10.0, 30.0, 100.0]
    for h in m.holds:
        ref = slide_hold_slide("aging", VALUES, h.hold_time, v_slide=V0)
        assert h.mu_steady == pytest.approx(ref.mu_steady, abs=1e-6)
        assert h.peak == pytest.approx(ref.peak, abs=1e-5), h
        assert h.relaxation == pytest.approx(ref.relaxation, abs=1e-5), h
        assert h.t_peak - h.t_start - h.hold_time == pytest.approx(
            ref.t_peak - ref.hold_time, abs=0.05
        )


@pytest.fixture(scope="module")
def references(record):
    return {h: slide_hold_slide("aging", VALUES, h, v_slide=V0) for h in (10.0, 30.0, 100.0)}


def test_white_noise_estimates_are_within_their_errors(record, references):
    t, lp, mu = record
    sigma = 2e-4
    rng = np.random.default_rng(11)
    noisy = mu + rng.normal(0, sigma, t.size)
    m = measure_holds(t, noisy, detect_segments(t, displacement=lp))
    assert m.noise == pytest.approx(sigma, rel=0.15)
    assert len(m.holds) == 3
    for h in m.holds:
        ref = references[round(h.hold_time)]
        assert abs(h.peak - ref.peak) < 3 * h.peak_err, (h, ref.peak)
        assert abs(h.relaxation - ref.relaxation) < 3 * h.relaxation_err, (h, ref.relaxation)
        # the errors are of the size the noise allows: the steady mean of ~200 samples,
        # the fits of a few tens
        assert sigma / 20 < h.mu_steady_err < sigma / 5
        assert sigma / 10 < h.peak_err < sigma


def test_errors_describe_the_scatter_over_noise_realisations(record, references):
    """Over 30 noise draws the pulls (estimate - reference) / error have mean ~0 and
    standard deviation ~1: the errors are honest and the peak is not biased up (the raw
    maximum of the noisy samples is, by more than a sigma)."""
    t, lp, mu = record
    history = detect_segments(t, displacement=lp)
    rng = np.random.default_rng(5)
    pulls, raw_bias = [], []
    for _ in range(30):
        noisy = mu + rng.normal(0, 2e-4, t.size)
        m = measure_holds(t, noisy, history)
        for h in m.holds:
            ref = references[round(h.hold_time)]
            pulls.append(
                [
                    (h.peak - ref.peak) / h.peak_err,
                    (h.relaxation - ref.relaxation) / h.relaxation_err,
                ]
            )
            after = (t >= h.t_start + h.hold_time) & (t < h.t_start + h.hold_time + 50)
            raw_bias.append(noisy[after].max() - ref.mu_peak)
    pulls = np.array(pulls)
    assert np.all(np.abs(pulls.mean(axis=0)) < 0.45), pulls.mean(axis=0)
    assert np.all((pulls.std(axis=0) > 0.6) & (pulls.std(axis=0) < 1.5)), pulls.std(axis=0)
    assert np.mean(raw_bias) > 1.0 * 2e-4  # 1.3 sigma measured


def test_healing_rate_of_three_holds_matches_the_healing_curve(record):
    t, lp, mu = record
    # noise stated 0: unweighted, as healing_curve (the three peaks are not on a line, so
    # weights from the noise floor of a noise-free record would change the slope)
    m = measure_holds(t, mu, detect_segments(t, displacement=lp), noise=(0.0, 1.0))
    assert all(h.peak_err == 0 for h in m.holds)
    curve = healing_curve("aging", VALUES, [10.0, 30.0, 100.0], v_slide=V0)
    assert m.beta_heal == pytest.approx(curve.beta_heal, abs=1e-5)
    rng = np.random.default_rng(3)
    noisy = measure_holds(t, mu + rng.normal(0, 2e-4, t.size), detect_segments(t, displacement=lp))
    assert abs(noisy.beta_heal - curve.beta_heal) < 3 * noisy.beta_heal_err
    assert 0 < noisy.beta_heal_err < 1e-3


@pytest.mark.timeout(300)
def test_a_fit_writes_the_holds_in_the_summary_and_reads_them_back(tmp_path):
    import json

    from calib.fitting import FitSettings, run_fit
    from calib.results import FitResult

    t, lp, mu = aging_record(shs_drive([10.0, 30.0], slide=60.0), 0.1)
    rng = np.random.default_rng(17)
    mu = mu + rng.normal(0, 2e-4, t.size)
    path = write_record(tmp_path / "shs.csv", t, lp, mu)
    out = run_fit(
        [path],
        FitSettings(models=("aging",), posterior=False, joint=True),
        out_dir=tmp_path / "out",
    )
    text = (out / "summary.json").read_text()
    result = FitResult.read(out / "summary.json")
    assert [round(h.hold_time, 6) for h in result.holds] == [10.0, 30.0]
    for h in result.holds:
        ref = slide_hold_slide("aging", VALUES, h.hold_time, v_slide=V0)
        assert abs(h.data.peak.value - ref.peak) < 3 * h.data.peak.err
        law = h.laws["aging"]
        # the law's fit of the whole record, measured the same way: near the truth
        assert abs(law.peak.value - ref.peak) < 3 * law.peak.err
        assert 0 < law.peak.err < h.data.peak.err
    (rate,) = result.healing
    assert rate.n_holds == 2 and rate.data.err > 0 and "aging" in rate.laws
    assert "holds of" in result.summary() and "healing rate" in result.summary()
    # a summary written before holds existed still reads, with no holds
    old = json.loads(text)
    del old["holds"], old["healing"]
    assert FitResult.from_dict(old).holds == []

    # the report reads the holds the fit wrote: a table with the data's and the law's
    # values as summary.json holds them, and the healing figure
    from calib.presentation import format_measurement
    from calib.reporting import build_report

    build_report(out)
    markdown = (out / "report.md").read_text()
    assert "Holds (slide-hold-slide)" in markdown
    for h in result.holds:
        assert format_measurement(h.data.peak.value, h.data.peak.err) in markdown
        law = h.laws["aging"]
        assert format_measurement(law.peak.value, law.peak.err) in markdown
    assert format_measurement(rate.data.value, rate.data.err) + " per decade" in markdown
    assert (out / "figures" / "healing.png").is_file()
