"""Results files: VTU snapshots (meshio) and JSON summaries that say how they were made.

Every file is written atomically (a temporary file in the same folder, then ``os.replace``),
so an interrupted run never leaves a half-written result behind.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import tempfile

import numpy as np

__all__ = ["atomic_write", "remove_unfinished_writes", "write_json", "write_vtu", "read_vtu",
           "read_vtu_field_data", "provenance"]


def _new_file_mode() -> int:
    """0o666 less the process's umask: the permissions ``open`` gives a new file."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_write(path, mode="w", suffix=""):
    """Yield a file handle (``mode`` "w"/"wb") or, with mode="path", a temporary path next to
    ``path``; on success the temporary file gets the permissions of a file made with ``open``
    (the user's umask) and is renamed over ``path``; on error it is removed."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=suffix or os.path.splitext(path)[1])
    try:
        if mode == "path":
            os.close(fd)
            yield tmp
        else:
            with os.fdopen(fd, mode) as fh:
                yield fh
        os.chmod(tmp, _new_file_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def remove_unfinished_writes(folder) -> int:
    """Delete the temporary files that :func:`atomic_write` leaves in ``folder`` when its
    process is killed before the rename (``.tmp-*``); return how many. Call it only where no
    other writer is at work in that folder (a sweep's start, before its workers)."""
    n = 0
    for name in os.listdir(folder):
        if name.startswith(".tmp-"):
            with contextlib.suppress(FileNotFoundError):
                os.remove(os.path.join(folder, name))
                n += 1
    return n


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None  # JSON has no NaN/inf: null, never silent NaN
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON atomically; NaN/inf become null."""
    with atomic_write(path, "w") as fh:
        json.dump(_jsonable(obj), fh, indent=2, allow_nan=False)
        fh.write("\n")


def write_csv(path, columns, rows) -> None:
    """Write ``rows`` (dicts) as CSV with the header ``columns`` atomically; None becomes an
    empty cell, every other value its ``str``."""
    import csv
    import io as _io

    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(["" if r[k] is None else r[k] for k in columns])
    with atomic_write(path) as fh:
        fh.write(buf.getvalue())


def source_revision() -> dict | None:
    """The git commit jaxgrow runs from and whether tracked files differ from it, or None
    when the package is not in a git checkout (an installed wheel) or git is unavailable."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if not os.path.exists(os.path.join(root, ".git")):
        return None
    try:
        def git(*args):
            return subprocess.run(["git", "-C", root, *args], capture_output=True, text=True,
                                  timeout=10, check=True).stdout.strip()
        return {"commit": git("rev-parse", "HEAD"),
                "dirty": bool(git("status", "--porcelain", "--untracked-files=no"))}
    except (OSError, subprocess.SubprocessError):
        return None


def provenance(argv=None) -> dict:
    """What made a result: package versions, source commit, command line, machine, time (UTC)."""
    import jax

    from . import __version__

    versions = {"jaxgrow": __version__, "jax": jax.__version__, "numpy": np.__version__,
                "python": sys.version.split()[0]}
    for mod in ("jaxlib", "klujax", "meshio"):
        with contextlib.suppress(Exception):
            versions[mod] = __import__(mod).__version__
    import importlib.metadata  # noqa: PLC0415

    for dist in ("mkl", "pardiso-mkl-jax"):  # the PARDISO backend's libraries
        with contextlib.suppress(Exception):
            versions[dist] = importlib.metadata.version(dist)
    from .solvers.backends import default_linear_solver  # noqa: PLC0415

    solver, reason = default_linear_solver()
    return {
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join(sys.argv if argv is None else argv),
        "versions": versions,
        "source": source_revision(),
        "machine": {"platform": platform.platform(), "processor": platform.machine(),
                    "cpus": os.cpu_count(), "jax_backend": jax.default_backend()},
        "float64": bool(jax.config.jax_enable_x64),
        # the backend of every model built without an explicit linear_solver, and why
        "linear_solver": {"default": solver, "reason": reason},
    }


def write_vtu(path, mesh, u, cell_fields: dict, field_data: dict | None = None) -> None:
    """Write a VTU: reference points, point field ``displacement`` (3 components), and cell
    fields (one value per triangle). Deformed positions are points + displacement
    (ParaView: "Warp By Vector"). ``field_data`` (name -> number or 1-D array, e.g.
    ``{"wall_radius": 1.0, "g": 1.1}``) is stored as VTU field data, Float64, exactly
    (read it back with :func:`read_vtu_field_data`)."""
    import meshio

    extra = _field_data_xml(field_data) if field_data else None

    pts = np.zeros((mesh.n_nodes, 3))
    pts[:, :2] = mesh.nodes
    disp = np.zeros_like(pts)
    disp[:, :2] = np.asarray(u).reshape(-1, 2)
    cells = [("triangle", np.asarray(mesh.triangles))]
    cell_data = {k: [np.asarray(v, dtype=float)] for k, v in cell_fields.items()}
    out = meshio.Mesh(pts, cells, point_data={"displacement": disp}, cell_data=cell_data)
    with atomic_write(path, "path", suffix=".vtu") as tmp:
        meshio.write(tmp, out, file_format="vtu")
        if extra is not None:
            _insert_field_data(tmp, extra)


def _field_data_xml(field_data: dict) -> bytes:
    from xml.sax.saxutils import quoteattr

    parts = ["<FieldData>"]
    for name, value in field_data.items():
        arr = np.asarray(value, dtype=np.float64)
        if not (isinstance(name, str) and name) or arr.ndim > 1 or arr.size == 0:
            raise ValueError(f"field_data entries must be name -> number or non-empty 1-D array; "
                             f"got {name!r}: shape {arr.shape}")
        arr = arr.ravel()
        text = " ".join(repr(float(v)) for v in arr)  # repr round-trips float64 exactly
        parts.append(f'<DataArray type="Float64" Name={quoteattr(name)} '
                     f'NumberOfTuples="{arr.size}" format="ascii">{text}</DataArray>')
    parts.append("</FieldData>")
    return "\n".join(parts).encode("utf-8")


def _insert_field_data(vtu_path, block: bytes) -> None:
    # meshio (5.3) reads <FieldData> of a VTU but its writer drops Mesh.field_data, so the
    # block goes in here: first child of <UnstructuredGrid>, where VTK writes it.
    import re

    with open(vtu_path, "rb") as fh:
        data = fh.read()
    m = re.search(rb"<UnstructuredGrid[^>]*>", data)
    if m is None:  # pragma: no cover - meshio always writes one
        raise RuntimeError("no <UnstructuredGrid> element in the VTU written by meshio")
    with open(vtu_path, "wb") as fh:
        fh.write(data[: m.end()] + b"\n" + block + data[m.end():])


def read_vtu(path):
    """(reference points (N, 2), displacement (N, 2), triangles (E, 3), cell fields dict) of
    a VTU of :func:`write_vtu`.

    Raises:
        ValueError: the file has no triangle cells, cells of another type, or no point field
            ``displacement`` with one row per point (a state cannot be read without it).
    """
    import meshio

    m = meshio.read(path)
    kinds = sorted({c.type for c in m.cells})
    if kinds != ["triangle"]:
        raise ValueError(f"cells must all be triangles (not a triangle mesh); the file has "
                         f"{', '.join(kinds) or 'none'}")
    tri = m.cells_dict["triangle"]
    disp = m.point_data.get("displacement")
    if disp is None:
        raise ValueError("no point field 'displacement' (the state's displacement from the "
                         "reference points)")
    disp = np.asarray(disp, dtype=float).reshape(len(m.points), -1)
    if disp.shape[1] not in (2, 3):
        raise ValueError(f"point field 'displacement' must have 2 or 3 components; got {disp.shape[1]}")
    disp = disp[:, :2]
    cd = {k: v[0] for k, v in m.cell_data.items()}
    return m.points[:, :2], disp, tri, cd


def read_vtu_field_data(path) -> dict:
    """The VTU's field data: name -> float (one value) or 1-D float64 array; {} if none."""
    import meshio

    fd = meshio.read(path).field_data
    out = {}
    for k, v in fd.items():
        v = np.asarray(v, dtype=np.float64).ravel()
        out[k] = float(v[0]) if v.size == 1 else v
    return out
