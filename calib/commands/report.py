"""``calib report``: rebuild a report from saved results, without refitting."""

from __future__ import annotations

import argparse

SUMMARY = "rebuild report.html, report.md and figures from a results directory"

DESCRIPTION = """\
Rebuild the report of a finished run from what 'calib fit' saved in DIR
(summary.json, samples_*.csv, predictive.csv, chains.h5, the SI copies of the data),
without fitting or simulating anything. Writes, each atomically:

  DIR/report.html       one self-contained file (figures embedded, no network)
  DIR/report.md         the same content, linking the figures below
  DIR/figures/*.png     the figures

Parts missing from a partial run are skipped and listed in the report.

example:
  calib report reports/hexadecane
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", metavar="DIR", help="results directory written by 'calib fit'")


def run(args: argparse.Namespace) -> int:
    from calib.reporting import build_report

    paths = build_report(args.directory)
    for path in paths.all():
        print(path)
    return 0
