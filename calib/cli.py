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
import difflib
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
    "reduce": "reduce",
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


def option_strings(parser: argparse.ArgumentParser) -> list[str]:
    """Every long option of ``parser`` (``--tau``, ``--json``...)."""
    return [s for a in parser._actions for s in a.option_strings if s.startswith("--")]


def suggest_option(word: str, parser: argparse.ArgumentParser) -> str | None:
    """The option of ``parser`` that a mistyped ``word`` most likely means."""
    flag = word.split("=", 1)[0]
    close = difflib.get_close_matches(flag, option_strings(parser), n=1, cutoff=0.6)
    return close[0] if close else None


def chosen_parser(parser: argparse.ArgumentParser, args: argparse.Namespace):
    """The (sub)command parser that ``args`` were parsed by: the deepest subcommand."""
    while True:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        name = None if sub is None else getattr(args, sub.dest, None)
        if name is None or name not in sub.choices:
            return parser
        parser = sub.choices[name]


def unrecognized(parser: argparse.ArgumentParser, extras: list[str]) -> str:
    """'unrecognized arguments: --tua 2 (did you mean --tau?)'."""
    hints = []
    for word in extras:
        if word.startswith("-") and len(word) > 1:
            hint = suggest_option(word, parser)
            if hint:
                hints.append(f"{word.split('=', 1)[0]} -> {hint}")
    message = f"unrecognized arguments: {' '.join(extras)}"
    if len(hints) == 1:
        message += f" (did you mean {hints[0].split(' -> ')[1]}?)"
    elif hints:
        message += f" (did you mean: {', '.join(hints)}?)"
    return message + f"; see '{parser.prog} --help'"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="calib",
        description=(
            "Calibrate rate-and-state friction laws against laboratory friction data: the "
            "boundary-lubrication models I and II (Batista & Carlson, Phys. Rev. E 58, 4985 "
            "(1998)) on surface-force-apparatus data (critical-velocity tables V_c(k), "
            "stop-start tables, force traces), and the dry laws (aging, slip, PRZ, Nagata) on "
            "friction records (velocity steps, slide-hold-slide). 'calib laws' lists them."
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
    # unknown options are reported by the subcommand they were given to, with its usage
    # and a did-you-mean (argparse alone reports them with the top-level usage)
    args, extras = parser.parse_known_args(argv)
    if extras:
        chosen_parser(parser, args).error(unrecognized(chosen_parser(parser, args), extras))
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
