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

The checkers live by job in :mod:`~coopdiag._validation.arrays` (matrices, vectors,
finiteness, rank), :mod:`~coopdiag._validation.options` (scalar options) and
:mod:`~coopdiag._validation.config_files` (reading a configuration file); every name is
re-exported here.
"""

from __future__ import annotations

from coopdiag._validation.arrays import (
    as_matrix,
    as_real_array,
    as_vector,
    check_finite,
    default_rank_tol,
    svd_rank,
)
from coopdiag._validation.config_files import MAX_CONFIG_BYTES as MAX_CONFIG_BYTES
from coopdiag._validation.config_files import MAX_TOML_DEPTH as MAX_TOML_DEPTH
from coopdiag._validation.config_files import parse_toml as parse_toml
from coopdiag._validation.config_files import read_config_text as read_config_text
from coopdiag._validation.options import (
    MAX_COUNT,
    check_choice,
    check_flag,
    check_int,
    check_interval,
    check_number,
    check_seed,
)
from coopdiag._validation.options import MAX_SEED as MAX_SEED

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
