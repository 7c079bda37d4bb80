"""``calib extract``: features of a force trace (tables that ``calib fit`` reads), or the
velocity steps and holds of a friction record."""

from __future__ import annotations

import argparse

SUMMARY = (
    "segments of a force trace (V_c, stop-start spikes, as tables fit reads) or of a "
    "friction record (velocity steps, holds)"
)
DESCRIPTION = """\
FRICTION RECORDS (velocity steps, slide-hold-slide, whole lab runs): find the segments
of constant load-point velocity from the load-point displacement (piecewise linear; or
from a velocity column, piecewise constant) and list each one: index, kind (initial,
step_up, step_down, hold, or transition: the machine's short ramp between two
velocities), velocity with its standard error, start and end time, start and end
load-point displacement. See calib.io.runs and calib.io.segments for the rules:
- sampling regimes (the interval changing by more than a factor 2.5) are segmented
  each with its own displacement noise;
- transducer resets (an increment outside the range of the neighbouring velocities
  by more than 10 sqrt(2) noise sigmas) are removed;
- a segment must persist over a displacement well above the noise: |v - v_neighbour|
  times its duration at least 10 long-run noise sigmas, else it joins the neighbour;
- rows with normal stress <= 0 are not in contact; the loading and unloading ends run
  to (from) where the normal stress is within 5 % of the first (last) slide's;
- a segment whose normal stress changes by more than 5 % holds a normal-stress change;
- an unload-reload cycle is a segment moving the load point back and the slide after.
Then the steps, numbered as 'calib fit --steps' takes them: each velocity step and hold
(kind "velocity step up/down", "hold", "hold with normal-stress change", "unload",
"reload") and each normal-stress change during sliding (no number). Each says whether
it can be fitted: not when its window leaves contact or reaches the loading or
unloading end, holds a normal-stress change (a hold with one is not a healing
measurement either: calib fit leaves it out of the holds and the healing rate), moves
the load point back, or has no forward slide before or after it; 'calib fit --steps
all' fits the others. Each has its normal stress and its fit window (rows: 0-based
sample indices, the end exclusive; in --json 'window' and 'window_rows'): by
default from the steady state of the slide before it (friction medians over 20 equal
stretches of displacement within 3 block-noise sigmas of the line, level and trend,
through the slide's second half), never more slip before the change than after it,
to where the slide after it has been steady for as much slip as its transient took
(and at least a quarter of the slide). --window BEFORE,AFTER sets it instead (here
and in calib fit): a length each (e.g. '50um,200um': load-point slip before and after
the change; for a hold, after counts from the reload) or a row count each
('2000,5000': rows before and after the change), each within its slide.

FORCE TRACES: cut a force trace into segments of constant drive velocity (V = 0: a stop) and
judge each moving segment stick slip or steady against the trace's noise level
(estimated from the residual of F around a running median): stick slip if, over
the segment's second half, the force range exceeds 10 noise sigmas and the force
shows repeated drops that do not die out.

Per segment: kind, mean and peak force, spike amplitude (mean peak-to-trough drop)
and period (mean time between drops) of the stick-slip cycle.
From a stepped drive, a transition is interval-censored: V_c(up) lies in the
bracket (V_lo, V_hi] between a stick-slip segment at V_lo and the steady segment
after it at V_hi (V_c(down) likewise going down). Printed and written: both ends
of the bracket, and as point estimate its midpoint with the error of a uniform
distribution over it, (V_hi - V_lo)/sqrt(12). From stops: the stiction spike
after each stop (peak force after the restart minus the mean steady force before
the stop).

With --out-dir, write DIR/<trace>_vc.csv (one row per transition, at the trace's
k, with Vc, Vc_err, Vc_lo and Vc_hi) and DIR/<trace>_stopstart.csv, in the
formats 'calib fit' reads; their headers carry the trace's load, beta, theta_M,
theta_m, lubricant and temperature.

examples:
  calib extract data/hexadecane_trace.csv
  calib extract data/hexadecane_trace.csv --out-dir out/ --json
  calib extract record.txt --json
  calib extract run.txt --window 50um,200um
  calib extract run.txt --columns 't=Time,disp=LVDT[mm],mu=Friction'
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from calib.commands.options import add_columns_option, add_reduce_option

    parser.add_argument(
        "trace", metavar="FILE", help="a force trace (kind trace) or a friction record"
    )
    parser.add_argument(
        "--out-dir", metavar="DIR", help="write the V_c and stop-start tables here (traces)"
    )
    parser.add_argument("--json", action="store_true", help="print the features as JSON (SI)")
    parser.add_argument(
        "--window",
        metavar="BEFORE,AFTER",
        help="fit window of every step of a friction record: load-point slip before and "
        "after the change ('50um,200um') or rows ('2000,5000'); default: the steady-state "
        "rule (see above)",
    )
    add_columns_option(parser)
    add_reduce_option(parser)


def parse_window(text: str | None):
    """``--window BEFORE,AFTER``: (rows, rows) as ints or (slip, slip) in m; None for
    None."""
    from calib.errors import InputError
    from calib.units import parse_quantity

    if text is None:
        return None
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2 or not all(parts):
        raise InputError(f"--window: expected BEFORE,AFTER (e.g. '50um,200um'), got {text!r}")
    if all(p.isdigit() for p in parts):
        rows = (int(parts[0]), int(parts[1]))
        if min(rows) < 1:
            raise InputError(f"--window: row counts must be >= 1, got {text!r}")
        return rows
    if any(p.isdigit() for p in parts):
        raise InputError(
            f"--window: give both as rows ('2000,5000') or both as lengths ('50um,200um'), "
            f"got {text!r}"
        )
    slips = tuple(parse_quantity(p, "length", name="--window") for p in parts)
    if min(slips) <= 0:
        raise InputError(f"--window: the slips must be > 0, got {text!r}")
    return slips


#: header keys of the trace carried over to the tables
CARRIED = ("lubricant", "temperature", "load", "beta", "theta_M", "theta_m")


def _tables(features, trace, out_dir) -> list[str]:
    from pathlib import Path

    import numpy as np

    from calib.atomic import make_output_dir
    from calib.errors import InputError
    from calib.io import write_stop_start, write_vc_table

    out = make_output_dir(out_dir, "--out-dir")
    header = {key: trace.header[key].raw for key in CARRIED if key in trace.header}
    header["source"] = f"extracted by calib extract from {Path(trace.path).name}"
    header["trace_sha256"] = trace.sha256
    if "source" in trace.header:
        header["trace_source"] = trace.header["source"].raw
    comments = [f"features of the trace {trace.path}"]
    if "synthetic" in str(trace.header_value("source", "")).lower():
        comments.append("SYNTHETIC DATA (not measured): derived from a synthetic trace")
    stem = Path(trace.path).stem
    written = []
    try:
        if features.transitions:
            tr = features.transitions
            path = out / f"{stem}_vc.csv"
            write_vc_table(
                path,
                np.full(len(tr), features.k),
                [x.Vc for x in tr],
                [x.Vc_err for x in tr],
                [x.direction for x in tr],
                Vc_lo=[x.Vc_lo for x in tr],
                Vc_hi=[x.Vc_hi for x in tr],
                header={
                    **header,
                    "method": "interval-censored transition of a stepped drive: V_c in "
                    "(Vc_lo, Vc_hi], the stick-slip and the steady drive velocities; Vc = "
                    "the midpoint, Vc_err = (Vc_hi - Vc_lo)/sqrt(12) (uniform)",
                },
                units={
                    "k": "N/m",
                    "Vc": "um/s",
                    "Vc_err": "um/s",
                    "Vc_lo": "um/s",
                    "Vc_hi": "um/s",
                },
                comments=comments,
            )
            written.append(str(path))
        if features.stop_spikes:
            sp = features.stop_spikes
            path = out / f"{stem}_stopstart.csv"
            vs = {x.V for x in sp}
            noise = features.noise
            write_stop_start(
                path,
                [x.stop_time for x in sp],
                [x.spike for x in sp],
                [noise] * len(sp) if noise > 0 else None,
                k=features.k,
                V=vs.pop() if len(vs) == 1 else [x.V for x in sp],
                header={
                    **header,
                    "method": "peak force after restart - mean steady force before the stop"
                    + ("; spike_err = trace noise sigma" if noise > 0 else ""),
                },
                units={"stop_time": "s", "spike": "mN", "spike_err": "mN", "V": "um/s"},
                comments=comments,
            )
            written.append(str(path))
    except OSError as exc:
        raise InputError(f"--out-dir {out_dir}: cannot write ({exc.strerror or exc})") from None
    return written


def _summary(features, path: str) -> str:
    import math

    def num(x, scale, fmt="{:.4g}"):
        return "-" if not math.isfinite(x) else fmt.format(x * scale)

    lines = [
        f"{path}: k = {features.k:.5g} N/m, {len(features.segments)} segments; "
        f"noise sigma {features.noise * 1e3:.3g} mN, stick-slip threshold "
        f"{features.threshold * 1e3:.3g} mN",
        f"{'#':>3} {'t [s]':>9} {'dur [s]':>8} {'V [um/s]':>9} {'kind':>10} {'mean [mN]':>10} "
        f"{'peak [mN]':>10} {'drop [mN]':>10} {'period [s]':>10}",
    ]
    for s in features.segments:
        lines.append(
            f"{s.index:3d} {s.t_start:9.5g} {s.duration:8.4g} {s.V * 1e6:9.4g} {s.kind:>10} "
            f"{s.mean_force * 1e3:10.5g} {s.peak_force * 1e3:10.5g} "
            f"{num(s.spike_amplitude, 1e3):>10} {num(s.period, 1):>10}"
        )
    if features.transitions:
        lines.append("transitions:")
        for x in features.transitions:
            lines.append(
                f"  V_c({x.direction}) in ({x.Vc_lo * 1e6:.4g}, {x.Vc_hi * 1e6:.4g}] um/s: "
                f"{_with_error(x.Vc, x.Vc_err, 1e6)} um/s (midpoint, uniform error; "
                f"from {x.V_before * 1e6:.4g} to {x.V_after * 1e6:.4g} um/s at t = {x.t:g} s)"
            )
    else:
        lines.append("transitions: none (no stick-slip/steady change between adjacent steps)")
    if features.stop_spikes:
        lines.append("stop-start spikes:")
        for x in features.stop_spikes:
            lines.append(
                f"  stop {x.stop_time:.4g} s at V = {x.V * 1e6:.4g} um/s: spike "
                f"{x.spike * 1e3:.4g} mN above {x.steady_force * 1e3:.5g} mN"
            )
    for note in features.notes:
        lines.append(f"note: {note}")
    return "\n".join(lines)


def _with_error(value: float, error: float, scale: float) -> str:
    """``'2.00004 ± 0.00011'``: the value to the error's second significant digit."""
    from calib.presentation import format_measurement

    return format_measurement(value * scale, error * scale)


