"""The base of every configuration model and the field types of the scenario's tables.

:class:`ConfigModel` is what the scenario tables (:mod:`coopdiag.simulation.scenario` and
its sections) and the team-file tables (:mod:`coopdiag.logs.team`) derive from: frozen,
unknown keys refused, strict, and every problem of an invalid model reported at once in
a :class:`~coopdiag.errors.ScenarioError` (:mod:`coopdiag.simulation.config_errors`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Literal, Self

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from coopdiag.errors import ScenarioError
from coopdiag.models.registry import choices_text
from coopdiag.simulation.config_errors import format_validation_error

__all__ = [
    "XY", "ConfigModel", "Finite", "NonNeg", "Point", "Pos", "Prob", "ScenarioTable", "one_of",
]


Point = tuple[float, float]


def _list_to_tuple(v: Any) -> Any:
    # TOML has arrays, not tuples: strict mode takes a list for a fixed-length pair.
    return tuple(v) if isinstance(v, list) else v


NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Prob = Annotated[float, Field(ge=0.0, lt=1.0, allow_inf_nan=False)]
XY = Annotated[tuple[Finite, Finite], BeforeValidator(_list_to_tuple)]


class ConfigModel(BaseModel):
    """Base of every configuration model (scenario tables, team-file tables).

    Frozen, unknown keys refused, strict (``"0.01"`` is not a float and ``"yes"`` not a
    bool; an int is still a float). Built directly (``SensorConfig(outputs="gps")``) or
    by :meth:`model_validate`, an invalid model raises
    :class:`~coopdiag.errors.ScenarioError` with the one-line-per-problem message of
    :func:`format_validation_error` (headed by the class name), never pydantic's
    ``ValidationError``. :meth:`from_dict` names the source instead (a file path).
    """

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    def __init__(self, /, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise ScenarioError(format_validation_error(
                exc, type(self).__name__, root=type(self))) from None

    # Not a "custom" __init__ for pydantic: nested models are still validated by
    # pydantic-core (their errors gathered into the outer one), as for BaseModel.
    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]

    @classmethod
    def model_validate(cls, obj: Any, *, strict: bool | None = None,
                       extra: Literal["allow", "ignore", "forbid"] | None = None,
                       from_attributes: bool | None = None, context: Any | None = None,
                       by_alias: bool | None = None, by_name: bool | None = None,
                       ) -> Self:
        """Validate ``obj``; an invalid one raises :class:`ScenarioError` (class name)."""
        return cls.validated(obj, cls.__name__, strict=strict, extra=extra,
                             from_attributes=from_attributes, context=context,
                             by_alias=by_alias, by_name=by_name)

    @classmethod
    def validated(cls, data: Any, source: str, **options: Any) -> Self:
        """Validate ``data`` (a mapping: a parsed TOML table) into this model.

        Parameters
        ----------
        data : mapping
            The table.
        source : str
            Name of the file or object, the first line of the message.
        **options
            Passed to pydantic's ``model_validate``.

        Raises
        ------
        ScenarioError
            One line per problem: field, value received, what is allowed.
        """
        if isinstance(data, Mapping) and not isinstance(data, dict):
            data = dict(data)
        try:
            return super().model_validate(data, **options)
        except ValidationError as exc:
            raise ScenarioError(format_validation_error(exc, source, root=cls)) from None




class ScenarioTable(ConfigModel):
    """The scenario's tables."""


def one_of(value: str, names: tuple[str, ...], what: str) -> str:
    """``value`` if it is one of ``names`` (a field validator's check of a registry name).

    Raises
    ------
    ValueError
        ``should be "a", "b" or "c" (<what>)``: pydantic reports it as the field's problem.
    """
    if value not in names:
        raise ValueError(f"should be {choices_text(names)} ({what})")
    return value
