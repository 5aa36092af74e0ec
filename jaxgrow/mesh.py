"""Structured P1 triangle meshes of an annulus A ≤ R ≤ B.

The connectivity of :func:`annulus_mesh` depends only on the resolution
``(n_theta, n_r, pattern)``; the geometry (A/B, grading, imperfection) only moves node
coordinates. Two meshes of equal resolution therefore share every integer array, which is
what lets a geometry sweep be ``jax.vmap``-ed over node coordinates.

Node numbering. Ring nodes first: node ``j*n_theta + i`` sits at radius index j (0 = inner
surface, n_r = outer surface) and angle index i. With ``pattern="crossed"`` a centre node per
quad follows, numbered ``n_theta*(n_r+1) + j*n_theta + i``.

Patterns (why they matter for nearly incompressible P1 elements):

- ``"alternating"`` (default): one diagonal per quad, direction alternating like a
  chequerboard ("union jack"); no extra nodes, far less locking than a one-way split, and its
  Hessian stays positive definite on the axisymmetric branch until the physical surface
  instability (A/B = 0.6: the smallest eigenvalue crosses zero between g = 1.15 and 1.17, where
  Biot's λr/λθ ≈ 3.4 predicts 1.158).
- ``"crossed"``: each quad is cut by both diagonals into 4 triangles around a
  centre node. Its discrete divergence-free space is rich enough that P1 does not lock as
  κ/μ → ∞; the pressure mode that alternates within a quad averages out over a ring.
  Caveat: under compression the centre node carries a spurious element-level mode whose
  stiffness is only μ-scale, so the geometric stiffness of a compressive stress |σ| ≈ 0.6 μ
  already makes it negative (A/B = 0.6, 64×8 cells: Hessian eigenvalue ≈ −1 from g = 1.05 on;
  the ratio of geometric to material stiffness of an element-level mode does not depend on the
  element size). Newton stays on the symmetric state of a perfect mesh, but anything that breaks the
  symmetry excites the mode (an imperfection of 0.001 h stalled Newton at g ≈ 1.05). Use it only for axisymmetric checks.
- ``"one-way"``: every quad split along the same diagonal. It locks at high κ/μ and is kept
  only to demonstrate that (tests compare it).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .layers import fitted_radial_positions

__all__ = ["AnnulusMesh", "annulus_mesh", "banded_annulus_mesh", "angular_positions",
           "radial_positions", "PATTERNS", "MIN_N_THETA", "MIN_N_R", "MAX_CLUSTERING"]

PATTERNS = ("crossed", "alternating", "one-way")
#: Coarsest resolution accepted: below it the mesh does not resolve the base state.
MIN_N_THETA = 16
MIN_N_R = 2
#: the most nodes a mesh may have (its arrays alone would fill 1.6 GB; a solve on it would need
#: hundreds of GB: :mod:`jaxgrow.resources`)
MAX_NODES = 50_000_000


@dataclasses.dataclass(frozen=True)
class AnnulusMesh:
    """A P1 triangulation of the reference annulus (NumPy arrays, lengths in units of B).

    Attributes:
        nodes: (N, 2) float64, reference coordinates X.
        triangles: (E, 3) int, counter-clockwise node indices.
        inner_edges: (n_theta, 2) int (banded: one per inner node), inner boundary loop as
            consecutive node pairs, oriented so that the material lies to the left (clockwise
            around the origin).
        outer_edges: (n_theta, 2) int, outer boundary loop, counter-clockwise.
        inner_nodes, outer_nodes: (n_theta,) int (banded: the inner ring's count for
            inner_nodes), boundary nodes in loop order.
        element_layer: (E,) int, radial layer 0..n_r-1 of each element (for ring averages).
        ab: inner/outer radius ratio A/B.
        n_theta, n_r: resolution; pattern: triangulation pattern; grading: radial grading;
        clustering: angular clustering c toward Θ = 0 (0: uniform; see :func:`angular_positions`).
        ring_counts: None for the tensor-product meshes of :func:`annulus_mesh`; for
            :func:`banded_annulus_mesh`, (n_r + 1,) the number of nodes on each node ring
            (inner first; then n_theta is the count at the outer surface).
        ring_radii: None, or (n_r + 1,) the reference radius of each node ring.
        interface_rings: indices j of the node rings that lie on a layer interface (empty for
            a single-layer tube); no element straddles one (:meth:`material_layer`).
    """

    nodes: np.ndarray
    triangles: np.ndarray
    inner_edges: np.ndarray
    outer_edges: np.ndarray
    inner_nodes: np.ndarray
    outer_nodes: np.ndarray
    element_layer: np.ndarray
    ab: float
    n_theta: int
    n_r: int
    pattern: str
    grading: float
    clustering: float = 0.0
    ring_counts: tuple | None = None
    ring_radii: np.ndarray | None = None
    interface_rings: tuple = ()

    @property
    def is_banded(self) -> bool:
        """True for :func:`banded_annulus_mesh` meshes (angular count varies with radius)."""
        return self.ring_counts is not None

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def n_dofs(self) -> int:
        return 2 * self.n_nodes

    @property
    def n_elements(self) -> int:
        return int(self.triangles.shape[0])

    def element_areas(self) -> np.ndarray:
        """(E,) signed reference areas; all positive for a valid mesh."""
        x = self.nodes[self.triangles]
        d1, d2 = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]
        return 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])

    def inner_loop(self) -> np.ndarray:
        """(n_theta, 3) int: each inner-surface node with its previous and next node along
        the inner surface, counter-clockwise (for angles of the lumen at each node)."""
        e = np.asarray(self.inner_edges, np.int64)
        xi = self.nodes[e[:, 0]]
        ccw = np.sum(xi[:, 0] * np.roll(xi[:, 1], -1) - np.roll(xi[:, 0], -1) * xi[:, 1]) > 0
        nxt = dict(zip(e[:, 0], e[:, 1])) if ccw else dict(zip(e[:, 1], e[:, 0]))
        prv = {b: a for a, b in nxt.items()}
        loop = np.asarray(sorted(nxt))
        return np.stack([loop, [prv[n] for n in loop], [nxt[n] for n in loop]], 1)

    def material_layer(self) -> np.ndarray:
        """(E,) int: the material layer of each element, 0 = innermost; it counts the
        interface rings at or inside the element's inner node ring."""
        layer = np.zeros(self.n_elements, dtype=np.int64)
        for j in self.interface_rings:
            layer += (self.element_layer >= j).astype(np.int64)
        return layer

    def interface_radii(self) -> np.ndarray:
        """(k,) reference radii of the layer interfaces (without imperfection)."""
        return self.layer_radii()[list(self.interface_rings)]

    def layer_radii(self) -> np.ndarray:
        """(n_r + 1,) reference radii of the node rings (without imperfection)."""
        if self.ring_radii is not None:
            return np.asarray(self.ring_radii, float)
        return radial_positions(self.ab, self.n_r, self.grading)

    def with_imperfection(self, amplitude: float, mode: int | None = None, seed: int = 0,
                          width: float | None = None):
        """Return a copy whose inner surface is perturbed radially.

        The reference radius of inner-surface nodes becomes A + amplitude·h·f(θ), where
        f = cos(mode·θ) for a single Fourier mode; f = exp(−(θ/width)²) (θ in (−π, π]) for a
        single dimple at θ = 0 of angular half-width ``width`` (radians; amplitude > 0 moves
        the surface into the wall, a groove that nucleates one crease); or i.i.d. uniform on
        [−1, 1] per node from ``numpy.random.default_rng(seed)`` when ``mode`` and ``width``
        are None (on a :func:`banded_annulus_mesh`: one value per angle 2πi/n_theta of the
        outer count, interpolated linearly in θ, so refining the inner rings keeps the
        imperfection). The perturbation decays linearly to zero at the outer surface, so no element
        is sheared near the wall. Connectivity is unchanged.
        """
        if not np.isfinite(amplitude) or abs(amplitude) >= 0.5:
            raise ValueError(f"imperfection amplitude must be finite with |amp| < 0.5 h; got {amplitude}")
        if mode is not None and width is not None:
            raise ValueError("give an imperfection mode or a dimple width, not both")
        theta = np.arctan2(self.nodes[:, 1], self.nodes[:, 0])
        R = np.linalg.norm(self.nodes, axis=1)
        h = 1.0 - self.ab
        if width is not None:
            if not (np.isfinite(width) and 0.0 < width <= np.pi):
                raise ValueError(f"dimple width must lie in (0, π] radians; got {width}")
            f = np.exp(-(theta / width) ** 2)
        elif mode is None and self.is_banded:
            # the values of annulus_mesh(ab, n_theta, ...) with the same seed, one per angle
            # 2πi/n_theta of the outer count, linearly interpolated in θ (periodic): per-node
            # values on the finer inner rings would make the surface rougher as it is refined
            # (slopes ~ amplitude / spacing), which is not the same imperfection
            rng = np.random.default_rng(seed)
            f_coarse = rng.uniform(-1.0, 1.0, size=self.n_theta)
            th_c = 2.0 * np.pi * np.arange(self.n_theta) / self.n_theta
            f = np.interp(np.mod(theta, 2.0 * np.pi), th_c, f_coarse, period=2.0 * np.pi)
        elif mode is None:
            rng = np.random.default_rng(seed)
            f_inner = rng.uniform(-1.0, 1.0, size=self.n_theta)
            f = np.tile(f_inner, self.n_r + 1)
            if self.pattern == "crossed":
                f_c = 0.5 * (f_inner + np.roll(f_inner, -1))
                f = np.concatenate([f, np.tile(f_c, self.n_r)])
        else:
            if int(mode) < 0:
                raise ValueError(f"imperfection mode must be ≥ 0; got {mode}")
            f = np.cos(int(mode) * theta)
        weight = np.clip((1.0 - R) / h, 0.0, 1.0)
        R_new = R + amplitude * h * f * weight
        nodes = np.stack([R_new * np.cos(theta), R_new * np.sin(theta)], axis=1)
        return dataclasses.replace(self, nodes=nodes)


