"""Input normalization shared by every public function.

One matrix normalizer (:func:`as_matrix`), finiteness checks, an SVD rank with an
explicit tolerance, and the checkers of scalar options (:func:`check_int`,
:func:`check_number`, :func:`check_interval`, :func:`check_flag`, :func:`check_choice`,
:func:`check_seed`).
Messages name the argument, what was expected and what was received.

Which error
-----------
The rule of docs/architecture.md ("Errors"): an argument of the wrong *type* (a string,
None, a bool where a number is needed, an array of strings or complex numbers) or a
scalar option *out of range* raises :class:`~coopdiag.errors.ArgumentError`; a numeric
array of the wrong *shape*, or with NaN/inf where finite values are needed, raises
:class:`~coopdiag.errors.DimensionError`.

Rank tolerance
--------------
``svd_rank`` counts singular values above ``tol``. The default,
``max(shape) * eps * s_max`` (the convention of ``numpy.linalg.matrix_rank`` and
MATLAB's ``rank``), is returned with the singular values so a caller can judge the gap.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag.errors import ArgumentError, DimensionError

__all__ = [
    "MAX_COUNT",
    "as_matrix",
    "as_real_array",
    "as_vector",
    "check_choice",
    "check_finite",
    "check_flag",
    "check_int",
    "check_interval",
    "check_number",
    "check_seed",
    "default_rank_tol",
    "svd_rank",
]

FloatArray = NDArray[np.float64]


def _describe(a: Any) -> str:
    arr = np.asarray(a) if not isinstance(a, np.ndarray) else a
    return f"shape {arr.shape}, dtype {arr.dtype}"


def check_finite(a: NDArray[Any], name: str) -> None:
    """Raise :class:`DimensionError` if ``a`` holds NaN or inf.

    Parameters
    ----------
    a : ndarray
        Array to check.
    name : str
        Argument name used in the message.

    Raises
    ------
    DimensionError
        If any entry is not finite; the message gives the first offending index.
    """
    bad = ~np.isfinite(a)
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise DimensionError(
            f"{name}: expected finite values, received {a[idx]!r} at index {idx} "
            f"({int(bad.sum())} non-finite entries in {_describe(a)})"
        )


def _to_float_array(x: ArrayLike, name: str) -> FloatArray:
    """Convert to float64, refusing what would convert silently wrong.

    Strings (even numeric ones), None and complex values are refused with an
    :class:`ArgumentError` (the wrong type): ``np.array(..., float)`` would parse the
    former and drop the imaginary part of the latter. A ragged nesting is a
    :class:`DimensionError` (the wrong shape).
    """
    if isinstance(x, (str, bytes)):
        raise ArgumentError(f"{name}: expected a numeric array, received a string {x!r}; "
                            "pass the numbers themselves")
    if x is None:
        raise ArgumentError(f"{name}: expected a numeric array, received None")
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise DimensionError(
            f"{name}: expected a numeric array, received {type(x).__name__} ({exc})"
        ) from None
    if raw.dtype.kind in "US":
        raise ArgumentError(
            f"{name}: expected a numeric array, received strings ({_describe(raw)}); "
            "pass the numbers themselves"
        )
    if raw.dtype.kind == "O":
        # Ragged or mixed input: refuse anything that is not a real number.
        flat = raw.ravel()
        if any(isinstance(v, (str, bytes, complex)) or v is None for v in flat):
            raise ArgumentError(
                f"{name}: expected real numbers, received strings, None or complex values "
                f"({_describe(raw)})"
            )
    if raw.dtype.kind == "c":
        raise ArgumentError(
            f"{name}: expected real numbers, received complex values ({_describe(raw)}); "
            "pass the real part explicitly if that is what you mean"
        )
    try:
        arr = np.array(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ArgumentError(
            f"{name}: expected a numeric array, received {type(x).__name__} ({exc})"
        ) from None
    return arr


def as_matrix(
    x: ArrayLike,
    name: str,
    *,
    rows: int | None = None,
    cols: int | None = None,
    square: bool = False,
    finite: bool = True,
) -> FloatArray:
    """Return ``x`` as a 2-D float64 array, validated.

    Parameters
    ----------
    x : array_like
        Matrix (2-D). A 1-D input is refused: its orientation is ambiguous.
    name : str
        Argument name used in error messages.
    rows, cols : int, optional
        Required number of rows / columns.
    square : bool
        Require a square matrix.
    finite : bool
        Require finite entries (default True).

    Returns
    -------
    ndarray
        A new float64 array of shape (rows, cols).

    Raises
    ------
    DimensionError
        Wrong number of dimensions, wrong shape, or non-finite input.
    ArgumentError
        Not numbers (strings, None, complex values, objects).
    """
    arr = _to_float_array(x, name)
    if arr.ndim != 2:
        raise DimensionError(f"{name}: expected a 2-D matrix, received {_describe(arr)}")
    r, c = arr.shape
    if rows is not None and r != rows:
        raise DimensionError(f"{name}: expected {rows} rows, received shape {arr.shape}")
    if cols is not None and c != cols:
        raise DimensionError(f"{name}: expected {cols} columns, received shape {arr.shape}")
    if square and r != c:
        raise DimensionError(f"{name}: expected a square matrix, received shape {arr.shape}")
    if r == 0 or c == 0:
        raise DimensionError(f"{name}: expected a non-empty matrix, received shape {arr.shape}")
    if finite:
        check_finite(arr, name)
    return arr


def as_vector(
    x: ArrayLike, name: str, *, size: int | None = None, finite: bool = True
) -> FloatArray:
    """Return ``x`` as a 1-D float64 array, validated.

    Parameters
    ----------
    x : array_like
        Vector; a scalar is refused unless ``size == 1``.
    name : str
        Argument name used in error messages.
    size : int, optional
        Required length.
    finite : bool
        Require finite entries (default True).

    Returns
    -------
    ndarray
        A new float64 array of shape (size,).

    Raises
    ------
    DimensionError
        Wrong number of dimensions, wrong length, or non-finite input.
    ArgumentError
        Not numbers (strings, None, complex values, objects).
    """
    arr = _to_float_array(x, name)
    if arr.ndim == 0 and size == 1:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise DimensionError(f"{name}: expected a 1-D vector, received {_describe(arr)}")
    if size is not None and arr.shape[0] != size:
        raise DimensionError(f"{name}: expected length {size}, received shape {arr.shape}")
    if finite:
        check_finite(arr, name)
    return arr


def default_rank_tol(s: NDArray[np.float64], shape: tuple[int, ...]) -> float:
    """Return the default rank tolerance ``max(shape) * eps * s_max``.

    Parameters
    ----------
    s : ndarray
        Singular values (any order).
    shape : tuple of int
        Shape of the matrix they came from.

    Returns
    -------
    float
        The tolerance; 0.0 for an all-zero matrix.
    """
    smax = float(np.max(s)) if s.size else 0.0
    return max(shape) * float(np.finfo(np.float64).eps) * smax


def svd_rank(a: ArrayLike, tol: float | None = None) -> tuple[int, FloatArray, float]:
    """Numerical rank of a matrix by SVD.

    Parameters
    ----------
    a : array_like
        Matrix (2-D, finite).
    tol : float, optional
        Singular values strictly greater than ``tol`` count. Default
        :func:`default_rank_tol`.

    Returns
    -------
    rank : int
        Number of singular values above ``tol``.
    singular_values : ndarray
        All singular values, descending.
    tol : float
        The tolerance used.

    Raises
    ------
    DimensionError
        If ``a`` is not a finite 2-D matrix.
    ArgumentError
        ``a`` is not numbers; ``tol`` negative or not finite.
    """
    m = as_matrix(a, "a")
    s = np.asarray(np.linalg.svd(m, compute_uv=False), dtype=np.float64)
    tol = default_rank_tol(s, m.shape) if tol is None else check_number(tol, "tol", low=0.0)
    return int(np.sum(s > tol)), s, float(tol)


def as_real_array(x: ArrayLike, name: str) -> FloatArray:
    """``x`` as a float64 array of any shape; strings and complex values are refused.

    Raises
    ------
    ArgumentError
        If ``x`` is not numbers (strings, None, complex values, objects).
    DimensionError
        A ragged nesting.
    """
    return _to_float_array(x, name)


# ---------------------------------------------------------------------- scalar options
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
    return check_int(value, name, low=0, high=MAX_SEED)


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


#: Deepest nesting of tables/arrays a configuration file may have (a scenario needs 4).
MAX_TOML_DEPTH = 32
#: Largest configuration file (scenario, team) :func:`read_config_text` reads (bytes).
MAX_CONFIG_BYTES = 8 * 2**20


def read_config_text(path: str | os.PathLike[str], what: str,
                     limit: int | None = None) -> str:
    """The UTF-8 text of the configuration file ``path`` (a scenario or a team file).

    The one reader of user configuration files. Only a regular file is read (a device
    such as ``/dev/zero``, a pipe or a socket is refused without reading it: its size is
    unknown and it may never end; the file is opened non-blocking, so a FIFO without a
    writer does not hang), and never more than ``limit + 1`` bytes, whatever ``stat``
    says.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is, for messages ("scenario", "team").
    limit : int, optional
        Largest size in bytes; default :data:`MAX_CONFIG_BYTES`.

    Returns
    -------
    str
        The text, a leading byte-order mark kept (:func:`parse_toml` strips it).

    Raises
    ------
    ScenarioError
        Missing, unreadable, not a regular file, too large, binary (NUL bytes) or not
        UTF-8; one line naming the file and the fix.
    """
    import stat

    from coopdiag.errors import ScenarioError

    p = Path(path)
    cap = MAX_CONFIG_BYTES if limit is None else int(limit)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except IsADirectoryError:
        raise ScenarioError(f"{p}: is a directory, expected a {what} TOML file") from None
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read the {what} file ({exc.strerror})") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise ScenarioError(f"{p}: is a directory, expected a {what} TOML file")
        if not stat.S_ISREG(mode):
            kind = ("a character device" if stat.S_ISCHR(mode) else "a block device"
                    if stat.S_ISBLK(mode) else "a pipe" if stat.S_ISFIFO(mode) else
                    "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
            raise ScenarioError(f"{p}: is {kind}, not a regular file; give the {what} as a "
                                "TOML file saved on disk")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            raw = fh.read(cap + 1)
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read the {what} file ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(raw) > cap:
        raise ScenarioError(f"{p}: more than {cap:,} bytes; a {what} file is at most "
                            f"{cap:,} bytes")
    if b"\x00" in raw:
        raise ScenarioError(f"{p}: a binary file (NUL bytes), expected TOML text")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text (byte {exc.start}); save the file as "
                            "UTF-8") from None


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """Parse configuration TOML ``text`` of file ``where``, with clear errors.

    A leading UTF-8 byte-order mark is accepted (stripped). Nesting deeper than
    :data:`MAX_TOML_DEPTH` (e.g. a ``[a.a.a...]`` header of 1000 parts) is refused before
    any validation walks it.

    Raises
    ------
    ScenarioError
        If the text is not TOML or is nested too deeply.
    """
    import tomllib

    from coopdiag.errors import ScenarioError

    try:
        data = tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML: {exc}") from None
    except RecursionError:
        data = None
    stack: list[tuple[Any, int]] = [(data, 1)]
    while data is not None and stack:
        node, depth = stack.pop()
        if depth > MAX_TOML_DEPTH:
            data = None
            break
        children = node.values() if isinstance(node, dict) else node if isinstance(
            node, list) else ()
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: nested too deeply (tables or arrays more than "
                            f"{MAX_TOML_DEPTH} levels deep); a scenario needs at most 4")
    return data
