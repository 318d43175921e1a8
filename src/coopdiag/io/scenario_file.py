"""Scenario files: TOML text from a (validated) scenario, for provenance and round trips.

Reading TOML uses the standard library's :mod:`tomllib` (in ``Scenario.from_toml``); the
standard library has no TOML *writer*, so :func:`dumps_toml` writes the subset that scenario
dumps use: tables, arrays of tables, strings, booleans, integers, floats (including
``inf``/``nan``) and (nested) arrays. ``None`` values are left out (TOML has no null; the
scenario's optional fields default to ``None``), so ``tomllib.loads(dumps_toml(d))`` equals
``d`` without its ``None`` entries. The text written into ``results.nc`` and ``report.html``
is :func:`scenario_to_toml` of the scenario the run actually used (after any override).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from coopdiag.simulation.scenario import Scenario

__all__ = ["dumps_toml", "scenario_to_toml"]

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def _string(s: str) -> str:
    out = []
    for ch in s:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _key(k: object) -> str:
    if not isinstance(k, str):
        raise TypeError(f"TOML keys must be strings, received {k!r} ({type(k).__name__})")
    return k if _BARE_KEY.fullmatch(k) else _string(k)


def _plain(v: Any) -> Any:
    """Convert numpy scalars/arrays and tuples to plain Python values."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _is_table(v: Any) -> bool:
    return isinstance(v, Mapping)


def _is_table_array(v: Any) -> bool:
    v = _plain(v)
    return (
        isinstance(v, Sequence)
        and not isinstance(v, (str, bytes))
        and len(v) > 0
        and all(_is_table(x) for x in v)
    )


def _value(v: Any) -> str:
    v = _plain(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, Mapping):
        items = [f"{_key(k)} = {_value(x)}" for k, x in v.items() if x is not None]
        return "{ " + ", ".join(items) + " }" if items else "{}"
    if isinstance(v, Sequence) and not isinstance(v, bytes):
        return "[" + ", ".join(_value(x) for x in v if x is not None) + "]"
    raise TypeError(f"cannot write a value of type {type(v).__name__} to TOML: {v!r}")


def _emit_table(path: list[str], table: Mapping[str, Any], lines: list[str]) -> None:
    simple: list[tuple[str, Any]] = []
    nested: list[tuple[str, Any]] = []
    for k, v in table.items():
        if v is None:
            continue
        v = _plain(v)
        if _is_table(v) or _is_table_array(v):
            nested.append((k, v))
        else:
            simple.append((k, v))
    for k, v in simple:
        lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in nested:
        sub = [*path, _key(k)]
        header = ".".join(sub)
        if _is_table(v):
            lines.append("")
            lines.append(f"[{header}]")
            _emit_table(sub, v, lines)
        else:
            for item in v:
                lines.append("")
                lines.append(f"[[{header}]]")
                _emit_table(sub, item, lines)


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Serialize a nested mapping to TOML text.

    Parameters
    ----------
    data : mapping
        String keys; values are mappings (tables), lists of mappings (arrays of tables),
        str, bool, int, float, numpy scalars/arrays, lists/tuples of those, or ``None``
        (left out).

    Returns
    -------
    str
        TOML 1.0 text that :func:`tomllib.loads` reads back to ``data`` (minus ``None``).

    Raises
    ------
    TypeError
        If a key is not a string or a value has no TOML representation.
    """
    if not isinstance(data, Mapping):
        raise TypeError(f"data: expected a mapping, received {type(data).__name__}")
    lines: list[str] = []
    _emit_table([], data, lines)
    text = "\n".join(lines).lstrip("\n")
    return text + "\n"


def scenario_to_toml(scenario: Scenario) -> str:
    """Return the TOML text of a scenario (its pydantic ``model_dump``).

    Parameters
    ----------
    scenario : Scenario
        A validated :class:`coopdiag.simulation.Scenario` (anything with
        ``model_dump(mode="json")``).

    Returns
    -------
    str
        TOML text with the scenario's tables (docs/outputs.md).

    Raises
    ------
    TypeError
        If ``scenario`` has no ``model_dump``.
    """
    dump = getattr(scenario, "model_dump", None)
    if dump is None:
        raise TypeError(
            f"scenario: expected a Scenario (pydantic model), received {type(scenario).__name__}"
        )
    return dumps_toml(dump(mode="python"))
