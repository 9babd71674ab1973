"""Sponge shapes in their body frame: the signed distance the lattice is cut by and the map that
moves its boundary nodes onto the surface (docs/physics.md, "Sponge", "A lattice that conforms").

Each shape gives `distance(points) -> (n,)` in m (negative inside) and `project(points, reach) -> (n, 3)`,
a point on the surface for every point: the closest one, but where faces meet at an edge or a
corner within `reach`, the point of the edge or corner (so a box's lattice keeps its edges).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
import warp as wp

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})


@dataclasses.dataclass
class Shape:
  """half: (3,) half extents of the shape's bounding box, m; distance, project: as above."""

  half: np.ndarray
  distance: Callable[[np.ndarray], np.ndarray]
  project: Callable[[np.ndarray], np.ndarray]
  volume: float | None = None  # m^3, where known in closed form


def box(half) -> Shape:
  h = np.asarray(half, dtype=float)

  def distance(p):
    q = np.abs(p) - h
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(1), 0.0)

  def project(p, reach):
    # each coordinate within reach of its face goes onto it: near an edge or a corner, onto that
    out = np.clip(p, -h, h)
    near = h - np.abs(out) < reach
    return np.where(near, np.sign(out + (out == 0.0)) * h, out)

  return Shape(h, distance, project, float(np.prod(2 * h)))


def sphere(r: float) -> Shape:
  def project(p, reach):
    n = np.linalg.norm(p, axis=1, keepdims=True)
    d = np.where(n > 0.0, p / np.maximum(n, 1e-30), np.array([0.0, 0.0, 1.0]))
    return d * r

  return Shape(np.full(3, r), lambda p: np.linalg.norm(p, axis=1) - r, project, 4.0 / 3.0 * np.pi * r**3)


def _ellipsoid_closest(p, s):
  """Closest points on the ellipsoid with semi-axes s: x_i = p_i s_i^2 / (s_i^2 + t) where
  sum (x_i / s_i)^2 = 1, t > -min s_i^2 by Newton's method, which climbs to the root of this
  convex, falling function from its left without overshooting."""
  s2 = s**2
  # where one axis' term alone is 1: left of the root
  t = np.maximum((np.abs(p) * s - s2).max(1), -s2.min() * (1.0 - 1e-9))
  for _ in range(50):
    q = p * s / (s2 + t[:, None])
    g = (q**2).sum(1) - 1.0
    dg = -2.0 * (q**2 / (s2 + t[:, None])).sum(1)
    t = t - g / np.where(dg < 0.0, dg, -1.0)
  return p * s2 / (s2 + t[:, None])


def ellipsoid(size) -> Shape:
  s = np.asarray(size, dtype=float)

  def distance(p):
    inside = np.linalg.norm(p / s, axis=1) < 1.0
    return np.where(inside, -1.0, 1.0) * np.linalg.norm(p - _ellipsoid_closest(p, s), axis=1)

  return Shape(s, distance, lambda p, reach: _ellipsoid_closest(p, s), 4.0 / 3.0 * np.pi * np.prod(s))


def cylinder(r: float, half_height: float) -> Shape:
  def distance(p):
    q = np.stack([np.hypot(p[:, 0], p[:, 1]) - r, np.abs(p[:, 2]) - half_height], 1)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(1), 0.0)

  def project(p, reach):
    rho = np.hypot(p[:, 0], p[:, 1])
    radial = np.where(rho[:, None] > 0.0, p[:, :2] / np.maximum(rho, 1e-30)[:, None], np.array([1.0, 0.0]))
    z = np.clip(p[:, 2], -half_height, half_height)
    z = np.where(half_height - np.abs(z) < reach, np.sign(z + (z == 0.0)) * half_height, z)
    rho = np.where(r - np.minimum(rho, r) < reach, r, rho)
    out = np.concatenate([radial * rho[:, None], z[:, None]], 1)
    return out

  return Shape(np.array([r, r, half_height]), distance, project, np.pi * r**2 * 2 * half_height)


def capsule(r: float, half_length: float) -> Shape:
  def axis_point(p):
    z = np.clip(p[:, 2], -half_length, half_length)
    return np.stack([0 * z, 0 * z, z], 1)

  def project(p, reach):
    a = axis_point(p)
    d = p - a
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return a + np.where(n > 0.0, d / np.maximum(n, 1e-30), np.array([1.0, 0.0, 0.0])) * r

  volume = np.pi * r**2 * 2 * half_length + 4.0 / 3.0 * np.pi * r**3
  return Shape(np.array([r, r, r + half_length]), lambda p: np.linalg.norm(p - axis_point(p), axis=1) - r, project, volume)


