"""The one coercer of configuration values: TOML values (or ``--set`` values) to checked Python values.

Both the scene schema (:mod:`diffsph.scenes.schema`) and the fit-config registry
(:mod:`diffsph.fit.config`) describe a key by a *kind*; :func:`coerce` turns a raw value into that kind
or raises :class:`~diffsph.base.errors.ConfigError` with one line naming the key:

==================  ======================================================================
kind                accepted
==================  ======================================================================
``float``           an int or float (not a bool), **finite**
``int``             an int, or a float with an integral value up to 2^53 (not a bool)
``bool``            true / false
``str``             a string (one of ``choices`` when given)
``floats``          a list of finite numbers (non-empty when ``nonempty``)
``float_or_floats`` a finite number, or a non-empty list of finite numbers
``strs``            a list of strings
``zones``           a list of ``[x0, x1, factor]`` triples (finite x0, x1; integral factor)
==================  ======================================================================

Non-finite numbers (``inf``, ``nan``, which TOML can spell) are refused everywhere: no setting of
diffsph means infinity, and a NaN passes every ``> 0`` check. ``check(value)`` returns an error text
or None and runs after the conversion. ``aliases`` maps an old spelling of a ``str`` choice to its
name (``{"membrane": "rupture"}``): the value is replaced before the choices are checked, so every
later reader sees one vocabulary.
"""
from __future__ import annotations

import math
from typing import Any, Callable, Optional

from .errors import ConfigError

__all__ = ["coerce", "KINDS"]

KINDS = ("float", "int", "bool", "str", "floats", "float_or_floats", "strs", "zones")


def _isnum(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite_float(v, label: str, what: str = "must be finite") -> float:
    f = float(v)
    if not math.isfinite(f):
        raise ConfigError(f"{label} {what}, got {v!r}")
    return f


def coerce(kind: str, value, label: str, *, choices: Optional[tuple] = None,
           check: Optional[Callable[[Any], Optional[str]]] = None, nonempty: bool = False,
           aliases: Optional[dict] = None):
    """``value`` as ``kind`` (module docstring); errors read ``"<label> must be ..."``."""
    if kind == "float":
        if not _isnum(value):
            raise ConfigError(f"{label} must be a number, got {value!r}")
        value = _finite_float(value, label, "must be a finite number")
    elif kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer() and abs(value) <= 2**53:
                value = int(value)
            else:
                raise ConfigError(f"{label} must be an integer, got {value!r}")
    elif kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{label} must be true or false, got {value!r}")
    elif kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{label} must be a string, got {value!r}")
        value = (aliases or {}).get(value, value)
        if choices and value not in choices:
            raise ConfigError(f"{label} = {value!r} is not one of {', '.join(choices)}")
    elif kind in ("floats", "float_or_floats"):
        if kind == "float_or_floats" and _isnum(value):
            value = _finite_float(value, label)
        else:
            if not isinstance(value, list) or not all(_isnum(v) for v in value) or (
                    (nonempty or kind == "float_or_floats") and not value):
                head = "a number or a " if kind == "float_or_floats" else "a "
                empty = "non-empty " if (nonempty or kind == "float_or_floats") else ""
                raise ConfigError(f"{label} must be {head}{empty}list of numbers, got {value!r}")
            value = [float(v) for v in value]
            if not all(math.isfinite(v) for v in value):
                raise ConfigError(f"{label} must be finite numbers, got {value!r}")
    elif kind == "strs":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{label} must be a list of strings, got {value!r}")
        value = list(value)
    elif kind == "zones":
        if not isinstance(value, list) or not all(isinstance(z, list) and len(z) == 3 for z in value):
            raise ConfigError(f"{label} must be a list of [x0, x1, factor] triples")
        out = []
        for a, b, c in value:
            if not (_isnum(a) and _isnum(b) and _isnum(c)) or not (isinstance(c, int) or float(c).is_integer()):
                raise ConfigError(f"{label} must be a list of [x0, x1, factor] triples of numbers "
                                  f"(factor an integer), got {[a, b, c]!r}")
            out.append([_finite_float(a, label), _finite_float(b, label), int(c)])
        value = out
    else:
        raise ValueError(f"unknown value kind {kind!r} (one of {', '.join(KINDS)})")
    if check is not None:
        msg = check(value)
        if msg:
            raise ConfigError(f"{label} = {value!r} {msg}")
    return value
