"""``calib simulate``: an SFA-style force trace from the simulated slider block."""

from __future__ import annotations

import argparse

from calib.commands.options import add_parameter_options, law_choices, record_argument

SUMMARY = "an SFA-style force trace F(t) from the simulation, under a drive history"
DESCRIPTION = """\
Simulate the slider block (eq. 1, overdamped unless --mass is given) with friction
law I or II under a drive history and write the force trace in the trace format
that 'calib inspect' and 'calib extract' read (t in s, F in mN, V in um/s). The
header records the model, every parameter, k, the start and this command. Times
are exact decimal multiples of --dt; F is written to 12 significant digits (the
integrator's relative tolerance is 1e-9), V as given.

--drive SPEC is either comma-separated segments 'velocity:duration' with units,
e.g. "0.2 um/s:300 s,0:60 s,0.4 um/s:300 s" (a velocity 0 is a stop), or @FILE,
a CSV table with 't [unit]' and 'V [unit]' columns read as steps (V of a row holds
until the next row's t; the last row's t ends the drive).

Without --out, print a summary (duration, stick events, force range).

examples:
  calib simulate --model II --k "3.5 kN/m" --drive "0.30 um/s:600 s,0.42 um/s:600 s"
  calib simulate --model I --k 700 --drive "0.4 um/s:300 s,0:60 s,0.4 um/s:300 s" \\
      --dt "0.1 s" --out trace.csv --plot trace.png
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _record = record_argument
    parser.set_defaults(_actions=[])
    _record(
        parser,
        "--model",
        choices=law_choices("trace"),
        default="II",
        help="friction law (default II)",
    )
    _record(parser, "--k", required=True, metavar="K", help="stiffness, e.g. '3.5 kN/m'")
    _record(parser, "--drive", required=True, metavar="SPEC", help="'V:duration,...' or @table.csv")
    _record(
        parser,
        "--start",
        choices=["rest", "steady"],
        default="rest",
        help="frozen film at rest with a relaxed spring (default), or steady sliding at the "
        "first drive velocity",
    )
    _record(parser, "--dt", metavar="DT", help="sample interval (default: <= 10000 samples)")
    _record(parser, "--out", metavar="FILE.csv", help="write the trace here")
    _record(parser, "--plot", metavar="FILE.png", help="plot F(t) and V(t) to a PNG")
    add_parameter_options(parser, laws=law_choices("trace"), record=True)


def plot_trace(path, t, F, V, *, title: str) -> None:
    """Force (mN) and drive velocity (um/s) against time (s), as a PNG."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 5), layout="constrained")
    ax_f, ax_v = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    ax_f.plot(t, F * 1e3, lw=0.8, color="C0")
    ax_f.set_ylabel("spring force F [mN]")
    ax_f.set_title(title)
    ax_v.step(t, V * 1e6, where="post", lw=1.0, color="C1")
    ax_v.set_ylabel("drive V [um/s]")
    ax_v.set_xlabel("time t [s]")
    fig.savefig(path, dpi=110)


def _write_or_fail(writer, path, *args, **kwargs):
    """Call a writer; a path that cannot be written is a user error, not a traceback."""
    from calib.errors import InputError

    try:
        return writer(path, *args, **kwargs)
    except OSError as exc:
        raise InputError(f"--out {path}: cannot write ({exc.strerror or exc})") from None


def run(args: argparse.Namespace) -> int:
    import sys

    import numpy as np

    from calib import synth
    from calib.commands.options import command_line, parameters_from_args, parse_stiffnesses
    from calib.io import write_trace
    from calib.laws import get_law
    from calib.units import parse_quantity

    params = parameters_from_args(args, get_law(args.model))
    k = parse_stiffnesses([args.k])[0]
    drive = synth.parse_drive(args.drive)
    dt = None if args.dt is None else parse_quantity(args.dt, "time", name="--dt")
    result = synth.synth_trace(args.model, params, k, drive, dt=dt, start=args.start, seed=0)
    for note in result.warnings:
        print(f"calib simulate: warning: {note}", file=sys.stderr)
    F = result.F_true
    print(
        f"model {result.model} at k = {k:.5g} N/m, start {args.start}: "
        f"{drive.total_time:g} s in {len(drive.durations)} drive segment(s), "
        f"{result.t.size} samples every {result.t[1] - result.t[0]:g} s"
    )
    print(
        f"{result.n_sticks} stick events; F from {np.min(F) * 1e3:.5g} to "
        f"{np.max(F) * 1e3:.5g} mN (mean {np.mean(F) * 1e3:.5g} mN)"
    )
    if args.out:
        header = {"source": "synthetic (calib simulate)"}
        header.update(synth.parameter_header(result.model, params))
        header["start"] = args.start
        header["drive"] = synth.describe_drive(drive)
        header["dt"] = f"{result.t[1] - result.t[0]:.6g} s"
        header["noise"] = "none"
        header["command"] = command_line(["calib", "simulate"], args)
        _write_or_fail(
            write_trace,
            args.out,
            result.t,
            F,
            result.V,
            k=k,
            header=header,
            units={"t": "s", "F": "mN", "V": "um/s", "k": "N/m"},
            comments=["SYNTHETIC DATA (not measured): simulated by calib from the model below"],
            # the integrator's relative tolerance is 1e-9: digits beyond 12 are its noise
            digits={"F": 12},
        )
        print(f"wrote {args.out}")
    if args.plot:
        try:
            plot_trace(
                args.plot,
                result.t,
                F,
                result.V,
                title=f"model {result.model}, k = {k:.4g} N/m (simulated)",
            )
        except (OSError, ValueError) as exc:
            from calib.errors import InputError

            raise InputError(f"--plot {args.plot}: cannot write the plot ({exc})") from None
        print(f"wrote {args.plot}")
    return 0