def _record_summary(history, record, path: str) -> str:
    src = record.info.column_sources.get(
        "load_point_displacement" if history.source == "displacement" else "load_point_velocity"
    )
    where = f" (column {src.position} '{src.column}')" if src and src.column else ""
    unit = "um" if history.source == "displacement" else "um/s"
    lines = [
        f"{path}: friction record, {record.n_rows} samples, t from {record.t[0]:g} to "
        f"{record.t[-1]:g} s; segments of the load-point {history.source}{where}; noise "
        f"sigma {history.noise * 1e6:.3g} {unit} (long-run factor {history.long_run_factor:.3g})",
        f"{'#':>3} {'kind':<10} {'velocity [um/s]':>24} {'t_start [s]':>12} {'t_end [s]':>12} "
        f"{'disp_start [um]':>15} {'disp_end [um]':>14}",
    ]
    for s in history.segments:
        lines.append(
            f"{s.index:3d} {s.kind:<10} {_with_error(s.velocity, s.velocity_err, 1e6):>24} "
            f"{s.t_start:12.8g} {s.t_end:12.8g} {s.displacement_start * 1e6:15.6g} "
            f"{s.displacement_end * 1e6:14.6g}"
        )

    def speed(v: float) -> str:
        """A velocity in um/s; one below the hold threshold is 0 (its fitted value is the
        rounding of a held load point)."""
        return "0" if abs(v) <= history.hold_velocity else f"{v * 1e6:.4g}"

    steps = history.steps
    if steps:
        lines.append("velocity steps:")
        kinds = {s.index: s.kind for s in history.segments}
        for s in steps:
            began = f", the change began at t = {s.t_change:g} s" if s.t_change != s.t_start else ""
            before = [k for i, k in kinds.items() if i < s.index and k != "transition"]
            start = "hold" if before and before[-1] == "hold" else speed(s.velocity_before)
            lines.append(
                f"  {start} -> {speed(s.velocity)} um/s at t = "
                f"{s.t_start:g} s (segment {s.index}{began})"
            )
    if history.holds:
        lines.append(
            "holds: "
            + ", ".join(f"{s.time_at_velocity:.4g} s at t = {s.t_start:g} s" for s in history.holds)
        )
    for note in history.notes:
        lines.append(f"note: {note}")
    return "\n".join(lines)


