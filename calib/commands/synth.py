"""``calib synth``: synthetic data sets from known parameters, with noise and a seed."""

from __future__ import annotations

import argparse

from calib.commands.options import (
    add_parameter_options,
    command_line,
    law_choices,
    record_argument,
)

SUMMARY = "synthetic data sets (V_c table, stop-start table, force trace) with noise and a seed"
DESCRIPTION = """\
Make a synthetic data set from model I or II with known parameters, in the file
formats that 'calib fit' and 'calib inspect' read. KIND is one of

  vc_table     V_c(up) and/or V_c(down) at each stiffness (calib phase, fast method),
               with relative Gaussian noise on V_c and a Vc_err column:
               --noise 3% (or the plain fraction 0.03)
  stop_start   stiction spikes after stops of given durations at one k and V
               (the stop-start protocol), with additive Gaussian noise on the spike,
               not clipped (a measured spike may fall below 0): --noise "0.5 mN"
  trace        a force trace F(t) under a drive history (steps), with additive force
               noise and an optional slow linear drift: --noise "0.05 mN"

Relative noise is written with % or as a plain fraction, and only for V_c tables;
an absolute noise needs its unit (a bare number there is an error).

Noise comes from numpy.random.default_rng(--seed): the same seed gives the same
file. Without --seed a fresh seed is drawn and recorded. Every file's header says
it is synthetic and records the model, every parameter, the noise model, the seed
and the command that made it.

examples:
  calib synth vc_table --model II --k-range "300 N/m" "60 kN/m" 12 --seed 1 --out vc.csv
  calib synth stop_start --k "3.5 kN/m" --V "0.5 um/s" --stop-range "0.5 s" "200 s" 14 \\
      --noise "0.5 mN" --seed 2 --out ss.csv
  calib synth trace --k "3.5 kN/m" --drive "0.30 um/s:600 s,0.34 um/s:600 s" \\
      --dt "0.2 s" --noise "0.05 mN" --seed 3 --out trace.csv
"""

KINDS = ("vc_table", "stop_start", "trace")


_record = record_argument


def _head(parser: argparse.ArgumentParser) -> None:
    parser.set_defaults(_actions=[])
    _record(
        parser,
        "--model",
        choices=law_choices("critical_velocity"),
        default="II",
        help="friction law (default II)",
    )


def _tail(parser: argparse.ArgumentParser, *, mass: bool = False, noise_help: str) -> None:
    _record(parser, "--noise", metavar="X", help=noise_help)
    _record(parser, "--seed", type=int, metavar="N", help="seed of the noise (default: fresh)")
    _record(parser, "--lubricant", metavar="NAME", help="lubricant, for the header")
    _record(parser, "--temperature", metavar="Q", help="temperature, e.g. '17 degC'")
    _record(parser, "--out", metavar="FILE.csv", help="file to write (default: print a summary)")
    add_parameter_options(
        parser, laws=law_choices("critical_velocity"), skip=() if mass else ("mass",), record=True
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="kind", metavar="KIND", title="kinds", required=True)

    p = sub.add_parser(
        "vc_table",
        help="V_c at each stiffness",
        description="A synthetic critical-velocity table.",
    )
    _head(p)
    _record(
        p,
        "--k",
        action="append",
        metavar="K[,K...]",
        help="stiffness(es), e.g. '3.5 kN/m' or '700,3500' (N/m); may be repeated",
    )
    _record(
        p,
        "--k-range",
        nargs=3,
        metavar=("LO", "HI", "N"),
        help="N stiffnesses log-spaced from LO to HI (instead of --k)",
    )
    _record(p, "--direction", choices=["up", "down", "both"], default="up", help="sweep")
    _tail(p, noise_help="relative Gaussian noise on V_c: '3%%' or 0.03 (default 3%%)")

    p = sub.add_parser(
        "stop_start",
        help="stiction spikes vs stop time",
        description="A synthetic stop-start table.",
    )
    _head(p)
    _record(p, "--k", required=True, metavar="K", help="stiffness, e.g. '3.5 kN/m'")
    _record(p, "--V", required=True, metavar="V", help="sliding velocity, e.g. '0.5 um/s'")
    _record(
        p,
        "--stop-times",
        action="append",
        metavar="T[,T...]",
        help="stop durations, e.g. '1 s,10 s,100 s'; may be repeated",
    )
    _record(
        p,
        "--stop-range",
        nargs=3,
        metavar=("LO", "HI", "N"),
        help="N stop durations log-spaced from LO to HI (instead of --stop-times)",
    )
    _tail(
        p,
        noise_help="additive Gaussian noise on the spike, a force with its unit, e.g. "
        "'0.5 mN' (default 0)",
    )

    p = sub.add_parser(
        "trace",
        help="a force trace under a drive history",
        description="A synthetic force trace.",
    )
    _head(p)
    _record(p, "--k", required=True, metavar="K", help="stiffness, e.g. '3.5 kN/m'")
    _record(
        p,
        "--drive",
        required=True,
        metavar="SPEC",
        help="'V:duration,...' (e.g. '0.3 um/s:600 s,0:60 s,0.3 um/s:600 s') or @table.csv",
    )
    _record(p, "--dt", metavar="DT", help="sample interval (default: <= 10000 samples)")
    _record(p, "--drift", metavar="RATE", help="linear drift of the force, N/s (default 0)")
    _record(p, "--start", choices=["rest", "steady"], default="rest", help="initial state")
    _tail(
        p,
        mass=True,
        noise_help="additive Gaussian force noise with its unit, e.g. '0.05 mN' (default 0)",
    )


