"""Reproduction of Batista & Carlson, Phys. Rev. E 58, 4985 (1998) by calib's simulation.

``calib run pipelines/batista_carlson_1998.toml`` computes, with the paper's
parameters and no fitting:

* Fig. 3 -- force traces of both models at k = 3.5 kN/m at two drive velocities;
* Fig. 4 -- phase diagrams V_c against k: the closed-form Hopf point (17)/(25)
  against the numerical up and down boundaries (fast return-map method) and a
  few points of the paper's ramp protocol;
* Fig. 5 -- model I bifurcation diagram at 3.5 kN/m for several dwells: the
  apparent hysteresis is a finite-dwell transient;
* Fig. 6 -- model II bifurcation diagrams at 35 and 3.5 kN/m with the hysteresis
  loop and the unstable cycle between V_H and V_c(up);
* Fig. 7 -- phase portrait (theta, F) at 35 kN/m: stick-slip cycles, unstable
  cycles and the fixed point;
* the hysteresis width of model II, V_c(up) - V_H, from ~10 N/m to k_max, and a
  verdict on the paper's expectation that the loop widens as k -> 0;
* a table of every number the paper states beside calib's, with what the paper
  prints and what follows from it (its closed forms evaluated, or calib's
  measurements) in separate columns.

The modules, in the order of the data:

    settings  PaperSettings and the ``kind = "paper"`` pipeline reader
    compute   numbers and arrays (simulation only, no plotting)   -> PaperResults
    claims    the paper-vs-calib table, from PaperResults           -> [Claim]
    figures   matplotlib figures, from PaperResults                 -> PNG bytes
    render    numbers.json, report.html, report.md, figures/ (the report layer's
              renderers and atomic writes)

:func:`calib.paper.run.run_paper` does all of it while holding the output directory's
lock (:mod:`calib.io.lock`). This package face holds only the computing layer (settings,
compute): rendering sits in the report layer above it.
"""

from __future__ import annotations

from calib.paper.compute import PaperResults, compute, stick_slip_cycle, unstable_cycle
from calib.paper.settings import PaperSettings, quick_settings, read_paper_settings

__all__ = [
    "PaperResults",
    "PaperSettings",
    "compute",
    "quick_settings",
    "read_paper_settings",
    "stick_slip_cycle",
    "unstable_cycle",
]
