"""``calib emulator``: rebuild the shipped V_c(up) table (for maintainers)."""

from __future__ import annotations

import argparse

SUMMARY = "rebuild the V_c(up) emulator table shipped in calib/data (maintainers; minutes)"
DESCRIPTION = """\
Recompute the table of V_c(up)/V_H - 1 over (log10 tau~, log10(s - 1)) for every
law that declares a Hopf coordinate, with the fast return-map method, and write
calib/data/vc_up_table.npz (no pickle). tests/unit/test_emulator.py measures the
table's error against direct computation off the grid.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rebuild", action="store_true", required=True, help="rebuild the table")
    parser.add_argument("--workers", type=int, default=2, help="processes (2)")


def run(args: argparse.Namespace) -> int:
    import logging
    import sys

    from calib.analysis.emulator import build_table

    logging.basicConfig(stream=sys.stderr, level=logging.INFO, format="%(message)s")
    path = build_table(workers=args.workers)
    print(f"wrote {path}")
    return 0