def _log_range(values, quantity: str, name: str) -> list[float]:
    import numpy as np

    from calib.commands.options import parse_option_quantity
    from calib.errors import InputError

    lo_text, hi_text, n_text = values
    lo = parse_option_quantity(lo_text, quantity, f"{name} LO")
    hi = parse_option_quantity(hi_text, quantity, f"{name} HI")
    try:
        n = int(n_text)
    except ValueError:
        raise InputError(f"{name}: N must be an integer, got {n_text!r}") from None
    if not (0 < lo <= hi) or n < 1 or (n > 1 and lo == hi):
        raise InputError(f"{name}: need 0 < LO < HI and N >= 1, got {lo_text!r} {hi_text!r} {n}")
    return [float(x) for x in np.geomspace(lo, hi, n)]


def _list_of(values, quantity: str, name: str) -> list[float]:
    from calib.commands.options import parse_quantity_list

    return parse_quantity_list(values, quantity, name)


def _quantity(text, quantity: str, name: str, default: float = 0.0) -> float:
    from calib.commands.options import parse_option_quantity

    return default if text is None else parse_option_quantity(text, quantity, name)


def _relative_noise(text, default: float) -> float:
    """A relative noise: '3%' or a plain fraction '0.03'; a unit is an error."""
    from calib.commands.options import is_bare_number
    from calib.errors import InputError
    from calib.units import parse_quantity

    if text is None:
        return default
    if not (is_bare_number(text) or str(text).strip().endswith("%")):
        raise InputError(
            f"--noise {text!r}: the noise of a V_c table is relative to V_c; write it as a "
            "percentage ('3%') or a plain fraction (0.03)"
        )
    return parse_quantity(str(text).replace("%", " %"), "dimensionless", name="--noise")


def _absolute_noise(text, quantity: str, example: str) -> float:
    """An absolute noise: a quantity with its unit; a bare number or a % is an error."""
    from calib.commands.options import is_bare_number
    from calib.errors import InputError
    from calib.units import parse_quantity

    if text is None:
        return 0.0
    if is_bare_number(text) and float(text) != 0:
        raise InputError(
            f"--noise {text!r}: this noise is absolute and needs its unit, e.g. "
            f"--noise '{example}' (a bare number could be read as N or as a fraction)"
        )
    if str(text).strip().endswith("%"):
        raise InputError(
            f"--noise {text!r}: this noise is absolute, not relative; give it with its "
            f"unit, e.g. --noise '{example}'"
        )
    return parse_quantity(text, quantity, name="--noise")


def _rate(text) -> float:
    """A force rate: '1e-6' (N/s), '0.01 mN/s', '1 uN/min' -> N/s."""
    from calib.errors import InputError
    from calib.units import parse_quantity

    if text is None:
        return 0.0
    number, _, unit = str(text).strip().partition(" ")
    force_unit, slash, time_unit = unit.strip().rpartition("/")
    if not unit.strip():
        return parse_quantity(number, "dimensionless", name="--drift")
    if not slash or not force_unit.strip() or not time_unit.strip():
        raise InputError(f"--drift: expected a force per time such as '0.01 mN/s', got {text!r}")
    force = parse_quantity(f"{number} {force_unit}", "force", name="--drift")
    return force / parse_quantity(f"1 {time_unit}", "time", name="--drift")


