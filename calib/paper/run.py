"""Run the paper reproduction: compute, then render (numbers.json, figures, reports)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from calib.paper.compute import compute
from calib.paper.render import write_outputs
from calib.paper.settings import PaperSettings


def run_paper(
    settings: PaperSettings,
    *,
    progress: Callable[[str], None] | None = None,
    command: str = "",
) -> list[Path]:
    """Compute and write the paper reproduction into ``settings.out_dir``.

    Parameters
    ----------
    settings : PaperSettings
    progress : callable, optional
        Called with one line of text at each stage (the CLI prints them).
    command : str
        The command line, shown to another run refused by the directory's lock.

    Returns
    -------
    list of pathlib.Path
        The files written, report.html last.

    Raises
    ------
    calib.io.lock.OutputDirectoryInUse
        Before anything is computed or written, when another run holds the directory.
    """
    from calib.atomic import make_output_dir
    from calib.io.lock import lock_output_dir

    out = make_output_dir(settings.out_dir)
    with lock_output_dir(out, command=command):
        return write_outputs(compute(settings, progress=progress), progress=progress)
