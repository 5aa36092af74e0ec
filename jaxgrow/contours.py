"""Closed curves as the inverse problem sees them: area, trigonometric refinement, and the
signed distance of points to a polygon (all jnp, differentiable in the curve).

A curve is an (n, 2) array of points, counter-clockwise, closed implicitly (the last point
joins the first)."""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["polygon_area", "trig_refine", "signed_distances"]


def polygon_area(c):
    """Shoelace area of a closed counter-clockwise polygon c (n, 2)."""
    cn = jnp.roll(c, -1, axis=0)
    return 0.5 * jnp.sum(c[:, 0] * cn[:, 1] - cn[:, 0] * c[:, 1])


def trig_refine(c, m: int):
    """(n·m, 2) the closed curve through c (n, 2) by trigonometric interpolation, sampled m
    times more finely: z = x + iy is zero-padded in Fourier space (the Nyquist term split in
    two), so the refined curve passes through every c_i (at every m-th sample).

    Why. The deformed inner nodes are equally spaced in the reference angle, and a smooth lumen
    is represented far better by their interpolant than by their polygon: observed points on
    the true curve lie outside each chord by up to r(1 − cos(π/n)) (1.2e-3 r for n = 64), a
    bias of ~2.5e-4 in a fitted uniform g on 64×8 that the refinement removes (measured:
    −2.5e-4 → −1e-5). For a creased contour (corners) use m = 1: the interpolant rings."""
    m = int(m)
    if m <= 1:
        return c
    n = c.shape[0]
    Z = jnp.fft.fft(c[:, 0] + 1j * c[:, 1])
    h = n // 2
    if n % 2 == 0:
        Zp = jnp.concatenate([Z[:h], 0.5 * Z[h:h + 1], jnp.zeros(n * (m - 1) - 1, Z.dtype),
                              0.5 * Z[h:h + 1], Z[h + 1:]])
    else:
        Zp = jnp.concatenate([Z[:h + 1], jnp.zeros(n * (m - 1), Z.dtype), Z[h + 1:]])
    z = jnp.fft.ifft(Zp) * m
    return jnp.stack([z.real, z.imag], axis=1)


def signed_distances(points, c):
    """(M,) signed distance of points (M, 2) to the closed CCW polygon c (n, 2); > 0 outside
    the polygon (toward the wall). Smooth in c except where the closest segment switches."""
    a = c
    b = jnp.roll(c, -1, axis=0)
    e = b - a  # (n, 2)
    ee = jnp.sum(e * e, axis=1)
    pa = points[:, None, :] - a[None]  # (M, n, 2)
    t = jnp.sum(pa * e[None], axis=2) / ee[None]
    tc = jnp.clip(t, 0.0, 1.0)
    d = pa - tc[..., None] * e[None]
    d2 = jnp.sum(d * d, axis=2)
    k = jnp.argmin(d2, axis=1)
    m = jnp.arange(points.shape[0])
    n = jnp.stack([e[:, 1], -e[:, 0]], axis=1) / jnp.sqrt(ee)[:, None]  # outward for CCW
    normal_dist = jnp.sum(pa[m, k] * n[k], axis=1)
    interior = (t[m, k] > 0.0) & (t[m, k] < 1.0)
    dk2 = d2[m, k]
    safe = jnp.sqrt(jnp.where(interior | (dk2 <= 0), 1.0, dk2))
    return jnp.where(interior, normal_dist, jnp.sign(normal_dist) * safe)