def _run_vc_table(args: argparse.Namespace, params):
    """The synthetic V_c table of ``args`` and the lines of its summary (a warning on
    stderr for each stiffness without a transition)."""
    import sys

    from calib import synth
    from calib.commands.options import parse_stiffnesses
    from calib.errors import InputError

    if (args.k is None) == (args.k_range is None):
        raise InputError("vc_table: give the stiffnesses with --k or --k-range (one of them)")
    if args.k is not None:
        ks = parse_stiffnesses(args.k)
    else:
        ks = _log_range(args.k_range, "stiffness", "--k-range")
    noise = _relative_noise(args.noise, 0.03)
    result = synth.synth_vc_table(
        args.model, params, ks, direction=args.direction, noise=noise, seed=args.seed
    )
    for k in result.skipped:
        print(
            f"calib synth: warning: k = {k:.5g} N/m is at or above k_max: steady sliding "
            "is stable at every V, no transition; skipped",
            file=sys.stderr,
        )
    lines = [
        f"{'k [N/m]':>12} {'dir':>4} {'Vc [um/s]':>11} {'model [um/s]':>13}",
        *(
            f"{k:12.5g} {d:>4} {v * 1e6:11.5g} {t * 1e6:13.5g}"
            for k, d, v, t in zip(
                result.k, result.direction, result.Vc, result.Vc_true, strict=True
            )
        ),
    ]
    return result, lines


def _run_stop_start(args: argparse.Namespace, params):
    """The synthetic stop-start table of ``args`` and the lines of its summary."""
    from calib import synth
    from calib.commands.options import parse_stiffnesses
    from calib.errors import InputError

    k = parse_stiffnesses([args.k])[0]
    V = _quantity(args.V, "velocity", "--V")
    if (args.stop_times is None) == (args.stop_range is None):
        raise InputError("stop_start: give --stop-times or --stop-range (one of them)")
    if args.stop_times is not None:
        stops = _list_of(args.stop_times, "time", "--stop-times")
    else:
        stops = _log_range(args.stop_range, "time", "--stop-range")
    noise = _absolute_noise(args.noise, "force", "0.5 mN")
    result = synth.synth_stop_start(args.model, params, k, V, stops, noise=noise, seed=args.seed)
    lines = [
        f"k = {k:.5g} N/m, V = {V * 1e6:.5g} um/s, steady force {result.steady_force * 1e3:.5g} mN",
        f"{'stop [s]':>10} {'spike [mN]':>11} {'model [mN]':>11}",
        *(
            f"{s:10.4g} {x * 1e3:11.5g} {t * 1e3:11.5g}"
            for s, x, t in zip(result.stop_time, result.spike, result.spike_true, strict=True)
        ),
    ]
    return result, lines


def _run_trace(args: argparse.Namespace, params):
    """The synthetic force trace of ``args`` and the line of its summary (its warnings on
    stderr)."""
    import sys

    import numpy as np

    from calib import synth
    from calib.commands.options import parse_stiffnesses

    k = parse_stiffnesses([args.k])[0]
    drive = synth.parse_drive(args.drive)
    dt = None if args.dt is None else _quantity(args.dt, "time", "--dt")
    result = synth.synth_trace(
        args.model,
        params,
        k,
        drive,
        dt=dt,
        noise=_absolute_noise(args.noise, "force", "0.05 mN"),
        drift=_rate(args.drift),
        start=args.start,
        seed=args.seed,
    )
    for note in result.warnings:
        print(f"calib synth: warning: {note}", file=sys.stderr)
    lines = [
        f"trace at k = {k:.5g} N/m: {result.t.size} samples over {drive.total_time:g} s, "
        f"{result.n_sticks} stick events, F from {np.min(result.F) * 1e3:.5g} to "
        f"{np.max(result.F) * 1e3:.5g} mN"
    ]
    return result, lines


def _write_result(args: argparse.Namespace, result, command: str) -> None:
    """Write ``result`` to ``args.out``, its header recording ``command``."""
    from calib import synth
    from calib.commands.simulate import _write_or_fail

    _write_or_fail(
        synth.write,
        args.out,
        result,
        command=command,
        source=f"synthetic: calib synth {args.kind} (model {result.model})",
        lubricant=args.lubricant,
        temperature=args.temperature,
    )


def run(args: argparse.Namespace) -> int:
    """``calib synth KIND``: make the data set, print its summary, write it with --out."""
    from calib.commands.options import parameters_from_args
    from calib.laws import get_law

    params = parameters_from_args(args, get_law(args.model))
    command = command_line(["calib", "synth", args.kind], args)
    if args.temperature is not None:
        _quantity(args.temperature, "temperature", "--temperature")
    make = {"vc_table": _run_vc_table, "stop_start": _run_stop_start}.get(args.kind, _run_trace)
    result, lines = make(args, params)
    lines.append(f"seed {result.seed}")
    if args.out:
        _write_result(args, result, command)
        lines.append(f"wrote {args.out}")
    print("\n".join(lines))
    return 0
