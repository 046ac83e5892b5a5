"""FSI checkpoints: the state a run continues from, the history up to it, and what it
belongs to (docs/reliability.md, "Resume").

A checkpoint holds the state arrays of :class:`valvepetsc.timestepping.State`, the run's
history rows up to its step (at full precision, so that a resumed run's ``history.csv``
and ``summary.json`` are the uninterrupted run's) and an :class:`Identity`: digests of the
base mesh and of each leaflet's reference mesh, and the run's settings.  A resumed run
must match all three; a run that only starts from another run's state (``[checkpoint]
restart``) must match the meshes.  Every mismatch, and a file that is not such a
checkpoint, is one :class:`~valvepetsc.config.ConfigError` line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

import h5py
import numpy as np

from valvepetsc.config import ConfigError, Run

FORMAT = "valvepetsc fsi checkpoint 2"
_ABSENT = object()  # a setting one side of a settings comparison does not have


class Identity(NamedTuple):
    """What a checkpoint belongs to: digests of the base mesh and of each leaflet's
    reference mesh, and the run's settings (:func:`settings`)."""

    base: str
    leaflets: tuple[str, ...]
    settings: Mapping[str, Any]


def digest(*arrays: np.ndarray) -> str:
    """A short hash of the arrays' values and shapes."""
    h = hashlib.sha1()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def settings(run: Run) -> dict:
    """The settings a resumed run must share with the run that wrote the checkpoint: all
    but the end time, the output and checkpoint intervals, the snapshots, the solver
    options and the file names (the meshes are compared by their digests)."""
    keep = {"fluid": run.fluid, "bcs": run.bcs, "leaflets": run.leaflets, "contact": run.contact,
            "cutcell": run.cutcell, "dt": run.time.dt, "scheme": run.time.scheme, "probes": run.probes,
            "post": run.post, "mesh": {"build": run.mesh.build, "params": run.mesh.params,
                                       "mirror": run.mesh.mirror}}
    if run.walls:  # compliant walls (a run without keeps the settings it always had)
        keep.update(walls=run.walls, motion=run.motion)
    if run.time.adaptive:  # error-controlled steps: their controller's settings too
        keep["steps"] = {"tolerance": run.time.tolerance, "dt_min": run.time.dt_min, "dt_max": run.time.dt_max}
    return _plain(keep)


def _plain(v: Any) -> Any:
    """``v`` as JSON data (dataclasses and mappings as dicts, sequences as lists), file
    names dropped."""
    if dataclasses.is_dataclass(v):
        return {f.name: _plain(getattr(v, f.name)) for f in dataclasses.fields(v) if f.name != "mesh"}
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, Path):
        return None
    return v


def write(path: Path, arrays: Mapping[str, np.ndarray | None], attrs: Mapping[str, Any],
          history: Sequence[Mapping[str, Any]], identity: Identity) -> None:
    """Write a checkpoint atomically (a temporary file renamed over ``path``)."""
    tmp = path.with_suffix(".h5.tmp")
    with h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["identity"] = json.dumps(identity._asdict())
        for k, v in attrs.items():
            if v is not None:
                f.attrs[k] = v
        for k, v in arrays.items():
            if v is not None:
                f[k] = v
        if history:
            columns = list(history[0])
            f["history"] = np.array([[float(r[c]) for c in columns] for r in history])
            f["history"].attrs["columns"] = json.dumps(columns)
            f["history"].attrs["ints"] = json.dumps([c for c in columns if isinstance(history[0][c], (int, np.integer))])
    tmp.replace(path)


def read(path: Path, where: str) -> tuple[dict, dict, list[dict], Identity]:
    """(arrays, attributes, history rows, identity) of the checkpoint ``path``; a
    :class:`ConfigError` prefixed with ``where`` if it is missing or not one."""
    if not Path(path).is_file():
        raise ConfigError(f"{where}: checkpoint not found: {path}")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise ConfigError(f"{where}: {path} is not a checkpoint of this valvepetsc (no '{FORMAT}' mark)")
            ident = json.loads(f.attrs["identity"])
            attrs = {k: v for k, v in f.attrs.items() if k not in ("format", "identity")}
            arrays = {k: f[k][()] for k in f if k != "history"}
            history = []
            if "history" in f:
                columns = json.loads(f["history"].attrs["columns"])
                ints = set(json.loads(f["history"].attrs["ints"]))
                history = [{c: (int(v) if c in ints else float(v)) for c, v in zip(columns, row)}
                           for row in f["history"][()]]
    except (OSError, KeyError, ValueError) as e:
        raise ConfigError(f"{where}: cannot read the checkpoint {path} ({type(e).__name__}: {e})") from None
    return arrays, attrs, history, Identity(ident["base"], tuple(ident["leaflets"]), ident["settings"])


def check(found: Identity, expected: Identity, path: Path, where: str, resume: bool) -> None:
    """Refuse a checkpoint that does not belong to the run: another base or leaflet mesh,
    and for a resumed run other settings (the first differing one named)."""
    if found.base != expected.base:
        raise ConfigError(f"{where}: checkpoint {path} is for another base mesh")
    if len(found.leaflets) != len(expected.leaflets):
        raise ConfigError(f"{where}: checkpoint {path} has {len(found.leaflets)} leaflet(s), the run "
                          f"{len(expected.leaflets)}")
    for i, (a, b) in enumerate(zip(found.leaflets, expected.leaflets)):
        if a != b:
            raise ConfigError(f"{where}: checkpoint {path} is for another mesh of leaflet {i}")
    if resume:
        key = _first_difference(found.settings, expected.settings)
        if key is not None and _ABSENT in key[1:]:
            side = "the checkpoint has" if key[1] is _ABSENT else "this valvepetsc has"
            raise ConfigError(f"{where}: checkpoint {path} was written by another version of valvepetsc: "
                              f"{side} no setting {key[0]}")
        if key is not None:
            raise ConfigError(f"{where}: checkpoint {path} was written by another run: its {key[0]} is "
                              f"{key[1]!r}, the run file's {key[2]!r}")


def _first_difference(a: Any, b: Any, key: str = "") -> tuple[str, Any, Any] | None:
    """(dotted key, a's value, b's value) of the first place where ``a`` and ``b`` differ;
    a key only one side has gives ``_ABSENT`` as the other side's value."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _first_difference(a.get(k, _ABSENT), b.get(k, _ABSENT), f"{key}.{k}" if key else k)
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            d = _first_difference(x, y, f"{key}[{i}]")
            if d:
                return d
        return None
    return None if a == b else (key, a, b)
