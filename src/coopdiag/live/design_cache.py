"""An on-disk cache of the agents' observer designs (docs/live.md, "Start-up").

Every agent process designs its robot's UIO + FAFE (:func:`coopdiag.logs.pipeline.
design_for`: an LMI solved with cvxpy, ~1 s of CPU plus cvxpy's import); 20 agents
starting together on 2 cores spent ~20 s on it. ``coopdiag live`` (and the benchmark)
design each distinct robot model once, in the parent, and store the result here; the
agents load it.

What is stored: the design's online matrices (:class:`~coopdiag.observers.form.
OnlineForm`, all an agent runs) and the learning rate ``Psi``, as a NumPy ``.npz`` written
atomically (:func:`coopdiag.io.atomic.atomic_write_bytes`), read with
``allow_pickle=False``. The file name is the SHA-256 of the design's inputs (model class
and parameters, the team file's ``[observer]`` table) and of the source of the modules
that compute it and of the model's classes (wherever they are defined), so a changed
design algorithm never reuses an old file. On load the file is validated: the same key
inside, every matrix present, float64, finite and of the shapes the model implies, and a
SHA-256 of the contents that matches. A file that fails any check (corrupt, truncated,
foreign, another version) is ignored with a warning and rebuilt.

Location: ``$COOPDIAG_CACHE_DIR/designs`` (default ``$XDG_CACHE_HOME/coopdiag`` or
``~/.cache/coopdiag``); ``COOPDIAG_CACHE_DIR=off`` disables the cache.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from coopdiag.models.robot import RobotModel, model_key

if TYPE_CHECKING:
    from coopdiag.logs.team import TeamConfig
    from coopdiag.observers.form import ObserverDesign, OnlineForm

__all__ = ["cache_dir", "design_key", "load_or_build", "prepare"]

FloatArray = NDArray[np.float64]
_FORMAT = "coopdiag-design-cache-1"
#: the OnlineForm matrices stored (all float64), in this order
_MATRICES = ("C", "Ly", "M", "Py0", "Py1", "N0", "Nc", "Ns", "G0", "Gc", "Gs", "F0", "F1",
             "F2")
#: modules whose source decides the design (their bytes enter the key)
_SOURCES = ("coopdiag.logs.observers", "coopdiag.observers.robot",
            "coopdiag.observers.robot_structure", "coopdiag.observers.lmi",
            "coopdiag.observers.fafe", "coopdiag.observers.uio",
            "coopdiag.observers.uio_conditions", "coopdiag.observers.form",
            "coopdiag.models.omni3", "coopdiag.models.unicycle", "coopdiag.models.kinematic")


def cache_dir() -> Path | None:
    """Where designs are cached, or None when ``COOPDIAG_CACHE_DIR=off``."""
    env = os.environ.get("COOPDIAG_CACHE_DIR")
    if env == "off":
        return None
    if env:
        return Path(env) / "designs"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "coopdiag" / "designs"


def _source_digest(model: RobotModel) -> str:
    """SHA-256 of the design modules' source and of the modules of the model's classes.

    The model's own classes (its MRO, e.g. a kind registered from outside
    ``coopdiag.models``) enter too: an edited model never reuses an old design.
    """
    import importlib.util

    own = {c.__module__ for c in type(model).__mro__ if c.__module__ not in ("builtins",)}
    h = hashlib.sha256()
    for name in (*_SOURCES, *sorted(own - set(_SOURCES))):
        spec = importlib.util.find_spec(name)
        origin = None if spec is None else spec.origin
        h.update(name.encode())
        if origin and os.path.isfile(origin):
            h.update(Path(origin).read_bytes())
    return h.hexdigest()


def design_key(model: RobotModel, team: TeamConfig) -> str:
    """SHA-256 (hex) of the design's inputs and of the code that computes it."""
    from coopdiag._version import __version__

    text = json.dumps([_FORMAT, __version__, *model_key(model),
                       team.observer.model_dump_json(), _source_digest(model)])
    return hashlib.sha256(text.encode()).hexdigest()


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str(a.dtype).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _pack(key: str, form: OnlineForm, Psi: FloatArray) -> bytes:
    arrays: dict[str, np.ndarray] = {}
    for name in _MATRICES:
        v = getattr(form, name)
        if v is not None:
            arrays[name] = np.asarray(v, dtype=np.float64)
    arrays["Psi"] = np.asarray(Psi, dtype=np.float64)
    arrays["scalars"] = np.array([float(form.sigma), float(form.kappa)])
    arrays["outputs"] = np.array([-1 if form.phi_output is None else int(form.phi_output),
                                  -1 if form.phidot_output is None else int(form.phidot_output)],
                                 dtype=np.int64)
    arrays["key"] = np.array(key)
    arrays["format"] = np.array(_FORMAT)
    arrays["sha256"] = np.array(_digest(arrays))
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def _check_shapes(a: dict[str, np.ndarray], model: RobotModel) -> str | None:
    n = int(model.n_states)
    m = int(model.n_inputs)
    C, M = a.get("C"), a.get("M")
    if C is None or M is None or C.ndim != 2 or M.shape != (n, n) or C.shape[1] != n:
        return f"C/M do not fit a model with {n} states"
    p = C.shape[0]
    want = {"Ly": (n, p), "Py0": (n, p), "Py1": (n, p), "N0": (n, m), "Nc": (n, m),
            "Ns": (n, m), "G0": (n, m), "Gc": (n, m), "Gs": (n, m), "F0": (m, p),
            "F1": (m, p), "F2": (m, p), "Psi": (m, m)}
    for k, shape in want.items():
        if k in a and a[k].shape != shape:
            return f"{k} has shape {a[k].shape}, expected {shape}"
    for k in ("Ly", "Py0", "N0", "G0", "F0", "Psi"):
        if k not in a:
            return f"{k} is missing"
    return None


