"""``calib simulate``: a simulated record of any law: an SFA force trace (models I, II) or
a friction record of a dry rate-and-state law (aging, slip, PRZ, Nagata)."""

from __future__ import annotations

import argparse

from calib.commands.options import add_parameter_options, law_choices, record_argument

SUMMARY = "a simulated record under a drive history: an SFA force trace or a friction record"
DESCRIPTION = """\
Simulate a law under a drive history.

Models I and II (boundary lubrication): the slider block of eq. 1 (overdamped unless
--mass is given), written in the trace format that 'calib inspect' and 'calib extract'
read (t in s, F in mN, V in um/s). --k is the stiffness (N/m); --start rest|steady.
Times are exact decimal multiples of --dt; F is written to 12 significant digits
(the integrator's relative tolerance is 1e-9), V as given.

Dry rate-and-state laws (aging, slip, prz, nagata): a spring-slider with friction
mu = mu0 + a ln(v/v0) + sum b_i ln(v0 theta_i/Dc_i); --k is the stiffness over the normal
stress (1/length, e.g. '1e-3 1/um'). The number of state variables follows the lists
--b B1[,B2...] and --Dc Q1[,Q2...]. The run starts in steady sliding at --v-init
(default v0); the drive takes over at t = 0. --eta adds radiation damping (s/m), --mass
a mass per unit normal load (s^2/m). --json prints {"t", "mu", "v", "theta", "load_point"}
in SI (s, m/s, s, m) sampled every --dt from t = 0; --out writes a friction record.

--drive SPEC is either comma-separated segments 'velocity:duration' with units,
e.g. "0.2 um/s:300 s,0:60 s,0.4 um/s:300 s" (a velocity 0 is a stop), or @FILE,
a CSV table with 't [unit]' and 'V [unit]' columns read as steps (V of a row holds
until the next row's t; the last row's t ends the drive).

Without --out (or --json), print a summary.

examples:
  calib simulate --model II --k "3.5 kN/m" --drive "0.30 um/s:600 s,0.42 um/s:600 s"
  calib simulate --model I --k 700 --drive "0.4 um/s:300 s,0:60 s,0.4 um/s:300 s" \\
      --dt "0.1 s" --out trace.csv --plot trace.png
  calib simulate --model aging --k "1e-3 1/um" --mu0 0.6 --a 0.005 --b 0.01 \\
      --Dc "10 um" --v0 "1 um/s" --drive "1 um/s:10 s,10 um/s:30 s" --dt "1 s" --json
  calib simulate --model slip --k "3e-3 1/um" --a 0.012 --b 0.0185,0.0088 \\
      --Dc "5 um,50 um" --drive "10 um/s:100 s,0:1000 s,10 um/s:100 s" --out shs.csv
"""


def _simulated_laws() -> list[str]:
    return law_choices("trace") + law_choices("friction_record")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _record = record_argument
    parser.set_defaults(_actions=[])
    _record(
        parser,
        "--model",
        choices=_simulated_laws(),
        default="II",
        help="friction law (default II)",
    )
    _record(
        parser,
        "--k",
        required=True,
        metavar="K",
        help="stiffness, e.g. '3.5 kN/m' (models I, II); stiffness over normal stress, "
        "e.g. '1e-3 1/um' (dry laws)",
    )
    _record(parser, "--drive", required=True, metavar="SPEC", help="'V:duration,...' or @table.csv")
    _record(
        parser,
        "--start",
        choices=["rest", "steady"],
        help="models I, II: frozen film at rest with a relaxed spring (default), or steady "
        "sliding at the first drive velocity",
    )
    _record(
        parser,
        "--v-init",
        metavar="Q",
        help="dry laws: steady sliding velocity before t = 0 (default v0)",
    )
    _record(parser, "--dt", metavar="DT", help="sample interval (default: about 1000 samples)")
    _record(parser, "--json", action="store_true", help="dry laws: print the record as JSON (SI)")
    _record(
        parser,
        "--max-steps",
        type=int,
        metavar="N",
        help="dry laws: cap on the integrator's steps (default 2000000); a long drive of "
        "many segments, or many output times, may need more",
    )
    _record(parser, "--out", metavar="FILE.csv", help="write the trace or record here")
    _record(parser, "--plot", metavar="FILE.png", help="plot the record to a PNG")
    add_parameter_options(parser, laws=_simulated_laws(), skip=("k",), record=True)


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


