"""Friction laws: one module per law; everything else is derived from what it declares.

* :mod:`calib.laws.base` -- the interface (:class:`FrictionLaw`, :class:`ParameterSpec`)
* :mod:`calib.laws.registry` -- :func:`get_law`, :func:`available_laws`
* :mod:`calib.laws.healing_melting` -- the boundary-lubrication family (models I, II)
* :mod:`calib.laws.model_i`, :mod:`calib.laws.model_ii` -- the two laws of the paper
* :mod:`calib.laws.rate_state` -- the dry rate-and-state family (Dieterich-Ruina laws)
* :mod:`calib.laws.aging`, :mod:`calib.laws.slip`, :mod:`calib.laws.prz`,
  :mod:`calib.laws.nagata` -- its four laws, each with one or more state variables

A new law is a new module defining one subclass of a family base; importing it
registers it. Laws of other packages register through the ``calib.laws`` entry points.
"""

from calib.laws.base import (
    Display,
    FrictionLaw,
    LawDefinitionError,
    ParameterSet,
    ParameterSpec,
    PriorSpec,
)
from calib.laws.healing_melting import (
    PAPER_PARAMETERS,
    Dimensionless,
    FrictionParameters,
    HealingMeltingLaw,
    Scales,
)
from calib.laws.model_i import MODEL_I, ModelI
from calib.laws.model_ii import MODEL_II, ModelII
from calib.laws.rate_state import RateStateLaw, state_rate
from calib.laws.registry import available_laws, get_law, law_classes

# the dry laws register after models I and II (the order of reports' colours and lists)
from calib.laws.aging import Aging  # isort: skip
from calib.laws.slip import Slip  # isort: skip
from calib.laws.prz import PRZ  # isort: skip
from calib.laws.nagata import Nagata  # isort: skip

__all__ = [
    "MODEL_I",
    "MODEL_II",
    "PAPER_PARAMETERS",
    "PRZ",
    "Aging",
    "Dimensionless",
    "Display",
    "FrictionLaw",
    "FrictionParameters",
    "HealingMeltingLaw",
    "LawDefinitionError",
    "ModelI",
    "ModelII",
    "Nagata",
    "ParameterSet",
    "ParameterSpec",
    "PriorSpec",
    "RateStateLaw",
    "Scales",
    "Slip",
    "available_laws",
    "get_law",
    "law_classes",
    "state_rate",
]