@wp.kernel
def _closest_on_mesh(
  mesh: wp.uint64, reach: float, jitter: float, x_in: wp.array(dtype=wp.vec3),
  closest_out: wp.array(dtype=wp.vec3), sign_out: wp.array(dtype=float),
  planes_out: wp.array(dtype=wp.mat33), offsets_out: wp.array(dtype=wp.vec3),
):
  i = wp.tid()
  x = x_in[i]
  q = wp.mesh_query_point_sign_winding_number(mesh, x, 1.0e6)
  closest_out[i] = x
  if q.result:
    closest_out[i] = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
  # the winding number can take the wrong side for a point exactly in the plane of an edge
  # (lattice nodes on a symmetry plane of the mesh): the majority of three nudged queries
  votes = float(0.0)
  for k in range(3):
    e = wp.vec3(0.0)
    e[k] = jitter
    e[(k + 1) % 3] = 0.5 * jitter
    qk = wp.mesh_query_point_sign_winding_number(mesh, x + e, 1.0e6)
    if qk.result:
      votes += qk.sign
  sign_out[i] = wp.where(votes < 0.0, -1.0, 1.0)
  # the planes of the faces within reach, summed as n n^T and n (n . v): where faces meet at an
  # edge or a corner, the point closest to all their planes is on it
  m = wp.mesh_get(mesh)
  a = wp.mat33(0.0)
  b = wp.vec3(0.0)
  sq = wp.mesh_query_sphere(mesh, x, reach)
  f = int(0)
  while wp.mesh_query_next(sq, f):
    v0 = m.points[m.indices[3 * f]]
    v1 = m.points[m.indices[3 * f + 1]]
    v2 = m.points[m.indices[3 * f + 2]]
    n = wp.cross(v1 - v0, v2 - v0)
    ln = wp.length(n)
    if ln > 0.0:
      n = n / ln
      a += wp.outer(n, n)
      b += n * wp.dot(n, v0)
  planes_out[i] = a
  offsets_out[i] = b


def mesh(verts: np.ndarray, faces: np.ndarray, device) -> Shape:
  """A closed, outward-wound triangle mesh; inside by winding number."""
  verts = np.asarray(verts, dtype=np.float32)
  m = wp.Mesh(
    points=wp.array(verts, dtype=wp.vec3, device=device),
    indices=wp.array(np.asarray(faces, dtype=np.int32).ravel(), dtype=int, device=device),
  )

  jitter = 1e-6 * float(np.abs(verts).max())

  def query(p, reach=0.0):
    n = len(p)
    x = wp.array(np.asarray(p, dtype=np.float32), dtype=wp.vec3, device=device)
    c = wp.zeros(n, dtype=wp.vec3, device=device)
    s = wp.zeros(n, dtype=float, device=device)
    a = wp.zeros(n, dtype=wp.mat33, device=device)
    b = wp.zeros(n, dtype=wp.vec3, device=device)
    if n:
      wp.launch(_closest_on_mesh, dim=n, inputs=[m.id, float(reach), jitter, x], outputs=[c, s, a, b], device=device)
    return c.numpy().astype(float), s.numpy().astype(float), a.numpy().astype(float), b.numpy().astype(float)

  def distance(p):
    c, s, _, _ = query(p)
    return s * np.linalg.norm(np.asarray(p) - c, axis=1)

  def project(p, reach):
    c, _, a, b = query(p, reach)
    # where two or three planes meet (eigenvalues of sum n n^T over a tenth of the largest),
    # least squares over them from the closest point, in the directions they fix; on one face,
    # flat or curved, the closest point
    w, u = np.linalg.eigh(a)
    keep = w > 0.1 * w[:, -1:]
    r = b - np.einsum("nij,nj->ni", a, c)
    coef = np.einsum("nji,nj->ni", u, r) / np.where(keep, w, 1.0) * keep
    out = c + np.einsum("nij,nj->ni", u, coef)
    face = keep.sum(1) < 2
    out[face] = c[face]
    far = np.linalg.norm(out - c, axis=1) > 2.0 * reach  # planes nearly parallel: keep the closest point
    out[far] = c[far]
    return out

  tri = verts[np.asarray(faces)].astype(float)
  volume = float(np.einsum("ij,ij->", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0)
  shape = Shape(np.abs(verts).max(0).astype(float), distance, project, volume)
  shape.mesh = m  # keeps the BVH alive with the closures
  return shape
