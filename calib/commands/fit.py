"""``calib fit``."""

from __future__ import annotations

import argparse

SUMMARY = "(fit: not implemented yet)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    from calib.errors import CalibError

    raise CalibError("'calib fit' is not implemented yet")