def _split_quads(n00, n10, n11, n01, flip):
    """(2Q, 3) two triangles per quad (corners in (angle, radius) index order): split along
    n00–n11, or along n10–n01 where ``flip``; all first triangles, then all second ones."""
    t1 = np.where(flip[:, None], np.stack([n00, n10, n01], 1), np.stack([n00, n10, n11], 1))
    t2 = np.where(flip[:, None], np.stack([n10, n11, n01], 1), np.stack([n00, n11, n01], 1))
    return np.concatenate([t1, t2])


#: Largest angular clustering accepted (the spacing at Θ = 0 is 1 − c times uniform, at Θ = π
#: 1 + c times).
MAX_CLUSTERING = 0.9


def angular_positions(n_theta: int, clustering: float = 0.0) -> np.ndarray:
    """(n_theta,) reference angles Θ_i = s_i − c sin s_i, s_i = 2πi/n_theta (c = clustering).

    A smooth, periodic, monotone map (dΘ/ds = 1 − c cos s > 0 for c < 1): the angular spacing
    is (1 − c) times the uniform one at Θ = 0 and (1 + c) times at Θ = π. c = 0 is uniform.
    Connectivity does not depend on c, so it refines one place of the inner surface (where a
    single crease is seeded) at fixed cost."""
    s = 2.0 * np.pi * np.arange(n_theta) / n_theta
    return s - clustering * np.sin(s)


