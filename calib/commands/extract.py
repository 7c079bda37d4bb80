"""``calib extract``: features of a force trace, as tables that ``calib fit`` reads."""

from __future__ import annotations

import argparse

SUMMARY = "features of a force trace: segments, V_c, stop-start spikes, as tables fit reads"
DESCRIPTION = """\
Cut a force trace into segments of constant drive velocity (V = 0: a stop) and
judge each moving segment stick slip or steady against the trace's noise level
(estimated from the residual of F around a running median): stick slip if, over
the segment's second half, the force range exceeds 10 noise sigmas and the force
shows repeated drops that do not die out.

Per segment: kind, mean and peak force, spike amplitude (mean peak-to-trough drop)
and period (mean time between drops) of the stick-slip cycle.
From a stepped drive: V_c(up) = the velocity of a steady segment that follows a
stick-slip segment at a lower velocity (error: half the step); V_c(down) likewise
going down. From stops: the stiction spike after each stop (peak force after the
restart minus the mean steady force before the stop).

With --out-dir, write DIR/<trace>_vc.csv (one row per transition, at the trace's
k) and DIR/<trace>_stopstart.csv, in the formats 'calib fit' reads; their headers
carry the trace's load, beta, theta_M, theta_m, lubricant and temperature.

examples:
  calib extract data/hexadecane_trace.csv
  calib extract data/hexadecane_trace.csv --out-dir out/ --json
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("trace", metavar="TRACE", help="a force trace (CSV, kind trace)")
    parser.add_argument("--out-dir", metavar="DIR", help="write the V_c and stop-start tables here")
    parser.add_argument("--json", action="store_true", help="print the features as JSON (SI)")


#: header keys of the trace carried over to the tables
CARRIED = ("lubricant", "temperature", "load", "beta", "theta_M", "theta_m")


def _tables(features, trace, out_dir) -> list[str]:
    from pathlib import Path

    import numpy as np

    from calib.errors import InputError
    from calib.io import write_stop_start, write_vc_table

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out-dir {out_dir}: cannot create ({exc.strerror or exc})") from None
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
                header={
                    **header,
                    "method": "first steady (up) / stick-slip (down) segment of a "
                    "stepped drive; Vc_err = half the velocity step",
                },
                units={"k": "N/m", "Vc": "um/s", "Vc_err": "um/s"},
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
                f"  V_c({x.direction}) = {x.Vc * 1e6:.4g} +- {x.Vc_err * 1e6:.2g} um/s "
                f"(from {x.V_before * 1e6:.4g} to {x.V_after * 1e6:.4g} um/s at t = {x.t:g} s)"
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


def run(args: argparse.Namespace) -> int:
    import json

    from calib.errors import DataError
    from calib.features import trace_features
    from calib.io import load_file

    trace = load_file(args.trace)
    if trace.kind != "trace":
        raise DataError(
            args.trace, [f"is a {trace.kind}, not a force trace (expected t, F and V columns)"]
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
