"""Forward models of the spring-slider block: compiled integrators and the protocols.

Boundary lubrication (the healing-melting laws, dimensionless, with stick and slip):

* :mod:`calib.simulation.kernel` -- the compiled integrator (stick phases in closed form);
* :mod:`calib.simulation.integrate` -- its Python face: an orbit through drive segments;
* :mod:`calib.simulation.protocols` -- constant drive, drive histories, ramps, stop-start.

The dry rate-and-state laws (SI, load-point drive):

* :mod:`calib.simulation.rsf_kernel` -- the compiled integrator, one for every law;
* :mod:`calib.simulation.rate_state` -- one parameter set or a batch: friction records;
* :mod:`calib.simulation.rsf_protocols` -- velocity steps and slide-hold-slide.

:mod:`calib.simulation.threads` says how many threads the compiled batch loops use.
"""