def plot_record(path, trajectory, *, title: str) -> None:
    """Friction, slip velocity (log) and drive velocity against time, as a PNG."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 6), layout="constrained")
    ax_mu, ax_v = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    ax_mu.plot(trajectory.t, trajectory.mu, lw=0.9, color="C0")
    ax_mu.set_ylabel("friction mu")
    ax_mu.set_title(title)
    ax_v.semilogy(trajectory.t, trajectory.v * 1e6, lw=0.9, color="C0", label="slider v")
    ax_v.step(
        trajectory.t,
        trajectory.load_point_velocity * 1e6,
        where="post",
        lw=0.9,
        color="C1",
        label="load point",
    )
    ax_v.set_ylabel("velocity [um/s]")
    ax_v.set_xlabel("time t [s]")
    ax_v.legend(loc="best", fontsize="small")
    fig.savefig(path, dpi=110)


def _write_or_fail(writer, path, *args, **kwargs):
    """Call a writer; a path that cannot be written is a user error, not a traceback."""
    from calib.errors import InputError

    try:
        return writer(path, *args, **kwargs)
    except OSError as exc:
        raise InputError(f"--out {path}: cannot write ({exc.strerror or exc})") from None


def _plot_or_fail(plot, path, *args, **kwargs) -> None:
    from calib.errors import InputError

    try:
        plot(path, *args, **kwargs)
    except (OSError, ValueError) as exc:
        raise InputError(f"--plot {path}: cannot write the plot ({exc})") from None


def run(args: argparse.Namespace) -> int:
    from calib.laws import get_law

    runner = _runner(get_law(args.model))
    return runner(args)


def _runner(law):
    """The command's implementation for the law's family (keyed by the family class)."""
    from calib.laws import HealingMeltingLaw, RateStateLaw

    runners = {HealingMeltingLaw: _run_healing_melting, RateStateLaw: _run_rate_state}
    for family, runner in runners.items():
        if isinstance(law, family):
            return runner
    from calib.errors import InputError

    raise InputError(f"calib simulate cannot run law {law.key} (family {law.family!r})")


def _refuse(args: argparse.Namespace, options: dict[str, str], family: str) -> None:
    """Options of the other family given: one error naming them."""
    from calib.errors import InputError

    given = [
        flag for flag, dest in options.items() if getattr(args, dest, None) not in (None, False)
    ]
    if given:
        raise InputError(f"{', '.join(given)}: not an option for the {family} laws")


# ----------------------------------------------------------------------------------------
# models I and II


def _run_healing_melting(args: argparse.Namespace) -> int:
    import sys

    import numpy as np

    from calib import synth
    from calib.commands.options import command_line, parameters_from_args, parse_stiffnesses
    from calib.io import write_trace
    from calib.laws import get_law
    from calib.units import parse_quantity

    _refuse(
        args,
        {"--v-init": "v_init", "--json": "json", "--max-steps": "max_steps"},
        "healing-melting",
    )
    start = args.start or "rest"
    params = parameters_from_args(args, get_law(args.model))
    k = parse_stiffnesses([args.k])[0]
    drive = synth.parse_drive(args.drive)
    dt = None if args.dt is None else parse_quantity(args.dt, "time", name="--dt")
    result = synth.synth_trace(args.model, params, k, drive, dt=dt, start=start, seed=0)
    for note in result.warnings:
        print(f"calib simulate: warning: {note}", file=sys.stderr)
    F = result.F_true
    print(
        f"model {result.model} at k = {k:.5g} N/m, start {start}: "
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
        header["start"] = start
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
        title = f"model {result.model}, k = {k:.4g} N/m (simulated)"
        _plot_or_fail(plot_trace, args.plot, result.t, F, result.V, title=title)
        print(f"wrote {args.plot}")
    return 0


# ----------------------------------------------------------------------------------------
# the dry rate-and-state laws


def _header_value(spec, value: float) -> str:
    """``'10 um'``: a parameter in its header unit, to 12 significant digits."""
    from calib.units import unit_factor

    unit = spec.header_unit or spec.unit
    if not unit:
        return f"{value:.12g}"
    scale, _ = unit_factor(unit, spec.quantity)
    return f"{value / scale:.12g} {unit}"


def _run_rate_state(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from calib import synth
    from calib.commands.options import command_line, law_from_args, parameter_values
    from calib.errors import InputError
    from calib.simulation.rate_state import simulate
    from calib.units import parse_quantity

    _refuse(args, {"--start": "start"}, "dry rate-and-state")
    law = law_from_args(args)
    values = parameter_values(args, law)
    values["k"] = parse_quantity(args.k, law.spec("k").quantity, name="--k")
    if not values["k"] > 0:
        raise InputError(f"--k: the stiffness must be positive, got {args.k!r}")
    params = law.parameter_set(values)
    drive = synth.parse_drive(args.drive)
    total = drive.total_time
    dt = total / 1000.0 if args.dt is None else parse_quantity(args.dt, "time", name="--dt")
    if not dt > 0:
        raise InputError(f"--dt: must be > 0, got {args.dt!r}")
    n = int(np.floor(total / dt * (1 + 1e-12))) + 1
    if n > 10_000_000:
        raise InputError(f"--dt {args.dt}: {n} samples is too many (at most 10^7)")
    t = np.minimum(np.arange(n) * dt, total)
    v_init = None
    if args.v_init is not None:
        v_init = parse_quantity(args.v_init, "velocity", name="--v-init")
    steps = {}
    if args.max_steps is not None:
        if args.max_steps < 1:
            raise InputError(f"--max-steps: must be a whole number >= 1, got {args.max_steps}")
        steps["max_steps"] = args.max_steps
    traj = simulate(law, params, drive, t, v_init=v_init, **steps)
    if args.json:
        print(json.dumps(traj.as_dict()))
    else:
        print(
            f"law {law.key} ({law.states} state variable{'s' if law.states > 1 else ''}) at "
            f"k = {params['k'] * 1e-6:.5g} 1/um, from steady sliding at "
            f"{traj.v_init * 1e6:.5g} um/s: {total:g} s in {len(drive.durations)} drive "
            f"segment(s), {t.size} samples every {dt:g} s"
        )
        print(
            f"mu from {np.min(traj.mu):.6g} to {np.max(traj.mu):.6g}; slip velocity from "
            f"{np.min(traj.v) * 1e6:.4g} to {np.max(traj.v) * 1e6:.4g} um/s; "
            f"{traj.steps} integration steps"
        )
        kc = law.critical_stiffness(params, traj.v_init)
        print(f"k_c = {kc * 1e-6:.5g} 1/um at {traj.v_init * 1e6:.5g} um/s (stable above)")
    if args.out:
        header = {"source": "synthetic (calib simulate)", "friction_law": law.key}
        header.update({s.name: _header_value(s, params[s.name]) for s in law.specs})
        header["v_init"] = f"{traj.v_init * 1e6:.12g} um/s"
        header["drive"] = synth.describe_drive(drive)
        header["dt"] = f"{dt:.12g} s"
        header["noise"] = "none"
        header["command"] = command_line(["calib", "simulate"], args)
        from calib.io import write_friction_record

        _write_or_fail(
            write_friction_record,
            args.out,
            traj.t,
            traj.load_point,
            traj.mu,
            load_point_velocity=traj.load_point_velocity,
            header=header,
            units={"load_point_displacement": "um", "load_point_velocity": "um/s"},
            comments=["SYNTHETIC DATA (not measured): simulated by calib from the law below"],
        )
        if not args.json:
            print(f"wrote {args.out}")
    if args.plot:
        title = f"{law.title}, k = {params['k'] * 1e-6:.4g} 1/um (simulated)"
        _plot_or_fail(plot_record, args.plot, traj, title=title)
        if not args.json:
            print(f"wrote {args.plot}")
    return 0
