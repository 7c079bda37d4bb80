"""Python face of the compiled kernel: run an orbit through drive segments.

Everything here is dimensionless (tilde units of :mod:`calib.laws.healing_melting`); the
dimensional protocols in :mod:`calib.simulation.protocols` convert at the edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.errors import CalibError
from calib.laws import Dimensionless
from calib.simulation import kernel as _k

#: default error control of slip phases (relative, absolute); events are located
#: to about the same accuracy
DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12
DEFAULT_MAX_STEPS = 50_000_000


class IntegrationError(CalibError):
    """The integrator could not proceed (step size underflow or step cap)."""


@dataclass(frozen=True)
class Events:
    """Events of one segment (dimensionless): times, kinds, force and state there."""

    t: np.ndarray
    kind: np.ndarray
    f: np.ndarray
    theta: np.ndarray
    n_sticks: int
    n_slips: int

    def of(self, kind: float) -> np.ndarray:
        """Indices of events of one kind (kernel.STICK_EVENT, SLIP_EVENT, PEAK_EVENT)."""
        return np.nonzero(self.kind == kind)[0]

    @property
    def peaks(self) -> np.ndarray:
        """Spring-force maxima during slip (the force at PEAK events)."""
        return self.f[self.kind == _k.PEAK_EVENT]


@dataclass(frozen=True)
class SegmentResult:
    """Outcome of :meth:`Orbit.run`."""

    status: int
    events: Events
    samples: np.ndarray | None  # (n, 4): f, v, theta, stuck at the requested times
    steps: int  # slip steps, accepted and rejected
    stiff_steps: int = 0  # of those, steps of the Rosenbrock method (stiff slip)

    @property
    def escaped(self) -> bool:
        """True if the run stopped because the orbit spirals into steady sliding."""
        return self.status == _k.STATUS_ESCAPED

    @property
    def stopped(self) -> bool:
        """True if the run stopped at the requested number of stick events or force maxima."""
        return self.status == _k.STATUS_STOPPED


class Orbit:
    """A slider-block state that can be advanced through drive segments.

    Parameters
    ----------
    nd : Dimensionless
        tau~, alpha~, m~ and the law exponent p.
    f, theta : float
        Initial spring force f~ and state theta~ (theta~ in [0, 1]).
    u : float
        Initial block velocity (used when m~ > 0).
    stuck : bool, optional
        Whether the block starts stuck; default: stuck if f~ <= theta~ and u = 0.
    rtol, atol : float
        Error control of slip phases.
    allow_stiff : bool
        Let stiff slip phases switch to the Rosenbrock step (kernel docstring);
        False keeps the explicit Dormand-Prince pair throughout.
    """

    def __init__(
        self,
        nd: Dimensionless,
        f: float,
        theta: float,
        *,
        u: float = 0.0,
        t: float = 0.0,
        stuck: bool | None = None,
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        allow_stiff: bool = True,
    ):
        if not 0.0 <= theta <= 1.0:
            raise ValueError(f"theta~ must lie in [0, 1], got {theta!r}")
        self.nd = nd
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.allow_stiff = bool(allow_stiff)
        if nd.mass == 0.0:
            u = 0.0
        self.state = _k.new_state(float(f), float(theta), float(u), float(t), stuck)
        self._counters = np.zeros(_k.COUNTER_SIZE, dtype=np.int64)

    # state accessors
    @property
    def t(self) -> float:
        return float(self.state[_k.T])

    @property
    def f(self) -> float:
        return float(self.state[_k.F])

    @property
    def theta(self) -> float:
        return float(self.state[_k.TH])

    @property
    def stuck(self) -> bool:
        return bool(self.state[_k.STUCK] > 0.5)

    def copy(self) -> Orbit:
        """An independent copy of this orbit."""
        other = Orbit.__new__(Orbit)
        other.nd, other.rtol, other.atol = self.nd, self.rtol, self.atol
        other.allow_stiff = self.allow_stiff
        other.state = self.state.copy()
        other._counters = np.zeros_like(self._counters)
        return other

    def run(
        self,
        V: float,
        duration: float,
        *,
        sample_times: np.ndarray | None = None,
        window_start: float | None = None,
        stop_after_sticks: int = 0,
        stop_on_decay: bool = False,
        stop_after_peaks: int = 0,
        max_events: int = 100_000,
        max_steps: int = DEFAULT_MAX_STEPS,
    ) -> SegmentResult:
        """Advance at constant drive V~ for ``duration`` (or until a stop condition).

        ``sample_times`` are absolute times within the segment; ``window_start``
        (absolute, default: the start) is when events begin to be recorded.
        """
        t0 = self.t
        t_end = t0 + float(duration)
        if sample_times is None:
            times = np.zeros(0)
            samples = np.zeros((0, 4))
        else:
            times = np.ascontiguousarray(sample_times, dtype=float)
            samples = np.full((times.size, 4), np.nan)
        events = np.zeros((max_events, 4))
        c = self._counters
        c[:] = 0
        nd = self.nd
        status = _k.advance(
            self.state,
            float(V),
            nd.tau,
            nd.alpha,
            float(nd.exponent),
            nd.mass,
            t_end,
            self.rtol,
            self.atol,
            times,
            samples,
            events,
            c,
            t0 if window_start is None else float(window_start),
            int(stop_after_sticks),
            int(max_steps),
            bool(stop_on_decay),
            int(stop_after_peaks),
            self.allow_stiff,
        )
        if status in (_k.STATUS_STEP_FAILURE, _k.STATUS_MAX_STEPS):
            what = "step size underflow" if status == _k.STATUS_STEP_FAILURE else "step cap"
            raise IntegrationError(
                f"integration failed ({what}) at t~={self.t:.6g} with V~={V:.6g}, "
                f"tau~={nd.tau:.6g}, alpha~={nd.alpha:.6g}"
            )
        n = min(int(c[_k.N_EVENTS]), max_events)
        ev = events[:n]
        return SegmentResult(
            status=int(status),
            events=Events(
                t=ev[:, 0].copy(),
                kind=ev[:, 1].copy(),
                f=ev[:, 2].copy(),
                theta=ev[:, 3].copy(),
                n_sticks=int(c[_k.N_STICKS]),
                n_slips=int(c[_k.N_SLIPS]),
            ),
            samples=None if sample_times is None else samples,
            steps=int(c[_k.N_STEPS]),
            stiff_steps=int(c[_k.N_STIFF_STEPS]),
        )
