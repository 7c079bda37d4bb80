"""Observables: forward models of measured quantities, bound to their data.

* :mod:`calib.observables.base` -- the interface (:class:`Observable`)
* :mod:`calib.observables.critical_velocity` -- V_c(k), up and down sweeps
* :mod:`calib.observables.stop_start` -- stiction spikes against stop time
"""

from calib.observables.base import STAGES, Observable
from calib.observables.critical_velocity import NOISE, CriticalVelocities
from calib.observables.stop_start import StopStartSpikes

#: nuisance parameters the observables may add to a problem, by name (for settings)
NUISANCE_SPECS = {NOISE.name: NOISE}

__all__ = ["NUISANCE_SPECS", "STAGES", "CriticalVelocities", "Observable", "StopStartSpikes"]
