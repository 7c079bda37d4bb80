"""Step detection: breakpoints and velocities of piecewise-linear load-point records with
white and correlated noise, gaps, slide-hold-slide, velocity records, glitches, the two
real records, and the coverage of the velocity errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from calib.errors import InputError
from calib.io import detect_segments, load_file, record_segments

DATA = Path(__file__).resolve().parents[2] / "data"


def piecewise(t, breaks, velocities):
    """Exact load-point displacement (m) of piecewise-constant velocities (m/s)."""
    edges = np.concatenate([[t[0]], breaks, [np.inf]])
    x = np.zeros_like(t)
    start = 0.0
    for a, b, v in zip(edges[:-1], edges[1:], velocities, strict=True):
        inside = (t >= a) & (t < b)
        x[inside] = start + v * (t[inside] - a)
        if np.isfinite(b):
            start += v * (b - a)
    return x


def ar1(rng, n, sigma, rho):
    z = rng.standard_normal(n) * sigma * np.sqrt(1 - rho**2)
    e = np.empty(n)
    e[0] = rng.standard_normal() * sigma
    for i in range(1, n):
        e[i] = rho * e[i - 1] + z[i]
    return e


@pytest.mark.parametrize("rho", [0.0, 0.7])
@pytest.mark.parametrize("gaps", [False, True])
def test_velocity_steps_with_noise(rng, rho, gaps):
    n = 4000
    t = np.sort(rng.uniform(0, 400, n)) if gaps else np.linspace(0, 400, n)
    breaks, vs = [100.0, 200.0, 300.0], [1e-6, 1e-5, 1e-6, 3e-6]
    x = piecewise(t, breaks, vs) + ar1(rng, n, 2e-7, rho)
    h = detect_segments(t, displacement=x)
    assert [s.kind for s in h.segments] == ["initial", "step_up", "step_down", "step_up"]
    spacing = np.max(np.diff(t))
    for s, b in zip(h.segments[1:], breaks, strict=True):
        assert abs(s.t_start - b) <= 2 * spacing
    for s, v in zip(h.segments, vs, strict=True):
        assert abs(s.velocity - v) < 4 * s.velocity_err
        assert s.velocity_err < 0.01 * v
    assert h.segments[1].velocity_before == pytest.approx(h.segments[0].velocity)
    assert sum(s.n_samples for s in h.segments) == n


def test_slide_hold_slide(rng):
    # slides at 10 um/s, holds of 3, 10, 30 and 100 s, sampled at 100 Hz
    t = np.arange(0, 400, 0.01)
    breaks = [50, 53, 103, 113, 163, 193, 243, 343]
    vs = [1e-5, 0, 1e-5, 0, 1e-5, 0, 1e-5, 0, 1e-5]
    x = piecewise(t, breaks, vs) + ar1(rng, t.size, 2e-7, 0.5)
    h = detect_segments(t, displacement=x)
    kinds = [s.kind for s in h.segments]
    assert kinds == ["initial"] + ["hold", "step_up"] * 4
    holds = h.holds
    assert [round(s.t_end - s.t_start) for s in holds] == [3, 10, 30, 100]
    assert h.hold_times == pytest.approx([3, 10, 30, 100], abs=0.03)
    for s in holds:
        assert abs(s.velocity) < 3 * s.velocity_err + 1e-9
    for s in h.steps:
        assert s.velocity == pytest.approx(1e-5, rel=1e-3) and s.velocity_before < 1e-8


def test_velocity_record(rng):
    t = np.arange(0, 90, 0.1)
    v = np.where(t < 30, 1e-6, np.where(t < 60, 0.0, 3e-6))
    h = detect_segments(t, velocity=v + rng.normal(0, 2e-7, t.size))
    assert [s.kind for s in h.segments] == ["initial", "hold", "step_up"]
    assert [s.t_start for s in h.segments] == pytest.approx([0, 30, 60], abs=0.11)
    for s, true in zip(h.segments, [1e-6, 0, 3e-6], strict=True):
        assert abs(s.velocity - true) < 4 * s.velocity_err
    # displacement ends: the trapezoid integral of the record
    assert h.segments[-1].displacement_end == pytest.approx(30e-6 + 90e-6, rel=0.02)


def test_noise_free_record_is_exact():
    t = np.arange(0, 100, 0.1)
    x = piecewise(t, [50.0], [1e-6, 1e-5])
    h = detect_segments(t, displacement=x)
    assert [s.kind for s in h.segments] == ["initial", "step_up"]
    assert h.segments[1].t_start == pytest.approx(50.0)
    assert [s.velocity for s in h.segments] == pytest.approx([1e-6, 1e-5], rel=1e-9)


def test_noise_free_slide_hold_slide_finds_every_hold():
    # a simulated record's displacement is exact: its holds (v ~ 1e-35 m/s from the
    # rounding of the integral) are holds, and a 3 s hold between 30 s slides is neither
    # merged away nor taken for a glitch
    t = np.arange(0, 623, 0.01)
    holds = [3, 10, 30, 100, 300]
    breaks, vs, start = [], [1e-5], 30.0
    for hold in holds:
        breaks += [start, start + hold]
        vs += [0.0, 1e-5]
        start += hold + 30.0
    x = piecewise(t, breaks, vs)
    h = detect_segments(t, displacement=x)
    assert [s.kind for s in h.segments] == ["initial"] + ["hold", "step_up"] * 5
    assert [s.t_start for s in h.segments[1:]] == pytest.approx(breaks, abs=1e-9)
    assert h.hold_velocity == pytest.approx(1e-8)


#: slide-hold-slide at 1 um/s with holds of 10, 30 and 100 s (the drive of the
#: `calib simulate` example in the docs), its change times and velocities
SHS_BREAKS = [40.0, 50.0, 90.0, 120.0, 160.0, 260.0]
SHS_VELOCITIES = [1e-6, 0.0, 1e-6, 0.0, 1e-6, 0.0, 1e-6]


def shs_displacement(t):
    """Closed-form load-point displacement (m) of the SHS drive at times ``t``."""
    edges = np.concatenate([[0.0], SHS_BREAKS])
    starts = np.concatenate([[0.0], np.cumsum(np.diff(edges) * SHS_VELOCITIES[:-1])])
    k = np.searchsorted(edges, t, side="right") - 1
    return starts[k] + np.asarray(SHS_VELOCITIES)[k] * (t - edges[k])


@pytest.mark.parametrize("written", [False, True])
def test_exact_slide_hold_slide_record_is_exact(written):
    # noise-free: no short excursion is found, every segment starts and ends on the
    # drive's line, and the holds last 10, 30 and 100 s (not 9.9, 29.9, 99.9)
    t = np.arange(3201) / 10.0
    x = piecewise(t, SHS_BREAKS, SHS_VELOCITIES)
    if written:  # as a file holds it: um to 12 significant digits
        x = np.array([float(f"{v:.12g}") for v in x * 1e6]) * 1e-6
    h = detect_segments(t, displacement=x)
    assert [s.kind for s in h.segments] == ["initial"] + ["hold", "step_up"] * 3
    assert not any("left out" in note for note in h.notes), h.notes
    assert [s.t_start for s in h.segments[1:]] == pytest.approx(SHS_BREAKS, abs=1e-9)
    for s in h.segments:
        assert s.displacement_start == pytest.approx(shs_displacement(s.t_start), rel=1e-9)
        assert s.displacement_end == pytest.approx(shs_displacement(s.t_end), rel=1e-9)
    assert h.hold_times == pytest.approx([10.0, 30.0, 100.0], abs=1e-9)
    assert [s.time_at_velocity for s in h.segments] == pytest.approx(
        [40.0, 10.0, 40.0, 30.0, 40.0, 100.0, 60.1], abs=1e-9
    )
    assert [s.duration for s in h.holds] == pytest.approx([9.9, 29.9, 99.9], abs=1e-9)


def test_a_glitch_left_out_at_the_end_of_a_slide_keeps_its_end(rng):
    # a sensor excursion in the last 0.1 s of a slide is left out and joined to the
    # slide; the slide's fitted end is on its line at t_end, not at the last sample
    # before the excursion
    t = np.arange(0, 100, 0.01)
    x = piecewise(t, [50.0], [3e-6, 0.0]) + rng.normal(0, 1.5e-7, t.size)
    glitch = (t >= 49.9) & (t < 50.0)
    x[glitch] += np.linspace(0.5e-6, 3e-6, glitch.sum())
    h = detect_segments(t, displacement=x)
    assert [s.kind for s in h.segments] == ["initial", "hold"]
    assert any("left out" in note for note in h.notes)
    slide = h.segments[0]
    assert slide.displacement_start == pytest.approx(0.0, abs=0.03e-6)
    assert slide.displacement_end == pytest.approx(3e-6 * slide.t_end, abs=0.03e-6)


def test_a_ramp_between_two_velocities_is_a_transition(rng):
    # the machine takes 3 s to go from 1 to 10 um/s
    t = np.arange(0, 300, 0.1)
    x = np.where(t < 100, 1e-6 * t, 0.0)
    ramp = (t >= 100) & (t < 103)
    x[ramp] = 1e-4 + 1e-6 * (t[ramp] - 100) + 1.5e-6 * (t[ramp] - 100) ** 2
    after = t >= 103
    x[after] = 1e-4 + 3e-6 + 13.5e-6 + 1e-5 * (t[after] - 103)
    h = detect_segments(t, displacement=x + rng.normal(0, 1e-7, t.size))
    steps = h.steps
    assert len(steps) == 1 and steps[0].velocity == pytest.approx(1e-5, rel=1e-3)
    assert steps[0].velocity_before == pytest.approx(1e-6, rel=1e-3)
    assert 99.5 < steps[0].t_change < 101 and 101 < steps[0].t_start < 104
    assert "transition" in [s.kind for s in h.segments]


def test_sensor_jumps_are_left_out(rng):
    t = np.arange(0, 100, 0.01)
    x = piecewise(t, [50.0], [3e-6, 1e-5]) + rng.normal(0, 1.5e-7, t.size)
    jump = (t >= 70.0) & (t < 70.04)
    x[jump] += np.linspace(0.3e-6, 1.5e-6, jump.sum())
    x[t >= 70.04] += 1.5e-6  # a lasting jump of 1.5 um
    h = detect_segments(t, displacement=x)
    assert [s.kind for s in h.segments] == ["initial", "step_up"]
    assert h.segments[1].velocity == pytest.approx(1e-5, rel=5e-4)
    assert any("left out" in note for note in h.notes)


def test_velocity_errors_cover_the_truth(rng):
    # 95 % intervals over replicas, white and AR(1) noise
    for rho in (0.0, 0.8):
        inside = []
        for _ in range(60):
            t = np.linspace(0, 300, 3000)
            x = piecewise(t, [150.0], [1e-6, 3e-6]) + ar1(rng, t.size, 2e-7, rho)
            h = detect_segments(t, displacement=x)
            assert len(h.segments) == 2
            inside += [
                abs(s.velocity - v) < 1.96 * s.velocity_err
                for s, v in zip(h.segments, [1e-6, 3e-6], strict=True)
            ]
        assert 0.85 <= np.mean(inside) <= 1.0, (rho, np.mean(inside))


@pytest.mark.parametrize(
    ("name", "before", "after", "t_step"),
    [
        ("velstep3_TR2_exp013_sepiolite.txt", 0.2e-6, 2.0e-6, 21322.0),
        ("velstep4_BRAVA_expb819_basalt.txt", 3.0e-6, 10.0e-6, 11677.0),
    ],
)
def test_the_real_records_have_one_step(name, before, after, t_step):
    record = load_file(DATA / name)
    h = record_segments(record)
    (step,) = h.steps
    assert step.kind == "step_up"
    assert step.velocity_before == pytest.approx(before, rel=2e-3)
    assert step.velocity == pytest.approx(after, rel=2e-3)
    assert abs(step.t_change - t_step) < 3.0 and abs(step.t_start - t_step) < 3.0
    assert h.segments[0].kind == "initial" and h.segments[-1] is step
    assert not h.holds


def test_as_dict_is_json_ready():
    import json

    t = np.arange(0, 10, 0.1)
    h = detect_segments(t, displacement=piecewise(t, [5.0], [1e-6, 2e-6]))
    payload = json.loads(json.dumps(h.as_dict(), allow_nan=False))
    assert [s["kind"] for s in payload["segments"]] == ["initial", "step_up"]
    assert payload["segments"][0]["velocity_before"] is None
    assert payload["source"] == "displacement"
    assert [s["time_at_velocity"] for s in payload["segments"]] == pytest.approx([5.0, 5.0])
    assert payload["hold_times"] == []


def test_input_errors():
    with pytest.raises(InputError, match="one of them"):
        detect_segments([0, 1, 2])
    with pytest.raises(InputError, match="equally long"):
        detect_segments([0, 1, 2], displacement=[0, 1])
    with pytest.raises(InputError, match="increase strictly"):
        detect_segments([0, 1, 1], displacement=[0, 1, 2])
    with pytest.raises(InputError, match="finite"):
        detect_segments([0, 1, 2], velocity=[0, np.nan, 2])
    with pytest.raises(InputError, match="min_samples"):
        detect_segments([0, 1, 2], displacement=[0, 1, 2], min_samples=1)


# ----------------------------------------------------------------------------------------
# whole runs (calib.io.runs): sampling regimes and transducer resets


def test_sampling_regimes_split_where_the_interval_changes(rng):
    from calib.io.runs import sampling_regimes

    t = np.concatenate(
        [np.arange(0, 100, 1.0), 100 + np.arange(0, 50, 0.1), 150 + np.arange(0, 5, 0.001)]
    )
    regimes = sampling_regimes(t)
    assert [(a, b) for a, b, _ in regimes] == [(0, 100), (100, 600), (600, t.size)]
    assert [dt for _, _, dt in regimes] == pytest.approx([1.0, 0.1, 0.001])
    # irregular sampling (exponential gaps) is one regime: its running median stays put
    irregular = np.cumsum(rng.exponential(0.1, 5000))
    assert len(sampling_regimes(irregular)) == 1


def test_resets_and_spikes_are_removed(rng):
    from calib.io.runs import remove_resets

    t = np.arange(0, 100, 0.01)
    truth = piecewise(t, [50.0], [1e-5, 1e-4])  # a velocity step at 50 s
    sigma = 2e-7
    y = truth + rng.normal(0, sigma, t.size)
    jumps = np.zeros(t.size)
    jumps[3000:] += -2e-3  # a reset at 30 s
    jumps[7000] += 5e-5  # a one-sample spike at 70 s
    corrected, resets = remove_resets(t, y + jumps, np.full(t.size, sigma))
    assert [r.row for r in resets] == [3000, 7000, 7001]
    assert resets[0].jump == pytest.approx(-2e-3, abs=5 * sigma * np.sqrt(8 / 200))
    # the corrected record is the noisy one without the jumps (to within the errors of
    # the jump sizes), and the velocity step is no reset
    assert np.max(np.abs(corrected - y)) < 10 * sigma
    # a noise-free record has no resets
    assert remove_resets(t, truth, np.zeros(t.size))[1] == []


def test_a_segment_must_persist_over_the_noise(rng):
    """At 1 kHz with 2.5 um noise, a 2.3 um/s slide is one segment (detect_segments alone,
    with one noise level for a record whose coarse part is quiet, cuts it up)."""
    from calib.io.runs import run_history

    t = np.concatenate([np.arange(0, 200, 1.0), 200 + np.arange(0, 20, 0.001)])
    x = piecewise(t, [200.0], [10e-6, 2.3e-6])
    noise = np.where(t < 200, 0.05e-6, 2.5e-6)
    y = x + rng.standard_normal(t.size) * noise
    history = run_history(t, y)[0]
    assert [s.kind for s in history.segments] == ["initial", "step_down"]
    assert history.segments[1].velocity == pytest.approx(
        2.3e-6, abs=4 * history.segments[1].velocity_err
    )


def test_a_normal_stress_change_during_sliding_is_a_step_without_number(rng):
    from calib.io.runs import segment_run

    t = np.arange(0, 300, 0.1)
    x = piecewise(t, [100.0], [10e-6, 3e-6]) + rng.normal(0, 2e-7, t.size)
    mu = 0.6 + rng.normal(0, 1e-4, t.size)
    # 50 -> 60 MPa between 180 and 200 s, while sliding at 3 um/s
    sigma = 50e6 + 10e6 * np.clip((t - 180) / 20, 0, 1) + rng.normal(0, 0.02e6, t.size)
    run = segment_run(t, x, mu, sigma)
    kinds = [(s.number, s.kind) for s in run.steps]
    assert kinds == [(1, "velocity step down"), (None, "normal-stress change")]
    change = run.steps[1]
    assert change.t == pytest.approx(190.0, abs=0.5)
    assert change.sigma_n == pytest.approx(50e6, rel=0.01)
    assert change.sigma_n_after == pytest.approx(60e6, rel=0.01)
    assert not change.fittable and "normal stress" in change.reason
    # the step before it is fitted on a window at one normal stress
    assert run.steps[0].fittable
