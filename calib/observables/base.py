"""Observables: forward models of what an experiment measures, bound to its data.

An :class:`Observable` knows one kind of measurement (critical velocities V_c(k),
stop-start spike heights, friction records ...). Given a friction law and physical
parameter values (vectorised over parameter sets) it predicts the measured numbers;
bound to validated, read-only data it scores them with the shared likelihoods of
:mod:`calib.likelihood`. It declares the nuisance parameters its noise model needs
(e.g. a relative error when the file states none). A :class:`calib.problem.Problem`
binds a law to several observables; estimators and samplers see only the Problem.

A new kind of data is a new module here with one Observable subclass, plus a loader
in :mod:`calib.io`; nothing else needs to change.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import ClassVar, NamedTuple

import numpy as np

from calib.laws.base import FrictionLaw, ParameterSpec

#: stages of prediction: closed forms where the observable has them, or the simulation
STAGES = ("analytic", "simulation")


class Pointwise(NamedTuple):
    """Per-point terms of an observable's ln L at n_sets parameter sets.

    ``log_likelihood``, ``predicted`` and ``sigma`` have shape (n_sets, n): each point's
    ln L, the predicted value and the Gaussian noise of a replicated measurement;
    ``observed`` (n,) is the data (SI).
    """

    log_likelihood: np.ndarray
    predicted: np.ndarray
    sigma: np.ndarray
    observed: np.ndarray


class Observable(abc.ABC):
    """A measured quantity with its data (read-only SI arrays).

    Subclasses set ``name`` (one of :data:`calib.laws.base.KNOWN_OBSERVABLES`) and
    ``label``, and implement :meth:`predict` and :meth:`log_likelihood`.
    """

    name: ClassVar[str]
    label: ClassVar[str]

    @property
    @abc.abstractmethod
    def n(self) -> int:
        """Number of data points."""

    @property
    def description(self) -> str:
        """One line naming this part of a likelihood (reports, summaries)."""
        return self.label

    def nuisance(self) -> tuple[ParameterSpec, ...]:
        """Parameters of the noise model that are estimated beside the law's (none)."""
        return ()

    def model_nuisance(self) -> tuple[ParameterSpec, ...]:
        """The nuisance parameters that enter the prediction (not only the noise), such
        as a trend: least squares fit them beside the law's (a subset of
        :meth:`nuisance`; none)."""
        return ()

    def check_law(self, law: FrictionLaw) -> None:
        """Refuse a law that cannot predict this observable."""
        from calib.errors import InputError

        if not law.supports(self.name):
            raise InputError(
                f"law {law.key} cannot predict {self.label} (it predicts: "
                + ", ".join(sorted(law.observables))
                + ")"
            )

    @abc.abstractmethod
    def predict(self, law: FrictionLaw, values: Mapping[str, np.ndarray], stage: str):
        """Predicted data, shape (n_sets, n), for parameter sets ``values`` (arrays of
        shape (n_sets,) by parameter name, SI)."""

    @abc.abstractmethod
    def log_likelihood(self, law, values, stage: str) -> np.ndarray:
        """ln L of the data for each parameter set, shape (n_sets,)."""

    @abc.abstractmethod
    def residuals(self, law, values, stage: str) -> tuple[np.ndarray, np.ndarray, bool]:
        """Scaled residuals for least squares: (R, scale, stated).

        R = (data - prediction)/scale, shape (n_sets, n); ``scale`` (n,) is the stated
        error when ``stated`` is True, else the base of a noise scale estimated from the
        residuals (the data themselves for a relative error, ones for an absolute one).
        """

    @abc.abstractmethod
    def chi2(self, law, values, stage: str) -> float:
        """Chi-square of one parameter set (with the noise scale it implies)."""

    #: whether the 'analytic' stage is cheap closed forms (least-squares starting grids)
    has_closed_form: ClassVar[bool] = False
    #: whether every likelihood evaluation simulates the law (no table, no surrogate):
    #: then the evidence is by importance sampling unless a ladder is asked for
    simulates: ClassVar[bool] = False

    def nominal_cost(self) -> float:
        """A fixed estimate of the seconds one parameter set's prediction takes (what a
        global search budgets its evaluations by). Fixed, not timed: a budget from a
        timing would make the same seed give other answers on a busier machine."""
        return 5e-5  # a table or an emulator (measured: 4e-5 s per V_c(k) set)

    #: what the noise scale fitted from the least-squares residuals is, for tables
    #: (when the data state no errors): e.g. a relative error, or an absolute one in SI
    noise_label: ClassVar[str] = "noise scale fitted from the residuals"

    @abc.abstractmethod
    def noise_scale(self) -> tuple[np.ndarray, bool]:
        """(scale, stated): the stated errors (stated True), or the base that an estimated
        noise scale multiplies (the data for a relative error, ones for an absolute one)."""

    def pointwise(self, law, values, stage: str) -> Pointwise | None:
        """Each data point's ln L at parameter sets ``values`` (the terms whose sum is
        :meth:`log_likelihood`), with what replicated data need, or None when this
        observable does not give them (the default): the posterior's ``log_likelihood``
        and ``posterior_predictive`` groups (``az.loo``) then leave it out."""
        return None

    def prediction_setup(self) -> dict | None:
        """What predicting this observable at other points (e.g. other times) needs,
        JSON-compatible (it is saved with the posterior draws), or None (the default)
        when this observable is not predicted elsewhere than at its data."""
        return None

    def predictive(self, law, best: Mapping[str, float], draws: Mapping[str, np.ndarray]):
        """Columns the report draws for this observable at the best fit and over
        posterior draws (by column name), or None when it draws nothing of its own."""
        return None

    def fixed_values(self, law) -> dict[str, float]:
        """Parameters this observable's data fix (e.g. a reference velocity), by name."""
        return {}

    def identifiability(self, law) -> list[str]:
        """Why this observable alone cannot identify the law's parameters (none known)."""
        return []

    def flags(self, law, values, stage: str) -> list[str]:
        """Sentences about data points the law cannot explain at ``values`` (one set)."""
        return []

    def exact(self) -> Observable:
        """This observable predicting without any surrogate or emulator (itself when it has
        none): the reference the fit checks its fast likelihood against."""
        return self

    def residual_jacobian(self, law, values, stage: str, coordinates):
        """(R, J) at one parameter set: the residuals R (n,) of :meth:`residuals` and their
        exact derivatives J (n, len(coordinates)) with respect to the fitted
        ``coordinates`` (:class:`calib.problem.Coordinate`, in their sampled scale), or
        None when this observable has no exact derivatives (least squares then take
        finite differences)."""
        return None

    def data_noise(self) -> float | None:
        """The noise the data show without any model (e.g. from successive differences),
        or None: a check of least-squares residuals (:func:`calib.estimators._checks`)."""
        return None

    def initial_guess(self, law) -> dict[str, float]:
        """Closed-form guesses of the law's parameters from the data alone (SI, by name),
        for starting a local fit without a global search; empty when there are none."""
        return {}

    def diagnostics(self, law, values) -> dict:
        """Facts about the prediction at parameter sets ``values`` (e.g. how many used an
        emulator's edge), computed where they are needed, not counted as a side effect."""
        return {}
