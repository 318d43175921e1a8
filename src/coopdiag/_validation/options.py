"""Scalar options: the checkers of counts, numbers, intervals, seeds, flags and choices,
each raising :class:`~coopdiag.errors.ArgumentError` naming the option, what was expected
and what was received (the rules: :mod:`coopdiag._validation`)."""

from __future__ import annotations

import math

import numpy as np

from coopdiag.errors import ArgumentError

__all__ = [
    "MAX_COUNT",
    "MAX_SEED",
    "check_choice",
    "check_flag",
    "check_int",
    "check_interval",
    "check_number",
    "check_seed",
]

#: Largest count option (iterations, restarts, ...): the kernels count in 32-bit integers.
MAX_COUNT = 2**31 - 1
#: Largest seed: seeds are 64-bit unsigned integers.
MAX_SEED = 2**64 - 1


def _received(value: object) -> str:
    """``'1e-3' (a str)``: the value and, for a surprising type, the type."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    if isinstance(value, (bool, np.bool_)):
        return f"{text} (a bool)"
    if isinstance(value, (int, float, np.integer, np.floating)):
        return text
    hint = ""
    if isinstance(value, str):
        try:
            float(value)
            hint = f"; pass the number itself, {value.strip()}, not a string"
        except ValueError:
            pass
    return f"{text} (a {type(value).__name__}){hint}"


def _interval(low: float | None, high: float | None, low_open: bool,
              high_open: bool) -> str:
    def num(x: float) -> str:
        return str(int(x)) if float(x).is_integer() and abs(x) < 1e16 else f"{x:g}"

    parts = []
    if low is not None and low != -np.inf:
        parts.append(f"{'>' if low_open else '>='} {num(low)}")
    if high is not None and high != np.inf:
        parts.append(f"{'<' if high_open else '<='} {num(high)}")
    return " and ".join(parts)


def check_number(value: object, name: str, *, low: float | None = None,
                 high: float | None = None, low_open: bool = False,
                 high_open: bool = False, finite: bool = True) -> float:
    """``value`` as a float: a real number (not a bool, not a string) within the bounds.

    Parameters
    ----------
    value : object
        The option value.
    name : str
        Option name used in the message (e.g. ``"tol"``, ``"EngineOptions.pair_margin"``).
    low, high : float, optional
        Bounds; ``low_open`` / ``high_open`` make them strict.
    finite : bool
        Refuse NaN and +-inf (default True). NaN is always refused.

    Returns
    -------
    float

    Raises
    ------
    ArgumentError
        Not a real number, not finite, or out of bounds; the message names ``name``,
        the accepted range and the value received.
    """
    def fail() -> ArgumentError:
        rng = _interval(low, high, low_open, high_open)
        what = f"a {'finite ' if finite else ''}number" + (f" {rng}" if rng else "")
        return ArgumentError(f"{name}: expected {what}, received {_received(value)}")

    if type(value) is not float and (isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating))):
        raise fail()
    try:
        v = float(value)
    except OverflowError:  # an int beyond float range
        raise fail() from None
    bad = v != v or (finite and (v == math.inf or v == -math.inf))
    if low is not None:
        bad = bad or (v <= low if low_open else v < low)
    if high is not None:
        bad = bad or (v >= high if high_open else v > high)
    if bad:
        raise fail()
    return v


def check_interval(value: object, name: str, *, low: float | None = None,
                   high: float | None = None, low_open: bool = False,
                   high_open: bool = False) -> tuple[float, float]:
    """``value`` as ``(lo, hi)``: two finite numbers within the bounds, ``lo <= hi``.

    Raises
    ------
    ArgumentError
        Not a pair (a string, one number, three numbers), an entry that is not a real
        number or out of bounds, or ``lo > hi``; the message names ``name``.
    """
    rng = _interval(low, high, low_open, high_open)
    what = "a pair (low, high) of finite numbers" + (f" {rng}" if rng else "")
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ArgumentError(f"{name}: expected {what}, received {_received(value)}")
    lo, hi = (check_number(v, f"{name}[{i}]", low=low, high=high, low_open=low_open,
                           high_open=high_open) for i, v in enumerate(value))
    if lo > hi:
        raise ArgumentError(f"{name}: expected low <= high, received {tuple(value)!r}; "
                            "swap them")
    return lo, hi


def check_int(value: object, name: str, *, low: int | None = None,
              high: int | None = MAX_COUNT) -> int:
    """``value`` as an int: an integer (not a bool, not a float, not a string) in bounds.

    Parameters
    ----------
    value : object
        The option value (``int`` or a numpy integer).
    name : str
        Option name used in the message.
    low, high : int, optional
        Inclusive bounds; ``high`` defaults to :data:`MAX_COUNT`.

    Returns
    -------
    int

    Raises
    ------
    ArgumentError
        Not an integer (``True``, ``2.0``, ``"3"`` are refused) or out of bounds.
    """
    def fail() -> ArgumentError:
        # the default upper bound is named only when it is the problem
        shown = None if high == MAX_COUNT and not too_big else high
        rng = _interval(low, shown, False, False)
        what = "an integer" + (f" {rng}" if rng else "")
        return ArgumentError(f"{name}: expected {what}, received {_received(value)}")

    too_big = False
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise fail()
    v = int(value)
    too_big = high is not None and v > high
    if too_big or (low is not None and v < low):
        raise fail()
    return v


def check_seed(value: object, name: str = "seed") -> int:
    """A seed: an integer in ``[0, 2**64 - 1]`` (:data:`MAX_SEED`), refused otherwise.

    Raises
    ------
    ArgumentError
        Not an integer (a bool, a float, a string) or outside ``[0, 2**64 - 1]``.
    """
    try:
        return check_int(value, name, low=0, high=MAX_SEED)
    except ArgumentError:  # name the range as a person writes it, not 1.84467e+19
        raise ArgumentError(f"{name}: expected an integer in 0..2^64-1, received "
                            f"{_received(value)}") from None


def check_flag(value: object, name: str) -> bool:
    """``value`` as a bool: only ``True`` or ``False`` (``"no"``, ``0``, ``None`` refused).

    Raises
    ------
    ArgumentError
        Anything that is not a bool (numpy's ``bool_`` is accepted).
    """
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentError(f"{name}: expected True or False, received {_received(value)}")
    return bool(value)


def check_choice(value: object, name: str, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of the names ``choices``, else an :class:`ArgumentError`.

    The message lists the choices the Python way (``'a', 'b' or 'c'``).
    """
    if not isinstance(value, str) or value not in choices:
        listed = (repr(choices[0]) if len(choices) == 1 else
                  ", ".join(repr(c) for c in choices[:-1]) + f" or {choices[-1]!r}")
        raise ArgumentError(f"{name}: expected {listed}, received {_received(value)}")
    return value
