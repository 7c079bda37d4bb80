"""Bayes factors between two models and their Kass & Raftery (1995) wording."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

__all__ = ["BayesFactor", "bayes_factor", "kass_raftery"]


class HasEvidence(Protocol):
    """Anything with ``log_evidence`` and ``error`` in nats (e.g. an EvidenceResult)."""

    log_evidence: float
    error: float


@dataclass(frozen=True)
class BayesFactor:
    """ln B = ln Z_a - ln Z_b with its standard error (nats).

    Attributes
    ----------
    log_bayes_factor : float
        ln B; positive favours model a.
    error : float
        Errors of the two ln Z in quadrature.
    name_a, name_b : str
    favoured : str
        Name of the model with the larger evidence.
    wording : str
        :func:`kass_raftery` text.
    """

    log_bayes_factor: float
    error: float
    name_a: str
    name_b: str
    favoured: str
    wording: str

    @property
    def significance(self) -> float:
        """``|ln B| / error``: how many standard errors separate ln B from 0."""
        return abs(self.log_bayes_factor) / self.error if self.error > 0 else math.inf


def _log_evidence(ev) -> tuple[float, float]:
    if isinstance(ev, tuple):
        return float(ev[0]), float(ev[1])
    return float(ev.log_evidence), float(ev.error)


def bayes_factor(ev_a, ev_b, *, name_a: str = "A", name_b: str = "B") -> BayesFactor:
    """ln B_ab = ln Z_a - ln Z_b, errors added in quadrature.

    Parameters
    ----------
    ev_a, ev_b : EvidenceResult or (log_evidence, error) tuple
        Evidences of models a and b, in nats.
    name_a, name_b : str
        Model names for the wording.
    """
    za, ea = _log_evidence(ev_a)
    zb, eb = _log_evidence(ev_b)
    ln_b = za - zb
    return BayesFactor(
        log_bayes_factor=ln_b,
        error=math.hypot(ea, eb),
        name_a=name_a,
        name_b=name_b,
        favoured=name_a if ln_b >= 0 else name_b,
        wording=kass_raftery(ln_b, name_a=name_a, name_b=name_b),
    )


def kass_raftery(ln_b: float, *, name_a: str = "A", name_b: str = "B") -> str:
    """Wording of Kass & Raftery (1995, section 3.2) for the Bayes factor ln B_ab.

    On 2 ln B: 0-2 "not worth more than a bare mention", 2-6 "positive",
    6-10 "strong", above 10 "very strong".

    Parameters
    ----------
    ln_b : float
        ln B_ab in nats; positive favours a.
    name_a, name_b : str
        Model names.
    """
    two_ln_b = 2.0 * float(ln_b)
    if math.isnan(two_ln_b):
        raise ValueError("ln B is NaN")
    size = abs(two_ln_b)
    if size < 2:
        grade = "not worth more than a bare mention"
    elif size < 6:
        grade = "positive"
    elif size < 10:
        grade = "strong"
    else:
        grade = "very strong"
    better, worse = (name_a, name_b) if two_ln_b >= 0 else (name_b, name_a)
    return (
        f"2 ln B = {size:.2f} in favour of model {better} over model {worse}: "
        f"{grade} (Kass & Raftery 1995)"
    )
