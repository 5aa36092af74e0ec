"""Carrying a deformed state from one annulus mesh to another (mesh sequencing).

A state computed on a coarse mesh is a good starting point for a Newton solve on a finer
mesh of the same annulus, and a much cheaper one than recomputing it there: the crease
branch of :mod:`jaxgrow.onset`, for instance, is otherwise reached by a forward run through
the crease's nucleation (a snap) and the removal of the imperfection.

:func:`transfer_state` maps every node of the target mesh into the source mesh's deformed
configuration by the source's own P1 map, x(X) = Σ_a N_a(X) x_a on the source triangle
that contains X, with one exception that keeps the result admissible: a target node on the
inner or outer circle is mapped through the point where its ray from the centre meets the
source's boundary polygon (a P1 mesh's boundary is a polygon inscribed in the circle, so a
target node between two source boundary nodes lies just outside the source's material on
the outer circle and just inside it on the inner one). The target's boundary then lies on
the source's deformed boundary polyline, so

* no target boundary node is farther out than the source's polyline, which lies inside the
  (convex) wall whenever the source's nodes do;
* where the source's surfaces are close but apart (a closed crease, a fold onto the wall),
  the target's are no closer: each target boundary node lies on a source boundary edge, and
  the target's boundary segments are sub-segments of the source's.

Interior target nodes lie in the interior of the source's triangles (the meshes discretise the
same annulus), so they get ordinary barycentric interpolation. Inverted target triangles are
possible only where the source's deformation varies sharply on the target's scale; the
caller checks (:func:`jaxgrow.check.check_state`) before solving.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["MeshState", "transfer_state"]


@dataclasses.dataclass(frozen=True)
class MeshState:
    """A state on a mesh: what :func:`transfer_state` needs of its source.

    nodes: (N, 2) reference coordinates (B); triangles: (E, 3) counter-clockwise;
    inner_nodes, outer_nodes: boundary nodes in loop order; y: (2N,) displacement (B),
    flattened node-major; g: the growth ratio it is an equilibrium at (recorded, not used)."""

    nodes: np.ndarray
    triangles: np.ndarray
    inner_nodes: np.ndarray
    outer_nodes: np.ndarray
    y: np.ndarray
    g: float

    @classmethod
    def from_mesh(cls, mesh, y, g) -> "MeshState":
        return cls(np.asarray(mesh.nodes, float), np.asarray(mesh.triangles),
                   np.asarray(mesh.inner_nodes), np.asarray(mesh.outer_nodes),
                   np.asarray(y, float).ravel(), float(g))

    def save(self, path) -> None:
        """Write an ``.npz`` that :meth:`load` reads."""
        np.savez_compressed(path, nodes=self.nodes, triangles=self.triangles,
                            inner_nodes=self.inner_nodes, outer_nodes=self.outer_nodes,
                            y=self.y, g=np.float64(self.g))

    @classmethod
    def load(cls, path) -> "MeshState":
        with np.load(path) as f:
            missing = {"nodes", "triangles", "inner_nodes", "outer_nodes", "y", "g"} - set(f.files)
            if missing:
                raise ValueError(f"{path}: not a jaxgrow mesh state (missing {sorted(missing)})")
            s = cls(f["nodes"], f["triangles"], f["inner_nodes"], f["outer_nodes"], f["y"],
                    float(f["g"]))
        if s.y.shape != (2 * s.nodes.shape[0],):
            raise ValueError(f"{path}: y has shape {s.y.shape}, expected ({2 * s.nodes.shape[0]},)")
        return s


def _boundary_map(X_src, x_src, loop, P):
    """Deformed positions (M, 2) of target boundary points P (M, 2), through the source
    boundary polygon ``loop`` (node indices, any orientation): the ray from the origin
    through each P meets the polygon edge [a, b] at a + t(b − a); returns x_a + t(x_b − x_a)."""
    th_src = np.arctan2(X_src[loop, 1], X_src[loop, 0])
    order = np.argsort(th_src)
    nodes = loop[order]
    th = th_src[order]
    th_p = np.arctan2(P[:, 1], P[:, 0])
    k = np.searchsorted(th, th_p, side="right")  # edge [k-1, k] (periodic) spans th_p
    a = nodes[(k - 1) % nodes.size]
    b = nodes[k % nodes.size]
    Xa, Xb = X_src[a], X_src[b]
    d = P / np.linalg.norm(P, axis=1, keepdims=True)
    cross = lambda u, v: u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]  # noqa: E731
    t = -cross(Xa, d) / cross(Xb - Xa, d)
    if not np.all((t > -1e-9) & (t < 1 + 1e-9)):
        raise ValueError("transfer_state: a target boundary node's ray misses its source edge "
                         "(are both meshes annuli about the origin?)")
    t = np.clip(t, 0.0, 1.0)[:, None]
    return x_src[a] + t * (x_src[b] - x_src[a])


def transfer_state(source: MeshState, target_nodes, target_inner, target_outer):
    """The source's deformed state carried to the target mesh, see the module docstring.

    source: :class:`MeshState`; target_nodes: (N_t, 2) reference coordinates of the target
    mesh (the same annulus A/B, same centre); target_inner, target_outer: its boundary node
    indices. Returns y (2 N_t,), the target's displacement."""
    from matplotlib.tri import Triangulation

    X_s = np.asarray(source.nodes, float)
    x_s = X_s + np.asarray(source.y, float).reshape(-1, 2)
    X_t = np.asarray(target_nodes, float)
    r_s = np.linalg.norm(X_s, axis=1)
    r_t = np.linalg.norm(X_t, axis=1)
    for name, src, tgt in (("inner", source.inner_nodes, target_inner),
                           ("outer", source.outer_nodes, target_outer)):
        if abs(np.mean(r_s[src]) - np.mean(r_t[tgt])) > 1e-9 * max(1.0, np.mean(r_t[tgt])):
            raise ValueError(f"transfer_state: the meshes' {name} radii differ "
                             f"({np.mean(r_s[src]):.12g} vs {np.mean(r_t[tgt]):.12g})")
    x_t = np.empty_like(X_t)
    on_boundary = np.zeros(X_t.shape[0], bool)
    for src, tgt in ((source.inner_nodes, target_inner), (source.outer_nodes, target_outer)):
        tgt = np.asarray(tgt)
        x_t[tgt] = _boundary_map(X_s, x_s, np.asarray(src), X_t[tgt])
        on_boundary[tgt] = True
    inside = np.flatnonzero(~on_boundary)
    tri = Triangulation(X_s[:, 0], X_s[:, 1], np.asarray(source.triangles))
    e = tri.get_trifinder()(X_t[inside, 0], X_t[inside, 1])
    if np.any(e < 0):
        raise ValueError(f"transfer_state: {int(np.sum(e < 0))} interior target nodes lie "
                         "outside the source mesh")
    v = np.asarray(source.triangles)[e]  # (M, 3)
    A, Bv, C = X_s[v[:, 0]], X_s[v[:, 1]], X_s[v[:, 2]]
    P = X_t[inside]
    det = (Bv[:, 0] - A[:, 0]) * (C[:, 1] - A[:, 1]) - (Bv[:, 1] - A[:, 1]) * (C[:, 0] - A[:, 0])
    l1 = ((P[:, 0] - A[:, 0]) * (C[:, 1] - A[:, 1]) - (P[:, 1] - A[:, 1]) * (C[:, 0] - A[:, 0])) / det
    l2 = ((Bv[:, 0] - A[:, 0]) * (P[:, 1] - A[:, 1]) - (Bv[:, 1] - A[:, 1]) * (P[:, 0] - A[:, 0])) / det
    l0 = 1.0 - l1 - l2
    x_t[inside] = (l0[:, None] * x_s[v[:, 0]] + l1[:, None] * x_s[v[:, 1]]
                   + l2[:, None] * x_s[v[:, 2]])
    return (x_t - X_t).ravel()
