"""Geometric validity of a deformed state, independent of the barrier code (plain NumPy).

A state (reference nodes X, displacement u, current positions x = X + u) is *valid* when

1. no triangle is inverted: every triangle keeps the orientation it has in the reference
   configuration (signed current area / reference area > 0; a triangle that is degenerate
   within rounding counts as inverted);
2. no two boundary segments intersect: for every pair of boundary segments that share no
   node, neither a proper crossing nor a touch (an endpoint on the other segment, or a
   collinear overlap) occurs;
3. no node lies outside the wall: |x| < Rc for every node, strictly (|x| ≥ Rc is a
   violation). With ``wall_radius=None`` this check is skipped.

This module deliberately shares no code with :mod:`jaxgrow.contact` or :mod:`jaxgrow.model`
and does not import JAX, so it can judge their results.

Orientation predicate. The sign of the cross product (b − a) × (c − a) is computed in float64
as ``l − r`` with ``l = (bx−ax)(cy−ay)``, ``r = (by−ay)(cx−ax)``. Shewchuk's forward error
bound for exactly this evaluation ("orient2dfast", ε = 2⁻⁵³) is ``(3 + 16ε)ε·(|l| + |r|)``:
when ``|l − r|`` exceeds it the computed sign is the exact sign of the cross product of the
float64 inputs. Below it the orientation is treated as zero (collinear) and the on-segment
test decides. So a reported proper crossing is certain, and "touching" means touching
exactly or within rounding of the inputs (the checker errs on the side of reporting).

Broad phase. Vectorised all-pairs axis-aligned bounding-box overlap test, evaluated in row
blocks of the (M × M) pair matrix (upper triangle only) so memory stays bounded; the narrow
phase then runs vectorised over the surviving pairs that share no node. The box test is
exact (closed intervals), and every narrow-phase hit has overlapping boxes, so the
prefilter never drops an intersecting pair. At ~600 segments the whole check takes about a
millisecond (see tests/test_check.py), far below a Newton step.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os

import numpy as np

__all__ = [
    "CheckResult",
    "check_state",
    "check_mesh_state",
    "check_vtu",
    "boundary_edges_from_triangles",
    "segment_pairs_intersect",
]

_EPS = np.finfo(np.float64).eps / 2.0  # unit roundoff 2^-53
#: Shewchuk's ccwerrboundA: relative error bound of the float64 orientation determinant.
ORIENT_TOL = (3.0 + 16.0 * _EPS) * _EPS
_BLOCK_ELEMENTS = 1 << 22  # pair-matrix entries per broad-phase block (~4 M booleans)


@dataclasses.dataclass(frozen=True, eq=False)
class CheckResult:
    """Outcome of :func:`check_state`.

    Attributes:
        valid: True when there is no inverted triangle, no boundary intersection and no node
            at or outside the wall.
        n_inverted: triangles whose current orientation is opposite to (or degenerate with
            respect to) their reference orientation.
        min_area_ratio: minimum over triangles of signed current area / signed reference
            area (NaN when there are no triangles).
        n_crossings: intersecting pairs of boundary segments (sharing no node).
        crossing_pairs: (n_crossings, 2) int, boundary-edge index pairs (i < j), sorted.
        n_outside: nodes with |x| ≥ Rc (0 when the wall is not checked).
        max_radius_minus_wall: max |x| − Rc over all nodes (NaN when the wall is not checked).
        message: "valid: …" or "invalid: …" saying in words what failed.
        inverted_triangles: (n_inverted,) int, indices of the inverted triangles.
        outside_nodes: (n_outside,) int, indices of the nodes at or outside the wall.
        wall_radius: Rc used, or None when the wall was not checked.
        n_triangles, n_boundary_edges: sizes of what was checked.
    """

    valid: bool
    n_inverted: int
    min_area_ratio: float
    n_crossings: int
    crossing_pairs: np.ndarray
    n_outside: int
    max_radius_minus_wall: float
    message: str
    inverted_triangles: np.ndarray
    outside_nodes: np.ndarray
    wall_radius: float | None
    n_triangles: int
    n_boundary_edges: int

    def as_dict(self) -> dict:
        """Plain-Python dict (lists for arrays; NaN stays NaN — io.write_json maps it to null)."""
        d = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            d[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return d


# ---------------------------------------------------------------------- predicates
def _orient(ax, ay, bx, by, cx, cy):
    """Sign (−1, 0, +1, int8) of (b − a) × (c − a); zero within the float64 error bound."""
    left = (bx - ax) * (cy - ay)
    right = (by - ay) * (cx - ax)
    det = left - right
    bound = ORIENT_TOL * (np.abs(left) + np.abs(right))
    return (det > bound).astype(np.int8) - (det < -bound).astype(np.int8)


def _in_box(ax, ay, bx, by, cx, cy):
    """c inside the closed bounding box of segment ab (the on-segment test for collinear c)."""
    return ((np.minimum(ax, bx) <= cx) & (cx <= np.maximum(ax, bx))
            & (np.minimum(ay, by) <= cy) & (cy <= np.maximum(ay, by)))


def segment_pairs_intersect(p1, p2, p3, p4) -> np.ndarray:
    """Vectorised closed-segment intersection test of segments p1p2 and p3p4.

    Args: four (K, 2) float arrays. Returns (K,) bool: True for a proper crossing or a touch
    (endpoint on the other segment, collinear overlap, coincident endpoints).
    """
    p1, p2, p3, p4 = (np.asarray(p, dtype=np.float64) for p in (p1, p2, p3, p4))
    a = (p1[:, 0], p1[:, 1])
    b = (p2[:, 0], p2[:, 1])
    c = (p3[:, 0], p3[:, 1])
    d = (p4[:, 0], p4[:, 1])
    o1 = _orient(*a, *b, *c)
    o2 = _orient(*a, *b, *d)
    o3 = _orient(*c, *d, *a)
    o4 = _orient(*c, *d, *b)
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)
    touch = (((o1 == 0) & _in_box(*a, *b, *c)) | ((o2 == 0) & _in_box(*a, *b, *d))
             | ((o3 == 0) & _in_box(*c, *d, *a)) | ((o4 == 0) & _in_box(*c, *d, *b)))
    return proper | touch


def _candidate_pairs(x, edges):
    """Broad phase: (i, j), i < j, with overlapping closed bounding boxes and no shared node."""
    m = edges.shape[0]
    if m < 2:
        return np.zeros((0,), np.int64), np.zeros((0,), np.int64)
    pa, pb = x[edges[:, 0]], x[edges[:, 1]]
    lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
    block = max(1, _BLOCK_ELEMENTS // m)
    ii, jj = [], []
    for start in range(0, m - 1, block):
        stop = min(start + block, m - 1)
        rows = np.arange(start, stop)
        cols = slice(start + 1, m)  # only j > i can be in the upper triangle
        ov = ((lo[rows, None, 0] <= hi[None, cols, 0]) & (lo[None, cols, 0] <= hi[rows, None, 0])
              & (lo[rows, None, 1] <= hi[None, cols, 1]) & (lo[None, cols, 1] <= hi[rows, None, 1]))
        ov &= np.arange(start + 1, m)[None, :] > rows[:, None]
        r, c = np.nonzero(ov)
        ii.append(r + start)
        jj.append(c + start + 1)
    i, j = np.concatenate(ii), np.concatenate(jj)
    ei, ej = edges[i], edges[j]
    shared = ((ei[:, 0] == ej[:, 0]) | (ei[:, 0] == ej[:, 1])
              | (ei[:, 1] == ej[:, 0]) | (ei[:, 1] == ej[:, 1]))
    return i[~shared], j[~shared]


# ---------------------------------------------------------------------- input handling
def _as_points(a, name, n=None):
    a = np.asarray(a, dtype=np.float64)
    if n is not None and a.ndim == 1 and a.size == 2 * n:
        a = a.reshape(n, 2)
    if a.ndim != 2 or a.shape[1] != 2 or (n is not None and a.shape[0] != n):
        want = "(N, 2)" if n is None else f"({n}, 2) or ({2 * n},)"
        raise ValueError(f"{name} must have shape {want}; got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has non-finite (NaN or inf) entries")
    return a


def _as_index(a, name, width, n):
    a = np.asarray(a)
    if a.size == 0:
        a = a.reshape(0, width)
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"{name} must have shape (K, {width}); got {a.shape}")
    if a.size and not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{name} must hold integer node indices; got dtype {a.dtype}")
    a = a.astype(np.int64)
    if a.size and (a.min() < 0 or a.max() >= n):
        raise ValueError(f"{name} has node indices outside [0, {n - 1}]")
    return a


def _some(indices, limit=3):
    items = [str(v) for v in indices[:limit]]
    return ", ".join(items) + (", ..." if len(indices) > limit else "")


# ---------------------------------------------------------------------- the check
def check_state(nodes_ref, displacement, triangles, boundary_edges,
                wall_radius: float | None) -> CheckResult:
    """Check a deformed P1 state for inversion, boundary intersection and wall penetration.

    Args:
        nodes_ref: (N, 2) reference coordinates X.
        displacement: (N, 2) (or flat (2N,)) displacement u; current positions x = X + u.
        triangles: (E, 3) int node indices (either orientation in the reference; what is
            checked is that the current orientation agrees with the reference one).
        boundary_edges: (M, 2) int node pairs, the boundary segments (e.g.
            :func:`boundary_edges_from_triangles`). Pairs that share a node are not tested.
        wall_radius: Rc > 0 of the rigid wall centred at the origin, or None to skip it.

    Returns:
        A :class:`CheckResult`.

    Raises:
        ValueError: bad shapes, non-finite coordinates, out-of-range indices, a boundary
            edge joining a node to itself, a degenerate reference triangle, or a wall radius
            that is not a positive finite number.
    """
    X = _as_points(nodes_ref, "nodes_ref")
    n = X.shape[0]
    x = X + _as_points(displacement, "displacement", n)
    tri = _as_index(triangles, "triangles", 3, n)
    edges = _as_index(boundary_edges, "boundary_edges", 2, n)
    if np.any(edges[:, 0] == edges[:, 1]):
        raise ValueError("boundary_edges has an edge joining a node to itself")
    if wall_radius is not None:
        wall_radius = float(wall_radius)
        if not (np.isfinite(wall_radius) and wall_radius > 0.0):
            raise ValueError(f"wall_radius must be a positive finite number or None; got {wall_radius}")

    # 1. inversion
    def signed_area_and_orientation(p):
        a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
        o = _orient(a[:, 0], a[:, 1], b[:, 0], b[:, 1], c[:, 0], c[:, 1])
        area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
        return area, o

    area_ref, o_ref = signed_area_and_orientation(X)
    if np.any(o_ref == 0):
        k = int(np.flatnonzero(o_ref == 0)[0])
        raise ValueError(f"reference triangle {k} is degenerate (zero area)")
    area_cur, o_cur = signed_area_and_orientation(x)
    inverted = np.flatnonzero(o_cur * o_ref <= 0)
    ratio = area_cur / area_ref
    min_ratio = float(ratio.min()) if ratio.size else float("nan")

    # 2. boundary intersections
    i, j = _candidate_pairs(x, edges)
    hit = segment_pairs_intersect(x[edges[i, 0]], x[edges[i, 1]], x[edges[j, 0]], x[edges[j, 1]])
    pairs = np.stack([i[hit], j[hit]], axis=1).astype(np.int64).reshape(-1, 2)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]

    # 3. wall
    if wall_radius is None:
        outside = np.zeros((0,), np.int64)
        excess = float("nan")
    else:
        r = np.hypot(x[:, 0], x[:, 1])
        outside = np.flatnonzero(r >= wall_radius)
        excess = float(r.max() - wall_radius) if r.size else float("nan")

    for arr in (inverted, outside, pairs):
        arr.setflags(write=False)
    failures = []
    if inverted.size:
        s = "s" if inverted.size > 1 else ""
        failures.append(f"{inverted.size} inverted triangle{s} ({_some(inverted)}; "
                        f"min area ratio {min_ratio:.4g})")
    if pairs.size:
        s = "s" if len(pairs) > 1 else ""
        failures.append(f"{len(pairs)} crossing or touching boundary segment pair{s} "
                        f"({_some([f'{a}&{b}' for a, b in pairs])})")
    if outside.size:
        s = "s" if outside.size > 1 else ""
        failures.append(f"{outside.size} node{s} at or outside the wall Rc={wall_radius:.10g} "
                        f"({_some(outside)}; max |x| - Rc = {excess:.3e})")
    wall_words = ("wall not checked" if wall_radius is None
                  else f"max |x| - Rc = {excess:.3e} (Rc={wall_radius:.10g})")
    if failures:
        message = "invalid: " + "; ".join(failures)
    else:
        message = (f"valid: {tri.shape[0]} triangles (min area ratio {min_ratio:.4g}), "
                   f"{edges.shape[0]} boundary segments without crossings, {wall_words}")
    return CheckResult(
        valid=not failures,
        n_inverted=int(inverted.size),
        min_area_ratio=min_ratio,
        n_crossings=int(len(pairs)),
        crossing_pairs=pairs,
        n_outside=int(outside.size),
        max_radius_minus_wall=excess,
        message=message,
        inverted_triangles=inverted,
        outside_nodes=outside,
        wall_radius=wall_radius,
        n_triangles=int(tri.shape[0]),
        n_boundary_edges=int(edges.shape[0]),
    )


def check_mesh_state(mesh, u, wall_radius: float | None) -> CheckResult:
    """:func:`check_state` for an :class:`~jaxgrow.mesh.AnnulusMesh`: the boundary segments
    are ``mesh.inner_edges``, ``mesh.outer_edges`` and then every other edge of one triangle
    only (:func:`boundary_edges_from_triangles`): on a mesh of two bodies (a tube and its
    sliding confinement), the two surfaces between them. ``crossing_pairs`` index that list.
    ``u`` is (N, 2) or flat (2N,), any array type NumPy can convert (e.g. a JAX array)."""
    edges = np.concatenate([np.asarray(mesh.inner_edges), np.asarray(mesh.outer_edges)])
    every = boundary_edges_from_triangles(np.asarray(mesh.triangles))
    known = {tuple(e) for e in np.sort(edges, axis=1).tolist()}
    more = [e for e, k in zip(every, np.sort(every, axis=1).tolist()) if tuple(k) not in known]
    if more:
        edges = np.concatenate([edges, np.asarray(more, edges.dtype)])
    return check_state(mesh.nodes, np.asarray(u), mesh.triangles, edges, wall_radius)


def boundary_edges_from_triangles(triangles) -> np.ndarray:
    """(M, 2) int: the edges used by exactly one triangle, oriented as in that triangle
    (material on the left for counter-clockwise triangles), in order of first appearance."""
    tri = np.asarray(triangles)
    if tri.size == 0:
        return np.zeros((0, 2), np.int64)
    if tri.ndim != 2 or tri.shape[1] != 3:
        raise ValueError(f"triangles must have shape (E, 3); got {tri.shape}")
    tri = tri.astype(np.int64)
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    once = counts[inverse.ravel()] == 1
    idx = np.flatnonzero(once)
    return e[np.sort(idx)]


# ---------------------------------------------------------------------- VTU files
def read_state_vtu(path, name: str | None = None):
    """(reference points (N, 2), displacement (N, 2), triangles (E, 3), field data) of a VTU
    of :func:`jaxgrow.io.write_vtu`; a one-line ValueError, starting with ``name``, for a
    missing or unreadable file, cells other than triangles, no displacement field or
    non-finite values (meshio's own output and exits are kept from the terminal)."""
    from .io import read_vtu, read_vtu_field_data

    name = f"FILE.vtu {os.fspath(path)!r}" if name is None else name
    if not os.path.exists(path):
        raise ValueError(f"{name} does not exist")
    if os.path.isdir(path):
        raise ValueError(f"{name} is a folder, not a file")

    def first_line(exc):
        text = str(exc).strip().splitlines()
        return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__

    # meshio prints its reader errors (stdout and stderr) and may call sys.exit(1) on a file
    # it cannot read: keep its output and turn every failure into one ValueError line.
    chatter = io.StringIO()
    try:
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            nodes, disp, tri, _ = read_vtu(path)
            field_data = read_vtu_field_data(path)
    except KeyError as exc:
        if exc.args == ("triangle",):
            raise ValueError(f"{name} has no triangle cells (not a triangle mesh)") from None
        raise ValueError(f"{name} is not a readable VTU file ({first_line(exc)})") from None
    except ValueError as exc:  # read_vtu: not a state of write_vtu
        raise ValueError(f"{name}: {exc}") from None
    except SystemExit:
        said = [ln.strip() for ln in chatter.getvalue().splitlines() if ln.strip()]
        why = f" ({said[0]})" if said else ""
        raise ValueError(f"{name} is not a readable VTU file{why}") from None
    except Exception as exc:  # meshio raises many kinds (ReadError, ParseError, OSError, ...)
        raise ValueError(f"{name} is not a readable VTU file ({first_line(exc)})") from None
    if np.asarray(tri).size == 0:
        raise ValueError(f"{name} has no triangle cells (not a triangle mesh)")
    if not np.all(np.isfinite(nodes)):
        raise ValueError(f"{name} has non-finite (NaN or inf) point coordinates")
    if not np.all(np.isfinite(disp)):
        raise ValueError(f"{name} has non-finite (NaN or inf) displacements")

    return nodes, disp, tri, field_data


def check_vtu(path, wall_radius: float | None = None,
              require_wall: bool = True) -> tuple[CheckResult, str | None]:
    """Check a VTU written by :func:`jaxgrow.io.write_vtu` (reference points, point field
    "displacement", triangle cells only).

    Boundary segments are derived from the triangles. The wall radius is ``wall_radius`` if
    given, else the file's field data "wall_radius"; without either the file is refused, or,
    with ``require_wall=False``, the wall is not checked.

    Returns:
        (result, source) with source "argument", "field data" or None (wall not checked).

    Raises:
        ValueError: with a one-line message for a missing or unreadable file, cells other
            than triangles, no point field "displacement", non-finite coordinates, or no
            usable wall radius (unless ``require_wall=False``).
    """
    name = f"FILE.vtu {os.fspath(path)!r}"
    nodes, disp, tri, field_data = read_state_vtu(path, name)

    source = None
    if wall_radius is not None:
        source = "argument"
    elif "wall_radius" in field_data:
        v = np.asarray(field_data["wall_radius"], dtype=float)
        if v.size != 1 or not np.isfinite(v.item()) or v.item() <= 0:
            raise ValueError(f"{name} has field data 'wall_radius' that is not a positive number")
        wall_radius, source = float(v.item()), "field data"
    elif require_wall:
        raise ValueError(f"{name} has no field data 'wall_radius': give the wall radius "
                         "(--wall-radius), or check without the wall (--no-wall)")
    try:
        result = check_state(nodes, disp, tri, boundary_edges_from_triangles(tri), wall_radius)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None
    return result, source
