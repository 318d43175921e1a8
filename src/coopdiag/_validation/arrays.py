"""Arrays: one matrix normalizer (:func:`as_matrix`), vectors, finiteness checks, and an
SVD rank with an explicit tolerance (the rules: :mod:`coopdiag._validation`)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopdiag._validation.options import check_number
from coopdiag.errors import ArgumentError, DimensionError

__all__ = [
    "as_matrix",
    "as_real_array",
    "as_vector",
    "check_finite",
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
