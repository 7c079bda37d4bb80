"""The registry of friction laws: defining a concrete law class registers it.

Built-in laws are imported by :mod:`calib.laws`; laws of other packages are found
through the ``calib.laws`` entry-point group (``[project.entry-points."calib.laws"]``
naming a module whose import defines the law). Names are matched case-insensitively,
with each law's ``aliases`` ("2" and "model II" for model II).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

from calib.errors import InputError, LawDefinitionError

if TYPE_CHECKING:
    from calib.laws.base import FrictionLaw

log = logging.getLogger(__name__)

_CLASSES: dict[str, type[FrictionLaw]] = {}
_ALIASES: dict[str, str] = {}
_INSTANCES: dict[tuple, FrictionLaw] = {}
_ENTRY_POINTS_LOADED = False


def _normal(text: str) -> str:
    return " ".join(str(text).strip().lower().split())


def register(cls: type[FrictionLaw]) -> None:
    """Register a concrete law class under its name and aliases.

    A second class with a name already taken is refused, unless it is the same
    class defined again (a module imported twice, as test runners may do).
    """
    name = cls.name
    key = _normal(name)
    old = _CLASSES.get(key)
    if old is not None and (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
        raise LawDefinitionError(
            f"friction law name {name!r} is taken by {old.__module__}.{old.__qualname__}"
        )
    for alias in (name, *cls.aliases):
        taken = _ALIASES.get(_normal(alias))
        if taken is not None and taken != key:
            raise LawDefinitionError(
                f"alias {alias!r} of law {name!r} is already the name or alias of law {taken!r}"
            )
    _CLASSES[key] = cls
    for alias in (name, *cls.aliases):
        _ALIASES[_normal(alias)] = key
    _forget(key)


def unregister(name: str) -> None:
    """Remove a law and its aliases (for tests that define laws of their own)."""
    key = _ALIASES.get(_normal(name))
    if key is None:
        return
    _CLASSES.pop(key, None)
    for alias in [a for a, k in _ALIASES.items() if k == key]:
        del _ALIASES[alias]
    _forget(key)


def _forget(key: str) -> None:
    for cached in [c for c in _INSTANCES if c[0] == key]:
        del _INSTANCES[cached]


def _load_entry_points() -> None:
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    from importlib.metadata import entry_points

    for ep in entry_points(group="calib.laws"):
        try:
            ep.load()
        except Exception as exc:  # a broken plugin must not break calib
            log.warning("friction-law plugin %s could not be loaded: %s", ep.value, exc)


def law_classes() -> dict[str, type[FrictionLaw]]:
    """Registered law classes by name, in registration order."""
    _load_entry_points()
    return {cls.name: cls for cls in _CLASSES.values()}


def available_laws() -> tuple[str, ...]:
    """Names of every registered law."""
    return tuple(law_classes())


def _instance(key: str, options: tuple) -> FrictionLaw:
    """One instance per law and options: ``get_law("II") is get_law("model 2")``."""
    cached = _INSTANCES.get((key, options))
    if cached is None:
        cached = _INSTANCES[(key, options)] = _CLASSES[key](**dict(options))
    return cached


def get_law(name: str | FrictionLaw, **options: Any) -> FrictionLaw:
    """The friction law called ``name`` (an instance; a law instance is returned as is).

    ``options`` are passed to the law's constructor (e.g. ``states=2`` for the
    dry rate-and-state laws). A key with options, as :attr:`FrictionLaw.key` spells
    it (``"aging-2sv"``), is understood too.
    """
    if not isinstance(name, str) and hasattr(name, "specs"):
        return name  # already a law
    _load_entry_points()
    text = _normal(name)  # type: ignore[arg-type]  # (a law was returned above)
    key = _ALIASES.get(text)
    if key is None:
        for cls_key, cls in _CLASSES.items():
            parsed = cls.parse_key(text) if hasattr(cls, "parse_key") else None
            if parsed is not None:
                key, options = cls_key, {**parsed, **options}
                break
    if key is None:
        names = ", ".join(available_laws())
        from difflib import get_close_matches

        close = get_close_matches(text, list(_ALIASES), n=1)
        hint = f" (did you mean {_CLASSES[_ALIASES[close[0]]].name!r}?)" if close else ""
        raise InputError(f"unknown friction law {str(name)!r}{hint}; available: {names}")
    try:
        return _instance(key, tuple(sorted(options.items())))
    except TypeError as exc:
        raise InputError(f"friction law {name!r}: {exc}") from None
