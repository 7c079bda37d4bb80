"""``calib phase``."""

from __future__ import annotations

import argparse

SUMMARY = "(phase: not implemented yet)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    from calib.errors import CalibError

    raise CalibError("'calib phase' is not implemented yet")