def radial_positions(ab: float, n_r: int, grading: float = 1.0) -> np.ndarray:
    """Reference radii R_j = A + h·s_j, s_j = (j/n_r)^grading (grading ≥ 1 refines at R = A)."""
    s = (np.arange(n_r + 1) / n_r) ** grading
    return ab + (1.0 - ab) * s


def _explicit_rings(ab, radii, interfaces):
    """(R, rings) of explicit ring radii: R[0] = ab, increasing; each interface one of them."""
    R = np.asarray(radii, float)
    if R.ndim != 1 or len(R) < 3 or R[0] != ab or np.any(np.diff(R) <= 0):
        raise ValueError("radii must be ≥ 3 increasing ring radii starting at A/B")
    rings = tuple(int(np.argmin(np.abs(R - c))) for c in interfaces)
    if any(abs(R[j] - c) > 1e-12 or j in (0, len(R) - 1) for j, c in zip(rings, interfaces)):
        raise ValueError(f"every interface {tuple(interfaces)} must be an inner ring of radii")
    return R, rings


def annulus_mesh(
    ab: float,
    n_theta: int = 128,
    n_r: int = 16,
    pattern: str = "alternating",
    grading: float = 1.5,
    clustering: float = 0.0,
    interfaces=(),
    min_layer_cells: int = 4,
    radii=None,
) -> AnnulusMesh:
    """Structured annulus mesh with outer radius B = 1 and inner radius A = ab.

    Args:
        ab: A/B in (0, 1).
        n_theta: cells around the circumference (≥ 16).
        n_r: cells through the wall (≥ 2).
        pattern: "alternating" (default, n_theta even), "crossed" or "one-way"; see the module doc.
        grading: radial grading exponent in [1, 4]; 1 is uniform, larger refines toward R = A
            (default 1.5: the inner layer is n_r^(1 − grading) times a uniform one).
        clustering: angular clustering c in [0, 0.9] toward Θ = 0 (default 0, uniform); the
            cells at Θ = 0 are 1 − c times as wide as uniform ones (:func:`angular_positions`).
        interfaces: increasing reference radii C/B in (A, B) of layer interfaces; each gets a
            node ring, at least ``min_layer_cells`` cells apart where n_r allows
            (:func:`jaxgrow.layers.fitted_radial_positions`), so no element straddles one.
        radii: explicit (n_r + 1,) increasing ring radii from A (replaces ``n_r``, ``grading``
            and the outer radius 1; ``interfaces`` must then be rings of it), e.g. a tube with
            its confinement (:mod:`jaxgrow.confinement`).

    Returns:
        An :class:`AnnulusMesh`. Element count: 4·n_theta·n_r (crossed) or 2·n_theta·n_r.
    """
    if not (np.isfinite(ab) and 0.0 < ab < 1.0):
        raise ValueError(f"A/B must lie in (0, 1); got {ab}")
    if pattern not in PATTERNS:
        raise ValueError(f"pattern must be one of {PATTERNS}; got {pattern!r}")
    if int(n_theta) != n_theta or n_theta < MIN_N_THETA:
        raise ValueError(f"n_theta must be an integer ≥ {MIN_N_THETA}; got {n_theta}")
    if int(n_r) != n_r or n_r < MIN_N_R:
        raise ValueError(f"n_r must be an integer ≥ {MIN_N_R}; got {n_r}")
    if n_theta * (n_r + 1) > MAX_NODES:
        raise ValueError(f"n_theta·(n_r + 1) = {n_theta * (n_r + 1)} nodes exceeds MAX_NODES = "
                         f"{MAX_NODES}")
    if pattern == "alternating" and n_theta % 2:
        raise ValueError(f"pattern 'alternating' needs an even n_theta; got {n_theta}")
    if not (np.isfinite(grading) and 1.0 <= grading <= 4.0):
        raise ValueError(f"grading must lie in [1, 4]; got {grading}")
    if not (np.isfinite(clustering) and 0.0 <= clustering <= MAX_CLUSTERING):
        raise ValueError(f"clustering must lie in [0, {MAX_CLUSTERING}]; got {clustering}")
    n_theta, n_r = int(n_theta), int(n_r)

    if radii is None:
        R, rings = fitted_radial_positions(ab, n_r, grading, interfaces, min_layer_cells)
    else:
        R, rings = _explicit_rings(ab, radii, interfaces)
        n_r = len(R) - 1
    theta = angular_positions(n_theta, clustering)
    ring = np.stack(
        [np.outer(R, np.cos(theta)).ravel(), np.outer(R, np.sin(theta)).ravel()], axis=1
    )

    j, i = np.meshgrid(np.arange(n_r), np.arange(n_theta), indexing="ij")
    j, i = j.ravel(), i.ravel()
    ip = (i + 1) % n_theta
    # quad corners n00=(i,j), n10=(i+1,j), n11=(i+1,j+1), n01=(i,j+1) in (angle, radius) index
    # space; that space is left-handed in the plane, so triangles are listed (a, c, b) below.
    n00 = j * n_theta + i
    n10 = j * n_theta + ip
    n11 = (j + 1) * n_theta + ip
    n01 = (j + 1) * n_theta + i

    if pattern == "crossed":
        # The centre node sits where the two straight diagonals cross: always inside the
        # (convex, trapezoidal) quad, and a "singular vertex" (Scott–Vogelius): the divergence of
        # P1 fields on the four triangles obeys one alternating relation, so the crossed macro
        # does not lock, and its one spurious pressure mode, ±1/|T_k| around the centre,
        # cancels in area-weighted averages over the quad.
        p00, p10, p11, p01 = ring[n00], ring[n10], ring[n11], ring[n01]
        d1, d2, rhs = p11 - p00, p01 - p10, p10 - p00
        det = -d1[:, 0] * d2[:, 1] + d1[:, 1] * d2[:, 0]
        s_cross = (-rhs[:, 0] * d2[:, 1] + rhs[:, 1] * d2[:, 0]) / det
        centre = p00 + s_cross[:, None] * d1
        nodes = np.concatenate([ring, centre])
        c = n_theta * (n_r + 1) + j * n_theta + i
        tris = np.concatenate(
            [
                np.stack([n00, n10, c], 1),
                np.stack([n10, n11, c], 1),
                np.stack([n11, n01, c], 1),
                np.stack([n01, n00, c], 1),
            ]
        )
        layer = np.tile(j, 4)
    else:
        nodes = ring
        if pattern == "one-way":
            flip = np.zeros_like(i, dtype=bool)
        else:
            flip = (i + j) % 2 == 1
        tris = _split_quads(n00, n10, n11, n01, flip)
        layer = np.tile(j, 2)

    tris = tris[:, [0, 2, 1]]  # counter-clockwise in the (x, y) plane

    inner_nodes = np.arange(n_theta)
    outer_nodes = n_r * n_theta + np.arange(n_theta)
    outer_edges = np.stack([outer_nodes, np.roll(outer_nodes, -1)], 1)
    # clockwise loop listed in traversal order: (0, n−1), (n−1, n−2), …, (1, 0)
    inner_edges = np.stack([np.roll(inner_nodes, -1), inner_nodes], 1)[::-1].copy()
    mesh = AnnulusMesh(
        nodes=nodes,
        triangles=tris.astype(np.int64),
        inner_edges=inner_edges,
        outer_edges=outer_edges,
        inner_nodes=inner_nodes,
        outer_nodes=outer_nodes,
        element_layer=layer.astype(np.int64),
        ab=float(ab),
        n_theta=n_theta,
        n_r=n_r,
        pattern=pattern,
        grading=float(grading),
        clustering=float(clustering),
        ring_radii=R if rings or radii is not None else None,
        interface_rings=rings,
    )
    if np.any(mesh.element_areas() <= 0):
        raise AssertionError("internal error: a mesh triangle is not counter-clockwise")
    return mesh


