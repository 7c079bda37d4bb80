"""A whole lab run (loading, sampling changes, transducer resets, 1 kHz noise, velocity
steps at two normal stresses, holds, a normal-stress change during a hold, an
unload-reload cycle, unloading) from an independent generator (whole_run.py): the
segments, resets, parts, steps and fit windows against the generator's truth, calib
extract's JSON and text, the --window override, the steps calib fit would fit, and the
hold with a normal-stress change left out of healing."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from whole_run import DC, DISP_NOISE, MU_NOISE, RESET, protocol, whole_run, write_run

from calib.analysis.healing import measure_holds
from calib.cli import main
from calib.io import load_file
from calib.io.runs import STEADY_BLOCKS, fit_plan, segment_run
from calib.observables.friction_record import record_windows


@pytest.fixture(scope="module")
def run():
    return whole_run(seed=3)


@pytest.fixture(scope="module")
def truth():
    return whole_run(seed=3, noise=False)


@pytest.fixture(scope="module")
def seg(run):
    return segment_run(run.t, run.disp, run.mu, run.sigma_n)


def _truth_segments(run):
    """(start time, velocity, sampling interval before and after) of each stretch of
    constant velocity: consecutive phases of one velocity are one."""
    out = []
    for ph, start in zip(run.phases, run.starts, strict=True):
        if out and out[-1][1] == ph.v:
            continue
        out.append([start, ph.v, ph.dt])
    return out


def test_sampling_regimes_and_resets(run, seg):
    phases = protocol()
    expected = [(run.starts[0], phases[0].dt)]
    for ph, start in zip(phases[1:], run.starts[1:], strict=True):
        if ph.dt != expected[-1][1]:
            expected.append((start, ph.dt))
    assert [r.dt for r in seg.regimes] == pytest.approx([dt for _, dt in expected], rel=1e-6)
    assert [run.t[r.i_start] for r in seg.regimes] == pytest.approx([t for t, _ in expected])
    # each regime's noise is the generator's, within 4 standard errors of a median
    # absolute deviation of n residuals (about 1.5 / sqrt(n) relative: 1.17 for
    # independent ones, more as neighbouring residuals share samples)
    for r in seg.regimes:
        n = r.i_end - r.i_start
        assert r.noise == pytest.approx(DISP_NOISE[round(r.dt, 3)], rel=4 * 1.5 / math.sqrt(n))
    assert [r.t for r in seg.resets] == pytest.approx(run.reset_times)
    for r in seg.resets:
        regime = next(g for g in seg.regimes if g.i_start <= r.row < g.i_end)
        # two intercepts over up to 200 rows a side: about sigma sqrt(8 / 200)
        assert abs(r.jump - RESET) < 5 * regime.noise * math.sqrt(8 / 200)


def test_velocity_segments_against_the_truth(run, seg):
    expected = _truth_segments(run)
    segs = seg.history.segments
    assert len(segs) == len(expected), [(s.t_start, s.velocity) for s in segs]
    previous = math.nan
    for s, (start, v, dt) in zip(segs, expected, strict=True):
        # the corner is located to within 3 samples, or to the time over which the two
        # lines part by one noise sigma (sigma / |v - v_before|), whichever is longer
        sigma = DISP_NOISE[dt]
        parting = sigma / abs(v - previous) if math.isfinite(previous) else 0.0
        assert abs(s.t_start - start) <= max(3 * dt, parting) + 1e-9, (s, start)
        previous = v
        assert abs(s.velocity - v) < 4 * s.velocity_err, (s, v)
        assert s.velocity_err < 0.02 * max(abs(v), 1e-6)
        assert (s.kind == "hold") == (v == 0)
    # the 2.3 um/s slide sampled at 1 kHz (noise 2.5 um per sample) is one segment, and
    # the step down from 230 um/s after it is found
    slow = [s for s in segs if s.n_samples > 30_000]
    assert len(slow) == 1 and slow[0].velocity == pytest.approx(2.3e-6, rel=0.01)
    down = [s for s in segs if s.kind == "step_down" and s.velocity_before > 200e-6]
    assert len(down) == 2


def test_contact_loading_unloading_and_cycles(run, seg):
    parts = {p.kind: [] for p in seg.parts}
    for p in seg.parts:
        parts[p.kind].append(p)
    # not in contact: exactly the rows with normal stress <= 0
    out = np.zeros(run.t.size, bool)
    for p in parts["not in contact"]:
        out[p.i_start : p.i_end] = True
    assert np.array_equal(out, run.sigma_n <= 0)
    # loading: to where the normal stress is within 5 % of 75 MPa (ramp 0 -> 75 MPa over
    # 60 s from t = 20 s); unloading from where it leaves 100 MPa by 5 % (ramp over 50 s)
    (loading,) = parts["loading"]
    assert loading.i_start == 0
    assert run.t[loading.i_end] == pytest.approx(20 + 0.95 * 60, abs=2.0)
    (unloading,) = parts["unloading"]
    unload_start = run.starts[[p.kind for p in run.phases].index("normal unloading")]
    assert run.t[unloading.i_start] == pytest.approx(unload_start + 0.05 * 50, abs=2.0)
    assert unloading.i_end == run.t.size
    (cycle,) = parts["unload-reload cycle"]
    kinds = [p.kind for p in run.phases]
    assert cycle.t_start == pytest.approx(run.starts[kinds.index("unload")], abs=0.03)
    assert run.t[cycle.i_end - 1] == pytest.approx(run.starts[kinds.index("reload") + 1], abs=0.3)


def test_steps_numbers_kinds_and_what_can_be_fitted(run, seg):
    steps = seg.steps
    assert [s.number for s in steps] == list(range(1, len(steps) + 1))
    kinds = [s.kind for s in steps]
    assert kinds == [
        "velocity step down",  # 10 -> 2.3 at 75 MPa
        "velocity step up",
        "velocity step up",
        "velocity step down",  # 230 -> 23
        "hold",
        "hold with normal-stress change",
        "velocity step down",  # 10 -> 2.3 at 100 MPa
        "velocity step up",
        "velocity step up",
        "velocity step down",
        "unload",
        "reload",
        "hold",  # the last hold, then unloading
    ]
    fittable = [s.fittable for s in steps]
    assert fittable == [True] * 5 + [False] + [True] * 4 + [False] * 3
    for s in steps:
        assert bool(s.reason) != s.fittable
    ns = steps[5]
    assert "normal-stress change" in ns.reason
    assert ns.sigma_n == pytest.approx(75e6, rel=0.01)
    assert ns.sigma_n_after == pytest.approx(100e6, rel=0.01)
    assert ns.hold_time == pytest.approx(157.0, abs=1.0)
    assert "no slide after" in steps[12].reason
    # velocities and normal stress against the protocol
    expected = [(10, 2.3), (2.3, 23), (23, 230), (230, 23), (23, 0), (10, 0), (10, 2.3)]
    expected += [(2.3, 23), (23, 230), (230, 23), (23, -10), (-10, 10), (10, 0)]
    for s, (v0, v1) in zip(steps, expected, strict=True):
        assert s.v_before == pytest.approx(v0 * 1e-6, rel=0.02)
        assert s.v_after == pytest.approx(v1 * 1e-6, rel=0.02, abs=1e-12)
    sigma = [75e6] * 6 + [100e6] * 7
    assert [s.sigma_n for s in steps] == pytest.approx(sigma, rel=0.01)


def test_steady_state_windows_against_the_truth(run, truth, seg):
    """The part of each window before its change is steady in the noise-free truth (in
    blocks of a twentieth of the slide, as the rule has them, within its 3 block-noise
    sigmas of the value just before the change, plus 4 standard errors of the level the rule
    estimates: a median of 5 block medians, 0.56 block sigma); it has no more slip than
    the part after it; the part after it ends in the new steady state."""
    t, mu = truth.t, truth.mu
    for s in seg.steps:
        if not s.fittable:
            continue
        first, change, end = s.window
        slide = seg.history.segments[
            max(i for i, g in enumerate(seg.history.segments[: s.segment]) if g.kind != "hold")
        ]
        dt = float(np.median(np.diff(t[first:change])))
        block = max(slide.n_samples // STEADY_BLOCKS, 1)
        sigma_block = 1.2533 * MU_NOISE[round(dt, 3)] / math.sqrt(block)
        # the change is located to within 3 samples (test above): those are left out
        stop = change - 3
        level = mu[stop - 1]
        for a in range(first, stop, block):
            deviation = abs(float(np.median(mu[a : min(a + block, stop)])) - level)
            assert deviation < (3 + 4 * 0.56) * sigma_block, (s, a)
        assert s.slip_before <= s.slip_after + abs(s.v_before) * dt + 1e-12
        # the transient decays as exp(-slip / DC) in the generator: the window after the
        # change covers several DC and ends steady
        assert s.slip_after > 3 * DC
        dt_after = float(np.median(np.diff(t[change:end])))
        tail = mu[end - max(int(0.1 * (end - change)), 2) : end]
        assert np.ptp(tail) < 3 * MU_NOISE[round(dt_after, 3)], s


def test_window_override(run, seg):
    by_slip = segment_run(run.t, run.disp, run.mu, run.sigma_n, window=(50e-6, 100e-6))
    by_rows = segment_run(run.t, run.disp, run.mu, run.sigma_n, window=(200, 500))
    for a, b, c in zip(seg.steps, by_slip.steps, by_rows.steps, strict=True):
        assert a.number == b.number == c.number
        if not a.fittable:
            continue
        assert b.window_rule == c.window_rule == "user"
        first, change, end = b.window
        before = seg.history.segments[a.segment - 1]
        dt0 = float(np.median(np.diff(run.t[first:change])))
        dt1 = float(np.median(np.diff(run.t[change:end])))
        # to within one sample of each side (two for rounding), unless the slide is shorter
        slide_before = before.velocity * (before.t_end - before.t_start)
        assert b.slip_before == pytest.approx(min(50e-6, slide_before), abs=2 * b.v_before * dt0)
        if a.kind != "hold":
            after = seg.history.segments[a.segment]
            slide = after.velocity * (after.t_end - after.t_start)
            assert b.slip_after == pytest.approx(min(100e-6, slide), abs=2 * b.v_after * dt1)
        first, change, end = c.window
        assert change - first == 200 and end - change == 500


def test_hold_with_a_normal_stress_change_is_not_healing(run, seg):
    history = seg.history
    plain = measure_holds(run.t, run.mu, history)
    guarded = measure_holds(run.t, run.mu, history, normal_stress=run.sigma_n)
    ns_start = run.starts[[p.sigma for p in run.phases].index((75e6, 100e6))]
    starts = [h.t_start for h in plain.holds]
    assert any(abs(t - ns_start) < 1.5 for t in starts)
    # what calib reported: the friction drops as 75/100 during the hold, read as a
    # relaxation of about 0.15
    ns = next(h for h in plain.holds if abs(h.t_start - ns_start) < 1.5)
    assert ns.relaxation > 0.1
    assert all(abs(h.t_start - ns_start) >= 1.5 for h in guarded.holds)
    assert len(guarded.holds) == len(plain.holds) - 1
    # with it, two holds gave a healing rate; the one hold left gives none
    assert math.isfinite(plain.beta_heal) and not math.isfinite(guarded.beta_heal)
    assert any("normal stress changed" in note and "healing" in note for note in guarded.notes)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory, run):
    # today's readers refuse rows with normal stress <= 0: the file starts and ends in
    # contact (segment_run itself is given those rows above)
    keep = run.sigma_n > 0
    first, last = int(np.argmax(keep)), run.t.size - int(np.argmax(keep[::-1]))
    path = tmp_path_factory.mktemp("run") / "run.txt"
    write_run(path, run, slice(first, last))
    return path


def test_extract_json_and_text(run_file, capsys):
    assert main(["extract", str(run_file), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["segments"] and obj["steps"]
    for s in obj["steps"]:
        assert {"number", "kind", "t", "v_before", "v_after", "sigma_n", "window"} <= set(s)
        w = s["window"]
        assert w["first_row"] <= w["change_row"] < w["end_row"]
        assert w["rows"] == w["end_row"] - w["first_row"]
        assert s["window_rows"] == [w["first_row"], w["end_row"]]
    ns = [s for s in obj["steps"] if s["kind"] == "hold with normal-stress change"]
    assert len(ns) == 1 and ns[0]["fittable"] is False
    assert main(["extract", str(run_file), "--json", "--window", "50um,100um"]) == 0
    user = json.loads(capsys.readouterr().out)
    fitted = [s for s in user["steps"] if s["fittable"]]
    assert fitted and all(s["window"]["rule"] == "user" for s in fitted)
    assert [s["number"] for s in user["steps"]] == [s["number"] for s in obj["steps"]]
    assert main(["extract", str(run_file)]) == 0
    out = capsys.readouterr().out
    assert "steps ('calib fit --steps N')" in out
    assert "not fitted: a normal-stress change during the hold" in out
    assert "transducer reset at t = 406 s" in out


def test_extract_window_errors(run_file, capsys):
    assert main(["extract", str(run_file), "--window", "50um"]) == 2
    assert "--window" in capsys.readouterr().err
    assert main(["extract", str(run_file), "--window", "200,50um"]) == 2
    assert "both as rows" in capsys.readouterr().err


def test_calib_fit_windows_are_the_extracted_ones(run_file, capsys):
    """The windows calib fit builds (fit_plan + record_windows) are the rows extract shows,
    for the numbers extract gives, and 'all' leaves out the steps that cannot be fitted."""
    assert main(["extract", str(run_file), "--json"]) == 0
    steps = {s["number"]: s for s in json.loads(capsys.readouterr().out)["steps"]}
    record = load_file(run_file)
    plan = fit_plan(record)
    assert plan.steps("all") == tuple(n for n, s in steps.items() if s["fittable"])
    assert {n for n, _ in plan.skipped} == {n for n, s in steps.items() if not s["fittable"]}
    windows = record_windows(
        record,
        steps=plan.steps("all"),
        history=plan.history,
        rows=plan.rows,
        displacement=plan.displacement,
    )
    # a window over a transducer reset has the load point without the jump (its trend
    # term is in load-point displacement)
    over = [w for w in windows if np.ptp(w.t) > 0 and w.t_offset < 700.2 < w.t_offset + w.t[-1]]
    assert over
    for w in over:
        assert np.max(np.abs(np.diff(w.load_point))) < abs(RESET) / 100
    for w, n in zip(windows, plan.steps("all"), strict=True):
        s = steps[n]
        assert w.window.startswith(f"step {n} ")
        assert w.t_offset == pytest.approx(record.t[s["window"]["first_row"]])
        assert w.t.size == s["window"]["rows"]
        assert w.first_row == s["window"]["first_row"]
        assert f"rows {w.first_row}-{s['window']['end_row'] - 1}" in w.description
        assert w.kind == ("hold" if s["kind"] == "hold" else w.kind)
        if s["kind"] != "hold":
            assert w.v_after == pytest.approx(s["v_after"])


@pytest.mark.parametrize("seed", [0, 1])
def test_no_spurious_steps_in_correlated_heavy_tailed_1khz_noise(seed):
    """The 1 kHz displacement noise as a lab transducer has it: AR(1) (rho 0.8) with
    heavy tails (Student t, 3 degrees of freedom), sigma 3 um: every step is found and no
    other, each segment's velocity within 10 % of the truth."""
    truth = whole_run(seed=seed, noise=False)
    rng = np.random.default_rng(100 + seed)
    n = truth.t.size
    fast = np.isclose(np.diff(truth.t, prepend=truth.t[0] - 1.0), 1e-3)
    z = rng.standard_t(3, n) / math.sqrt(3.0)
    e = np.empty(n)
    e[0] = z[0]
    for i in range(1, n):
        e[i] = 0.8 * e[i - 1] + math.sqrt(1 - 0.64) * z[i]
    disp = truth.disp + np.where(fast, 3e-6 * e, 0.2e-6 * rng.standard_normal(n))
    seg = segment_run(truth.t, disp, truth.mu, truth.sigma_n)
    expected = _truth_segments(truth)
    found = seg.history.segments
    assert len(found) == len(expected), [(s.t_start, s.velocity) for s in found]
    for s, (_, v, _) in zip(found, expected, strict=True):
        assert (s.kind == "hold") == (v == 0)
        assert s.velocity == pytest.approx(v, rel=0.1, abs=1e-8)