def _unpack(data: dict[str, np.ndarray], key: str, model: RobotModel
            ) -> tuple[ObserverDesign, FloatArray]:
    """The (FormDesign, Psi) of a loaded file; ValueError naming the first failed check."""
    from coopdiag.agents.diagnoser import FormDesign
    from coopdiag.observers.form import OnlineForm

    if str(data.get("format", "")) != _FORMAT:
        raise ValueError("not a design cache file of this version")
    if str(data.get("key", "")) != key:
        raise ValueError("its key is not this design's (a foreign or renamed file)")
    body = {k: v for k, v in data.items() if k != "sha256"}
    if str(data.get("sha256", "")) != _digest(body):
        raise ValueError("its contents do not match their SHA-256 (corrupt)")
    num = {k: v for k, v in body.items() if k not in ("key", "format")}
    for k, v in num.items():
        if k == "outputs":
            continue
        if v.dtype != np.float64 or not np.all(np.isfinite(v)):
            raise ValueError(f"{k} is not finite float64")
    why = _check_shapes(num, model)
    if why:
        raise ValueError(why)
    out = num.get("outputs")
    sc = num.get("scalars")
    if out is None or out.shape != (2,) or sc is None or sc.shape != (2,):
        raise ValueError("scalars/outputs missing")
    p = num["C"].shape[0]
    if not all(-1 <= int(o) < p for o in out):
        raise ValueError("output indices out of range")
    mats: dict[str, Any] = {k: num.get(k) for k in _MATRICES}
    form = OnlineForm(
        **mats, sigma=float(sc[0]), kappa=float(sc[1]),
        phi_output=None if out[0] < 0 else int(out[0]),
        phidot_output=None if out[1] < 0 else int(out[1]))
    return FormDesign(form), num["Psi"]


def load_or_build(model: RobotModel, team: TeamConfig, *,
                  say: Callable[[str], None] | None = None
                  ) -> tuple[ObserverDesign, FloatArray]:
    """The robot model's observer design and learning rate: from the cache when a valid
    file is there, else designed (:func:`coopdiag.logs.pipeline.design_for`) and stored.

    Returns
    -------
    (ObserverDesign, Psi)
        A :class:`~coopdiag.agents.diagnoser.FormDesign` (the online matrices) when
        cached, the full design when built.
    """
    from coopdiag.io.atomic import atomic_write_bytes

    warn = say or (lambda msg: print(msg, file=sys.stderr))
    root = cache_dir()
    key = design_key(model, team)
    path = None if root is None else root / f"{key}.npz"
    if path is not None and path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
            return _unpack(data, key, model)
        except Exception as exc:  # any unreadable/invalid file: never trusted
            warn(f"design cache {path}: ignored ({exc}); designing again")
    from coopdiag.logs.pipeline import design_for

    design, Psi = design_for(model, team)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, _pack(key, design.online_form(), Psi))
        except OSError as exc:
            warn(f"design cache {path}: not written ({exc})")
    return design, Psi


def prepare(team: TeamConfig, *, say: Callable[[str], None] | None = None) -> int:
    """Design (or load) every distinct robot model of ``team`` once, so that the agent
    processes started next find their designs in the cache; returns the models prepared."""
    from coopdiag.logs.signals import model_for

    models = dict.fromkeys(r.model for r in team.robots)
    for name in models:
        load_or_build(model_for(name), team, say=say)
    return len(models)
