"""calib: calibrate rate-and-state friction laws against laboratory friction data.

The package is layered, each layer importing only those below it::

    laws  <-  simulation  <-  analysis  <-  observables, likelihood, problem
          <-  estimators  <-  bayes  <-  fitting, pipeline  <-  reporting  <-  cli, commands

``calib.io`` (data files) and ``calib.results`` (typed, versioned results) are used by
the upper layers; ``calib.units`` and ``calib.atomic`` (all file writing) by all.
See ``calib/README.md`` for where a new law, observable or data format goes.

The Python interface: :func:`load`, :func:`fit`, :func:`simulate`, :func:`report`.
SI units are used everywhere inside; user units are parsed at the edges
(:mod:`calib.units`).
"""

import logging

__version__ = "0.2.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

from calib.api import fit, load, report, simulate  # noqa: E402

__all__ = ["__version__", "fit", "load", "report", "simulate"]