#: Most angular doublings accepted by :func:`banded_annulus_mesh`.
MAX_LEVELS = 4


def banded_annulus_mesh(ab: float, n_theta: int = 128, levels: int = 2,
                        band_layers: int = 4, aspect: float = 1.0,
                        outer_aspect: float | None = None) -> AnnulusMesh:
    """Annulus mesh refined toward the inner surface in both directions.

    Unlike :func:`annulus_mesh`, whose angular count is the same on every ring, this mesh
    has n_theta·2^levels cells around the inner surface and n_theta around the outer one:
    the angular count halves across ``levels`` transition layers going outward. This is the
    mesh for a crease, a feature of a few cells at the inner surface whose onset depends on
    how small a crease the mesh can carry, at a fraction of the cost of refining everywhere.

    Rings (inner first) are built outward from R = A:

    - each band k = 0 … levels − 1 (n_k = n_theta·2^(levels−k) cells) has ``band_layers``
      layers of alternating-diagonal quads ("union jack", as :func:`annulus_mesh`), each
      layer's radial thickness ``aspect`` times the angular cell size 2πR/n_k at its inner
      radius (geometric spacing: R grows by the factor 1 + 2π·aspect/n_k per layer);
    - a transition layer 1.5 times as thick follows, in which each coarse cell is split into
      three triangles, (f₀, f₁, c₀), (f₁, c₁, c₀), (f₁, f₂, c₁), f the fine nodes at
      angles 2π(2c, 2c+1, 2c+2)/n_k and c those at 2π(c, c+1)/(n_k/2) on the next ring;
    - the outer band (n_theta cells) fills the rest to R = B with geometric spacing as
      close to that rule, with ``outer_aspect`` in place of ``aspect``, as an integer number
      of layers (≥ 1) allows. Thin refined cells (aspect < 1) with near-square outer ones
      (outer_aspect = 1) put the radial resolution at the inner surface, where the crease
      is, without paying for it in the smooth outer part of the wall.

    Connectivity depends only on (n_theta, levels, band_layers, aspect, outer_aspect, A/B)
    — through the layer count of the outer band; with levels = 0 the mesh is :func:`annulus_mesh`'s
    alternating pattern with near-square cells.

    The transition layers break the rotational symmetry down to the outer count's: under
    uniform growth the discrete wall-supported state is not exactly axisymmetric, the inner
    radius ripples with period 2π/n_theta (A/B = 0.6, one level, g = 1.1: 2.4·10⁻³ B peak to
    peak at n_theta = 64, 9.4·10⁻⁴ B at 128), a built-in imperfection of that mode next to
    any imposed one. Energies compared on one such mesh share it.

    Args:
        ab: A/B in (0, 1).
        n_theta: cells around the outer surface (even, ≥ 16).
        levels: angular doublings toward the inner surface, 0 … MAX_LEVELS.
        band_layers: quad layers per refined band (≥ 1).
        aspect: radial / angular cell size in the refined bands, in [0.25, 4].
        outer_aspect: the same for the outer band, in [0.25, 4]; None (default) is ``aspect``.

    Returns:
        An :class:`AnnulusMesh` with ``ring_counts`` and ``ring_radii`` set; ``element_layer``
        numbers the element layers 0 … n_r − 1 from the inner surface (transitions included).

    Raises:
        ValueError: on bad arguments, or when the refined bands do not fit in the wall.
    """
    if not (np.isfinite(ab) and 0.0 < ab < 1.0):
        raise ValueError(f"A/B must lie in (0, 1); got {ab}")
    if int(n_theta) != n_theta or n_theta < MIN_N_THETA or n_theta % 2:
        raise ValueError(f"n_theta must be an even integer ≥ {MIN_N_THETA}; got {n_theta}")
    if int(levels) != levels or not 0 <= levels <= MAX_LEVELS:
        raise ValueError(f"levels must be an integer in [0, {MAX_LEVELS}]; got {levels}")
    if int(band_layers) != band_layers or band_layers < 1:
        raise ValueError(f"band_layers must be an integer ≥ 1; got {band_layers}")
    if not (np.isfinite(aspect) and 0.25 <= aspect <= 4.0):
        raise ValueError(f"aspect must lie in [0.25, 4]; got {aspect}")
    outer_aspect = aspect if outer_aspect is None else outer_aspect
    if not (np.isfinite(outer_aspect) and 0.25 <= outer_aspect <= 4.0):
        raise ValueError(f"outer_aspect must lie in [0.25, 4]; got {outer_aspect}")
    n_theta, levels, band_layers = int(n_theta), int(levels), int(band_layers)

    radii, counts = [float(ab)], [n_theta * 2 ** levels]
    for k in range(levels):
        n_k = counts[-1]
        for _ in range(band_layers):
            radii.append(radii[-1] * (1.0 + 2.0 * np.pi * aspect / n_k))
            counts.append(n_k)
        radii.append(radii[-1] * (1.0 + 1.5 * 2.0 * np.pi * aspect / n_k))
        counts.append(n_k // 2)
    if radii[-1] >= 1.0 - 1e-9:
        raise ValueError(f"{levels} refined bands of {band_layers} layers do not fit in the wall "
                         f"of A/B = {ab} (they reach R = {radii[-1]:.4f} B); use fewer levels "
                         f"or layers, or a smaller aspect")
    q = 1.0 + 2.0 * np.pi * outer_aspect / n_theta
    m = max(1, int(round(np.log(1.0 / radii[-1]) / np.log(q))))
    radii.extend(radii[-1] * (1.0 / radii[-1]) ** (np.arange(1, m + 1) / m))
    counts.extend([n_theta] * m)
    radii[-1] = 1.0
    radii = np.asarray(radii)
    counts = np.asarray(counts, np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])

    nodes = np.concatenate([
        np.stack([R * np.cos(2 * np.pi * np.arange(n) / n), R * np.sin(2 * np.pi * np.arange(n) / n)], 1)
        for R, n in zip(radii, counts)])
    tris, layer = [], []
    for j in range(len(counts) - 1):
        n_in, n_out, o_in, o_out = counts[j], counts[j + 1], offsets[j], offsets[j + 1]
        if n_in == n_out:
            i = np.arange(n_in)
            ip = (i + 1) % n_in
            n00, n10, n11, n01 = o_in + i, o_in + ip, o_out + ip, o_out + i
            t = _split_quads(n00, n10, n11, n01, (i + j) % 2 == 1)
        else:  # n_in == 2 n_out
            c = np.arange(n_out)
            f0, f1, f2 = o_in + 2 * c, o_in + 2 * c + 1, o_in + (2 * c + 2) % n_in
            c0, c1 = o_out + c, o_out + (c + 1) % n_out
            t = np.concatenate([np.stack([f0, f1, c0], 1), np.stack([f1, c1, c0], 1),
                                np.stack([f1, f2, c1], 1)])
        tris.append(t)
        layer.append(np.full(t.shape[0], j))
    tris = np.concatenate(tris).astype(np.int64)
    x = nodes[tris]
    d1, d2 = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]
    cw = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
    tris[cw] = tris[cw][:, [0, 2, 1]]

    inner_nodes = np.arange(counts[0])
    outer_nodes = offsets[-2] + np.arange(counts[-1])
    mesh = AnnulusMesh(
        nodes=nodes, triangles=tris,
        inner_edges=np.stack([np.roll(inner_nodes, -1), inner_nodes], 1)[::-1].copy(),
        outer_edges=np.stack([outer_nodes, np.roll(outer_nodes, -1)], 1),
        inner_nodes=inner_nodes, outer_nodes=outer_nodes,
        element_layer=np.concatenate(layer).astype(np.int64),
        ab=float(ab), n_theta=n_theta, n_r=len(counts) - 1, pattern="alternating",
        grading=float("nan"), clustering=0.0,
        ring_counts=tuple(int(n) for n in counts), ring_radii=radii)
    if np.any(mesh.element_areas() <= 0):
        raise AssertionError("internal error: a degenerate triangle in the banded mesh")
    return mesh
