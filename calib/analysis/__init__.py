"""Analysis of the sliding block beyond single runs: transitions, phase points, cycles.

Boundary lubrication (the healing-melting laws):

* :mod:`calib.analysis.transitions` -- V_c(up) on the stick-to-stick return map, V_c(down)
* :mod:`calib.analysis.phase` -- the Hopf point, V_c(up), V_c(down), k_max at a stiffness
* :mod:`calib.analysis.cycles` -- the unstable cycle of a subcritical Hopf point (Fig. 7)
* :mod:`calib.analysis.emulator` -- the table of V_c(up)/V_H - 1 that fast likelihoods use
* :mod:`calib.analysis.interpolate` -- compiled cubic B-splines for such tables

The dry rate-and-state laws:

* :mod:`calib.analysis.rate_state` -- stability (k_c and its period against velocity)
  and stick slip
* :mod:`calib.analysis.healing` -- slide-hold-slide holds measured on a friction record:
  healing and relaxation

Closed forms (steady states, Hopf points, k_max, Lyapunov coefficients) are declared by
each law (:mod:`calib.laws`); the integrators are in :mod:`calib.simulation`.
"""
