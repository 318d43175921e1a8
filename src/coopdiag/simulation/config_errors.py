"""One line per problem: pydantic's validation errors as the scenario's messages say them.

:func:`format_validation_error` turns a :class:`pydantic.ValidationError` of a
configuration model (:class:`~coopdiag.simulation.config_model.ConfigModel`) into the text
of a :class:`~coopdiag.errors.ScenarioError`: the field, the value received written as
TOML writes it, and what is allowed (for an unknown key, the allowed keys).
"""

from __future__ import annotations

import json
import re
from typing import Any, Literal, get_args, get_origin

from pydantic import BaseModel, ValidationError

__all__ = ["format_validation_error", "short_value"]


def _walk(loc: tuple[int | str, ...], root: type[BaseModel]
          ) -> tuple[type[BaseModel] | None, list[int | str]]:
    """The model whose field set applies at ``loc`` (for 'allowed keys'), and ``loc``
    without the tags pydantic puts in it for a tagged union (``robots.0.reference.circle``
    is the key ``robots.0.reference``)."""
    model: Any = root
    tags: dict[str, type[BaseModel]] = {}
    shown: list[int | str] = []
    for i, part in enumerate(loc):
        if isinstance(part, int):
            shown.append(part)
            continue
        if part in tags:
            model, tags = tags[part], {}
            continue
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None, shown + list(loc[i:])
        field = model.model_fields.get(part)
        shown.append(part)
        if field is None:
            return model, shown + list(loc[i + 1:])
        members = _models_in(field.annotation)
        model = members[0] if members else None
        tags = _tagged(members, field.discriminator)
    return (model if isinstance(model, type) and issubclass(model, BaseModel) else None), shown


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The models of an annotation (itself, or the members of a union or a list), in order."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for a in get_args(annotation):
        out += _models_in(a)
    if not out:
        meta = get_origin(annotation)
        if meta is not None and isinstance(meta, type) and issubclass(meta, BaseModel):
            out.append(meta)
    return out


def _tagged(members: list[type[BaseModel]], discriminator: Any) -> dict[str, type[BaseModel]]:
    """The members of a tagged union by their tag (``kind = "circle"``); empty if untagged."""
    if not isinstance(discriminator, str) or len(members) < 2:
        return {}
    out: dict[str, type[BaseModel]] = {}
    for m in members:
        field = m.model_fields.get(discriminator)
        if field is not None and get_origin(field.annotation) is Literal:
            out.update((str(tag), m) for tag in get_args(field.annotation))
    return out


def _as_toml(value: Any) -> str:
    """A received value written as TOML writes it (``true``, ``"text"``, ``[1, 2]``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_as_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_as_toml(v)}" for k, v in value.items()) + "}"
    return repr(value)


def short_value(value: Any) -> str:
    """The received value as the user wrote it (in TOML), shortened."""
    text = _as_toml(value)
    return text if len(text) <= 60 else text[:57] + "..."


#: Location parts pydantic adds for the members of a union (``constrained-float``,
#: ``literal['nominal']``, ``list[...]``, ``function-after[...]``, ``float`` ...): not keys.
_UNION_TAG = re.compile(r"^(constrained-\w+|function-\w+\[.*\]|(literal|list|dict|tuple|set|"
                        r"nullable|json-or-python|tagged-union)\[.*\]|float|int|str|bool|"
                        r"bytes|none|list|dict)$")


def _merge_union_errors(errors: list[Any]) -> list[Any]:
    """One error per key and value where pydantic reports one per member of a union.

    ``threshold = true`` fails both ``float`` and ``"nominal"``: one problem, "input
    should be a valid number or 'nominal'", at ``diagnosis.threshold`` (not at
    ``diagnosis.threshold.constrained-float`` and ``...literal['nominal']``).
    """
    out: list[Any] = []
    where: dict[tuple[Any, ...], int] = {}
    for err in errors:
        loc = tuple(err.get("loc", ()))
        clean = tuple(p for p in loc if not (isinstance(p, str) and _UNION_TAG.search(p)))
        if clean == loc:
            out.append(err)
            continue
        key = (clean, repr(err.get("input")))
        msg = str(err.get("msg", ""))
        if key in where:
            prev = out[where[key]]
            extra = msg.removeprefix("Input should be ").removeprefix("input should be ")
            if extra not in prev["msg"]:
                prev["msg"] = f"{prev['msg']} or {extra}"
            continue
        where[key] = len(out)
        out.append({**err, "loc": clean, "msg": msg})
    for err in out:  # "a, b or c" rather than "a or b or c"
        parts = str(err.get("msg", "")).split(" or ")
        if len(parts) > 2:
            err["msg"] = ", ".join(parts[:-1]) + " or " + parts[-1]
    return out


def format_validation_error(exc: ValidationError, source: str = "scenario", *,
                            root: type[BaseModel] | None = None) -> str:
    """Turn a pydantic error into one line per problem: field, value, what is allowed.

    Parameters
    ----------
    exc : pydantic.ValidationError
    source : str
        Name of the file or object validated (first line of the message).
    root : pydantic model class, optional
        The model validated (for the allowed keys of an unknown key); default
        :class:`Scenario`.

    Returns
    -------
    str
        ``"<source>: N problem(s)"`` followed by one indented line per problem.
    """
    if root is None:  # the default: a scenario (imported here: the scenario imports this)
        from coopdiag.simulation.scenario import Scenario

        root = Scenario
    lines: list[str] = []
    for err in _merge_union_errors(list(exc.errors(include_url=False))):
        loc = tuple(err.get("loc", ()))
        shown = ".".join(str(p) for p in _walk(loc, root)[1])
        kind = err.get("type", "")
        value = err.get("input")
        msg = str(err.get("msg", ""))
        if kind == "extra_forbidden":
            model = _walk(loc[:-1], root)[0]
            allowed = ", ".join(model.model_fields) if model is not None else "?"
            lines.append(
                f"{shown}: unknown key (value {short_value(value)}); allowed keys: {allowed}")
        elif kind == "missing":
            lines.append(f"{shown}: missing — this key is required")
        elif kind == "value_error":
            text = msg.removeprefix("Value error, ")
            for part in text.split("\n"):
                if ":" in part and part.split(":", 1)[0].count(" ") == 0:
                    lines.append(part)
                else:
                    lines.append(f"{shown or '(scenario)'}: {short_value(value)} — {part}")
        else:
            # pydantic quotes allowed strings the Python way ('nominal'); TOML's is "nominal"
            msg = re.sub(r"'([\w.\-]*)'", r'"\1"', msg)
            msg = msg[:1].lower() + msg[1:]
            lines.append(f"{shown or '(scenario)'}: {short_value(value)} — {msg}")
    n = len(lines)
    head = f"{source}: {n} problem{'s' if n != 1 else ''}"
    return head + "".join(f"\n  {line}" for line in lines)

