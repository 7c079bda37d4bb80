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
A directory in use by a running 'calib fit' or 'calib run' is refused (exit
status 2): its run writes the report itself when it finishes.

example:
  calib report reports/hexadecane
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", metavar="DIR", help="results directory written by 'calib fit'")


def run(args: argparse.Namespace) -> int:
    import contextlib
    from pathlib import Path

    from calib.io.lock import OutputDirectoryInUse, lock_output_dir
    from calib.reporting import build_report

    directory = Path(args.directory)
    # the report reads chains.h5 and rewrites report.*: not while a run writes there
    # (a missing directory goes on to build_report, which says what is wrong with it)
    lock = (
        lock_output_dir(directory, command=f"calib report {args.directory}")
        if directory.is_dir()
        else contextlib.nullcontext()
    )
    try:
        with lock:
            paths = build_report(directory, rebuilt=True)
    except OutputDirectoryInUse as exc:
        raise exc.with_remedy("wait until that run finishes; it writes the report itself") from None
    for path in paths.all():
        print(path)
    return 0
