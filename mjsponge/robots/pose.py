"""A sponge's pose from its nodes, per world, on the device: centroid, principal axes (PCA of the
node positions), spread and extent along them. For controllers and observations."""

from __future__ import annotations

import dataclasses
from typing import Optional

import warp as wp

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})


@dataclasses.dataclass
class SpongePose:
  """Pose estimate of one sponge in every world (device arrays, live: `update` rewrites them).

  Attributes:
    centroid: (nworld,) vec3, mean node position, m.
    velocity: (nworld,) vec3, mean node velocity, m/s.
    axes: (nworld,) mat33, principal axes as columns, by decreasing variance; right-handed, and
      axes 0 and 1 each turned so that their largest-magnitude component is positive.
    variance: (nworld,) vec3, node position variance along each axis, m^2 (eigenvalues of the
      covariance, population normalisation 1/n).
    extent: (nworld,) vec3, max - min of the node positions projected on each axis, m.
    center: (nworld,) vec3, centre of that extent box (midpoint of min and max on each axis), m.
    quat: (nworld,) vec4, the rotation whose matrix is `axes`, MuJoCo order (w, x, y, z).
  """

  centroid: wp.array
  velocity: wp.array
  axes: wp.array
  variance: wp.array
  extent: wp.array
  center: wp.array
  quat: wp.array

  def numpy(self) -> dict:
    """Host copies: {field: numpy array (nworld, ...)}."""
    return {f.name: getattr(self, f.name).numpy().copy() for f in dataclasses.fields(self)}


@wp.func
def _canonical(a: wp.vec3) -> wp.vec3:
  """a, or -a, so that the component of largest magnitude is positive."""
  m = a[0]
  if wp.abs(a[1]) > wp.abs(m):
    m = a[1]
  if wp.abs(a[2]) > wp.abs(m):
    m = a[2]
  if m < 0.0:
    return -a
  return a


@wp.kernel
def _sponge_pose(
  # In:
  x_in: wp.array2d(dtype=wp.vec3),
  v_in: wp.array2d(dtype=wp.vec3),
  # Out:
  centroid_out: wp.array(dtype=wp.vec3),
  velocity_out: wp.array(dtype=wp.vec3),
  axes_out: wp.array(dtype=wp.mat33),
  variance_out: wp.array(dtype=wp.vec3),
  extent_out: wp.array(dtype=wp.vec3),
  center_out: wp.array(dtype=wp.vec3),
  quat_out: wp.array(dtype=wp.vec4),
):
  worldid = wp.tid()
  n = x_in.shape[1]
  inv = 1.0 / float(n)
  c = wp.vec3(0.0)
  v = wp.vec3(0.0)
  for i in range(n):
    c += x_in[worldid, i]
    v += v_in[worldid, i]
  c = c * inv
  # covariance about the centroid (second pass: no cancellation in float32)
  cov = wp.mat33(0.0)
  for i in range(n):
    r = x_in[worldid, i] - c
    cov += wp.outer(r, r)
  cov = cov * inv
  q, d = wp.eig3(cov)
  # columns by decreasing eigenvalue
  a0 = wp.vec3(q[0, 0], q[1, 0], q[2, 0])
  a1 = wp.vec3(q[0, 1], q[1, 1], q[2, 1])
  a2 = wp.vec3(q[0, 2], q[1, 2], q[2, 2])
  d0 = d[0]
  d1 = d[1]
  d2 = d[2]
  if d1 > d0:
    t = a0
    a0 = a1
    a1 = t
    s = d0
    d0 = d1
    d1 = s
  if d2 > d1:
    t = a1
    a1 = a2
    a2 = t
    s = d1
    d1 = d2
    d2 = s
  if d1 > d0:
    t = a0
    a0 = a1
    a1 = t
    s = d0
    d0 = d1
    d1 = s
  a0 = _canonical(wp.normalize(a0))
  a1 = _canonical(wp.normalize(a1 - wp.dot(a1, a0) * a0))
  a2 = wp.cross(a0, a1)
  lo = wp.vec3(1.0e30)
  hi = wp.vec3(-1.0e30)
  for i in range(n):
    r = x_in[worldid, i] - c
    p = wp.vec3(wp.dot(r, a0), wp.dot(r, a1), wp.dot(r, a2))
    lo = wp.min(lo, p)
    hi = wp.max(hi, p)
  rot = wp.matrix_from_cols(a0, a1, a2)
  mid = 0.5 * (lo + hi)
  centroid_out[worldid] = c
  velocity_out[worldid] = v * inv
  axes_out[worldid] = rot
  variance_out[worldid] = wp.vec3(d0, d1, d2)
  extent_out[worldid] = hi - lo
  center_out[worldid] = c + rot * mid
  r4 = wp.quat_from_matrix(rot)  # (x, y, z, w)
  quat_out[worldid] = wp.vec4(r4[3], r4[0], r4[1], r4[2])


class SpongePoseEstimator:
  """Preallocated pose of one sponge; `update()` recomputes it from the live node state (one
  launch over nworld, graph-capturable)."""

  def __init__(self, sim, name: str):
    if name not in sim.sponges:
      raise ValueError(f"no sponge named '{name}'; sponges: {', '.join(sim.sponges) or 'none'}")
    self.sim, self.name = sim, name
    nw, dev = sim.nworld, sim.device
    z = lambda dtype: wp.zeros(nw, dtype=dtype, device=dev)
    self.pose = SpongePose(centroid=z(wp.vec3), velocity=z(wp.vec3), axes=z(wp.mat33), variance=z(wp.vec3),
                           extent=z(wp.vec3), center=z(wp.vec3), quat=z(wp.vec4))

  def update(self) -> SpongePose:
    view, p = self.sim.sponges[self.name], self.pose
    wp.launch(
      _sponge_pose, dim=self.sim.nworld, inputs=[view.positions(backend="warp"), view.velocities(backend="warp")],
      outputs=[p.centroid, p.velocity, p.axes, p.variance, p.extent, p.center, p.quat], device=self.sim.device,
    )
    return p


def sponge_pose(sim, name: str, out: Optional[SpongePoseEstimator] = None) -> SpongePose:
  """The pose of sponge `name` in every world, as device arrays (a `SpongePose`).

  Give `out` (a `SpongePoseEstimator` of the same sponge) to reuse its arrays, e.g. in a loop or
  a captured graph; otherwise new arrays are allocated.
  """
  est = out if out is not None else SpongePoseEstimator(sim, name)
  return est.update()
