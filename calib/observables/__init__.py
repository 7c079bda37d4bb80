"""Observables: forward models of measured quantities, bound to their data.

* :mod:`calib.observables.base` -- the interface (:class:`Observable`)
* :mod:`calib.observables.critical_velocity` -- V_c(k), up and down sweeps
* :mod:`calib.observables.stop_start` -- stiction spikes against stop time
* :mod:`calib.observables.friction_record` -- windows of a friction record (mu against time)
"""

from calib.observables import critical_velocity, friction_record
from calib.observables.base import STAGES, Observable
from calib.observables.critical_velocity import CriticalVelocities
from calib.observables.stop_start import StopStartSpikes

#: nuisance parameters the observables may add to a problem, by name (for settings:
#: ``--fix``, pipeline keys, report labels)
NUISANCE_SPECS = {s.name: s for m in (critical_velocity, friction_record) for s in m.NUISANCES}

__all__ = ["NUISANCE_SPECS", "STAGES", "CriticalVelocities", "Observable", "StopStartSpikes"]