def _run_summary(run, record) -> str:
    """The run-level lines: regimes, resets, parts and the steps with their windows."""
    import math

    from calib.io.runs import normal_stress_changed

    t = record.t
    lines = []
    if len(run.regimes) > 1:
        lines.append(
            "sampling regimes: "
            + ", ".join(
                f"{r.dt:.3g} s from t = {t[r.i_start]:g} s (noise {r.noise * 1e6:.3g} um)"
                for r in run.regimes
            )
        )
    for r in run.resets:
        lines.append(f"transducer reset at t = {r.t:g} s (row {r.row}): {r.jump * 1e6:.6g} um")
    for p in run.parts:
        lines.append(f"{p.kind}: rows {p.i_start}-{p.i_end - 1}, t {p.t_start:g} to {p.t_end:g} s")
    if not run.steps:
        return "\n".join(lines)

    def mpa(x):
        return "-" if not math.isfinite(x) else f"{x / 1e6:.4g}"

    lines.append(
        f"steps ('calib fit --steps N'):\n{'N':>3} {'kind':<30} {'t [s]':>10} "
        f"{'V before -> after [um/s]':>25} {'sigma_n [MPa]':>14} {'fit rows':>15} "
        f"{'slip [um]':>15} window"
    )
    for s in run.steps:
        number = "-" if s.number is None else str(s.number)
        first, _, end = s.window
        slip = (
            "-"
            if not math.isfinite(s.slip_before)
            else f"{s.slip_before * 1e6:.4g}+{s.slip_after * 1e6:.4g}"
        )
        sigma = mpa(s.sigma_n)
        if math.isfinite(s.sigma_n_after) and normal_stress_changed(s.sigma_n, s.sigma_n_after):
            sigma += f"->{mpa(s.sigma_n_after)}"
        lines.append(
            f"{number:>3} {s.kind:<30} {s.t:10.6g} "
            f"{f'{s.v_before * 1e6:.4g} -> {s.v_after * 1e6:.4g}':>25} {sigma:>14} "
            f"{f'{first}-{end - 1}':>15} {slip:>15} "
            + (s.window_rule if s.fittable else f"not fitted: {s.reason}")
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import json

    from calib.commands.options import reading_options
    from calib.errors import DataError
    from calib.features import trace_features
    from calib.io import load_file
    from calib.io.runs import record_run

    if args.out_dir:  # an unusable --out-dir is refused before the trace is read
        from calib.atomic import check_output_dir

        check_output_dir(args.out_dir, "--out-dir")
    trace = load_file(args.trace, **reading_options(args))
    if trace.kind == "friction_record":
        if args.out_dir:
            raise DataError(
                args.trace, ["--out-dir writes the tables of a force trace; this is a record"]
            )
        window = parse_window(args.window)
        run = record_run(trace, window=window)
        history = run.history
        if args.json:
            payload = {"path": args.trace, "kind": trace.kind, **history.as_dict()}
            if "recipe_sha256" in trace.header:  # a record reduced by --reduce
                payload["reduced"] = {
                    k: trace.header[k].value
                    for k in ("raw_sha256", "recipe_file", "recipe_format", "recipe_sha256")
                }
            payload |= run.as_dict()
            print(json.dumps(payload, indent=1, allow_nan=False))
        else:
            print(_record_summary(history, trace, args.trace))
            print(_run_summary(run, trace))
        return 0
    if trace.kind != "trace":
        raise DataError(
            args.trace,
            [
                f"is a {trace.kind}, not a force trace (expected t, F and V columns) or a "
                "friction record"
            ],
        )
    features = trace_features(trace)
    written = _tables(features, trace, args.out_dir) if args.out_dir else []
    if args.json:
        payload = features.as_dict()
        payload["trace"] = args.trace
        payload["written"] = written
        print(json.dumps(payload, indent=1, allow_nan=False))
    else:
        print(_summary(features, args.trace))
        for path in written:
            print(f"wrote {path}")
        if not args.out_dir and (features.transitions or features.stop_spikes):
            print("(use --out-dir DIR to write the tables for 'calib fit')")
    return 0