def test_calib_fit_leaves_the_hold_with_a_normal_stress_change_out_of_healing(tmp_path):
    """calib fit of a whole run (with --window): the 157 s hold during which the normal
    stress went from 75 to 100 MPa is not among the holds of summary.json, and a warning
    says why; with one healing hold left there is no healing rate (before, the two holds
    gave one)."""
    short = whole_run(seed=5, slow_rows=3000)
    keep = short.sigma_n > 0
    first, last = int(np.argmax(keep)), short.t.size - int(np.argmax(keep[::-1]))
    path = tmp_path / "run.txt"
    write_run(path, short, slice(first, last))
    argv = ["fit", str(path), "--model", "slip", "--steps", "1", "--fix", "k=0.004/um",
            "--window", "20um,40um", "--no-posterior", "--out", str(tmp_path / "out"),
            "--quiet"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["settings"]["window"] == pytest.approx([20e-6, 40e-6])
    ns_start = short.starts[[p.sigma for p in short.phases].index((75e6, 100e6))]
    starts = [h["t_start"] for h in summary["holds"]]
    assert starts and all(abs(t - ns_start) > 1.5 for t in starts)
    assert summary["healing"] == []
    assert any(
        "normal stress changed during it (75 -> 100 MPa)" in w and "not a healing" in w
        for w in summary["warnings"]
    )


def test_a_record_with_a_velocity_column_only_has_steps_too(tmp_path, capsys):
    """Without a displacement column the steps come from the segments of the velocity
    (as calib fit numbers them), on the displacement integrated from it."""
    rng = np.random.default_rng(7)
    t = np.arange(0, 300, 0.1)
    v = np.where(t < 100, 1.0, np.where(t < 200, 10.0, 1.0))  # um/s
    mu = 0.6 + rng.normal(0, 1e-4, t.size)
    path = tmp_path / "velocity.txt"
    data = np.column_stack([t, v + rng.normal(0, 0.01, t.size), mu])
    header = "Time (s)\tVelocity (um/s)\tFriction"
    np.savetxt(path, data, fmt="%.8g", delimiter="\t", header=header, comments="")
    assert main(["extract", str(path), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["source"] == "velocity"
    steps = obj["steps"]
    assert [(s["number"], s["kind"]) for s in steps] == [
        (1, "velocity step up"),
        (2, "velocity step down"),
    ]
    assert [s["t"] for s in steps] == pytest.approx([100, 200], abs=0.3)
    assert steps[0]["v_after"] == pytest.approx(10e-6, rel=0.01)
    record = load_file(path)
    plan = fit_plan(record)
    assert plan.fittable == (1, 2) and plan.skipped == ()
    assert plan.rows == {s["number"]: tuple(s["window_rows"]) for s in steps}
