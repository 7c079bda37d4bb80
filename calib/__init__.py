"""calib: calibrate rate-and-state friction models of boundary lubrication.

The models are those of Carlson & Batista (model I) and Batista & Carlson,
Phys. Rev. E 58, 4985 (1998) (model II). The flow of the package is

    calib.io (data) -> calib.models (friction laws) -> calib.simulate (slider block)
    -> calib.estimators / calib.bayes -> calib.report

SI units are used everywhere inside; user units are parsed at the edges
(:mod:`calib.units`).
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
