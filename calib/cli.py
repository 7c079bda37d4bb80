"""The ``calib`` command line.

Each subcommand lives in :mod:`calib.commands` as a module with a one-line
``SUMMARY``, ``add_arguments(parser)`` and ``run(args) -> int``. Command modules
import only :mod:`argparse` at top level, so ``calib --help`` is instant; the
science is imported when a command runs.

User errors (:class:`calib.errors.CalibError`) exit with status 2 and one
message on stderr; ``--debug`` shows the traceback as well.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from calib import __version__
from calib.errors import CalibError

#: subcommand name -> module in calib.commands (order is the order of --help)
COMMANDS = {
    "fit": "fit",
    "inspect": "inspect",
    "extract": "extract",
    "phase": "phase",
    "simulate": "simulate",
    "synth": "synth",
    "run": "run",
    "report": "report",
    "emulator": "emulator",
}

EPILOG = """\
examples:
  calib fit data/hexadecane.csv           fit and compare both models; writes reports/hexadecane/
  calib inspect data/hexadecane.csv       what a data file holds, in SI units
  calib phase --model II --k "3.5 kN/m"   Hopf point and critical velocities at one stiffness
  calib run pipelines/hexadecane.toml     a declarative run

Physical options take SI numbers or quantities with units ("3.5 kN/m", "2 s", "1 1/um").
Run 'calib COMMAND --help' for the options of one command.
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="calib",
        description=(
            "Calibrate the rate-and-state friction models I and II of boundary lubrication "
            "(Batista & Carlson, Phys. Rev. E 58, 4985 (1998)) against surface-force-apparatus "
            "data: critical-velocity tables V_c(k), stop-start tables and force traces."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"calib {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback when a command fails"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(f"calib.commands.{module_name}")
        p = sub.add_parser(
            name,
            help=module.SUMMARY,
            description=getattr(module, "DESCRIPTION", module.SUMMARY),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        p.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``calib`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except CalibError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"calib {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"calib {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
