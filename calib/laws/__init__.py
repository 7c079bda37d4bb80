"""Friction laws: one module per law; everything else is derived from what it declares.

* :mod:`calib.laws.base` -- the interface (:class:`FrictionLaw`, :class:`ParameterSpec`)
* :mod:`calib.laws.registry` -- :func:`get_law`, :func:`available_laws`
* :mod:`calib.laws.healing_melting` -- the boundary-lubrication family (models I, II)
* :mod:`calib.laws.model_i`, :mod:`calib.laws.model_ii` -- the two laws of the paper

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
from calib.laws.registry import available_laws, get_law, law_classes

__all__ = [
    "MODEL_I",
    "MODEL_II",
    "PAPER_PARAMETERS",
    "Dimensionless",
    "Display",
    "FrictionLaw",
    "FrictionParameters",
    "HealingMeltingLaw",
    "LawDefinitionError",
    "ModelI",
    "ModelII",
    "ParameterSet",
    "ParameterSpec",
    "PriorSpec",
    "Scales",
    "available_laws",
    "get_law",
    "law_classes",
]
