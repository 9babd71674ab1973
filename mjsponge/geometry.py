"""Signed distance to MuJoCo geoms and their per-substep kinematic poses.

Sponge nodes and fluid particles see rigid geoms as boundaries. A geom's
signed distance and outward normal are evaluated in the geom's own frame;
meshes use their true triangles through a Warp BVH (so a concave bowl is
concave), never their convex hull.
"""

from __future__ import annotations

import dataclasses
import warnings

import mujoco
import numpy as np
import warp as wp

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

GEOM_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
GEOM_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
GEOM_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
GEOM_ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
GEOM_CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
GEOM_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
GEOM_MESH = int(mujoco.mjtGeom.mjGEOM_MESH)

SUPPORTED = (GEOM_PLANE, GEOM_SPHERE, GEOM_CAPSULE, GEOM_ELLIPSOID, GEOM_CYLINDER, GEOM_BOX, GEOM_MESH)

# the same, as the kernels see them
_PLANE = wp.constant(GEOM_PLANE)
_SPHERE = wp.constant(GEOM_SPHERE)
_CAPSULE = wp.constant(GEOM_CAPSULE)
_ELLIPSOID = wp.constant(GEOM_ELLIPSOID)
_CYLINDER = wp.constant(GEOM_CYLINDER)
_BOX = wp.constant(GEOM_BOX)
_MESH = wp.constant(GEOM_MESH)


@wp.struct
class Colliders:
  """Rigid geoms that fluid and sponge collide with (static per model).

  Arrays have shape (ncollider,) unless noted.
  """

  geom: wp.array(dtype=int)  # MuJoCo geom id
  body: wp.array(dtype=int)  # MuJoCo body id of the geom
  rootbody: wp.array(dtype=int)  # root body id (cvel is taken about its subtree com)
  gtype: wp.array(dtype=int)  # mjtGeom
  size: wp.array(dtype=wp.vec3)  # MuJoCo geom_size
  rbound: wp.array(dtype=float)  # bounding sphere radius about the geom centre (0 for planes)
  mesh: wp.array(dtype=wp.uint64)  # Warp mesh id for meshes, else 0
  friction: wp.array(dtype=float)  # sliding friction
  # (nworld, ncollider) the impulses (N s; torque about the body's com) the water and the
  # sponges gave each collider so far this step: the per-geom force readout
  # (`Simulation.geom_wrench`); (1, 1) until the simulation sizes it
  impulse: wp.array2d(dtype=wp.spatial_vector)


@wp.struct
class ColliderPoses:
  """Geom poses at one instant of a substep, shape (nworld, ncollider)."""

  pos: wp.array2d(dtype=wp.vec3)
  rot: wp.array2d(dtype=wp.mat33)
  vel: wp.array2d(dtype=wp.vec3)  # linear velocity of the geom centre
  omega: wp.array2d(dtype=wp.vec3)  # angular velocity (world frame)
  com: wp.array2d(dtype=wp.vec3)  # the body's centre of mass, moved with the body


@dataclasses.dataclass
class ColliderSet:
  """Host-side owner of the collider arrays and the Warp meshes they refer to.

  The first `ncollider` are boundaries for water and sponges; after them come the geoms that only
  hold pinned sponge nodes (a clamp that collides with nothing), posed like the others.
  """

  ncollider: int
  colliders: Colliders
  meshes: list  # keeps wp.Mesh objects alive
  geom_ids: np.ndarray

  @property
  def nposed(self) -> int:
    """Colliders whose poses each substep computes: the boundaries and the pin-only geoms."""
    return len(self.geom_ids)


def collides_with_default(contype: int, conaffinity: int) -> bool:
  """True if a geom would collide with one of contype = conaffinity = 1."""
  return bool((contype & 1) or (conaffinity & 1))


def build_colliders(mjm: mujoco.MjModel, device, exclude_geoms=(), pin_only_geoms=()) -> ColliderSet:
  """The scene's boundaries (geoms that collide with a geom of contype = conaffinity = 1, but
  `exclude_geoms`), then `pin_only_geoms` (non-colliding geoms that pin sponges)."""
  ids, meshes, mesh_ids = [], [], []
  mesh_cache = {}
  boundary = [g for g in range(mjm.ngeom)
              if collides_with_default(int(mjm.geom_contype[g]), int(mjm.geom_conaffinity[g])) and g not in exclude_geoms]
  pin_only = [g for g in pin_only_geoms if g not in boundary]
  for g in boundary + pin_only:
    t = int(mjm.geom_type[g])
    if t not in SUPPORTED:
      name = mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_GEOM, g) or f"#{g}"
      warnings.warn(f"mjsponge: geom '{name}' of type {mujoco.mjtGeom(t).name} is not a boundary for fluid or sponge")
      continue
    mid = 0
    if t == GEOM_MESH:
      dataid = int(mjm.geom_dataid[g])
      if dataid not in mesh_cache:
        va, vn = mjm.mesh_vertadr[dataid], mjm.mesh_vertnum[dataid]
        fa, fn = mjm.mesh_faceadr[dataid], mjm.mesh_facenum[dataid]
        verts = np.asarray(mjm.mesh_vert[va : va + vn], dtype=np.float32)
        faces = np.asarray(mjm.mesh_face[fa : fa + fn], dtype=np.int32).reshape(-1)
        mesh = wp.Mesh(points=wp.array(verts, dtype=wp.vec3, device=device), indices=wp.array(faces, dtype=int, device=device))
        meshes.append(mesh)
        mesh_cache[dataid] = mesh.id
      mid = mesh_cache[dataid]
    ids.append(g)
    mesh_ids.append(mid)
  ids = np.asarray(ids, dtype=np.int32)
  c = Colliders()
  c.geom = wp.array(ids, dtype=int, device=device)
  body = mjm.geom_bodyid[ids].astype(np.int32) if len(ids) else np.zeros(0, np.int32)
  c.body = wp.array(body, dtype=int, device=device)
  c.rootbody = wp.array(mjm.body_rootid[body].astype(np.int32), dtype=int, device=device)
  c.gtype = wp.array(mjm.geom_type[ids].astype(np.int32), dtype=int, device=device)
  c.size = wp.array(mjm.geom_size[ids].astype(np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)
  rb = mjm.geom_rbound[ids].astype(np.float32)
  rb[mjm.geom_type[ids] == GEOM_PLANE] = 0.0
  c.rbound = wp.array(rb, dtype=float, device=device)
  c.mesh = wp.array(np.asarray(mesh_ids, dtype=np.uint64), dtype=wp.uint64, device=device)
  c.friction = wp.array(mjm.geom_friction[ids, 0].astype(np.float32), dtype=float, device=device)
  c.impulse = wp.zeros((1, 1), dtype=wp.spatial_vector, device=device)
  return ColliderSet(len(ids) - len(pin_only), c, meshes, ids)


def make_poses(nworld: int, ncollider: int, device) -> ColliderPoses:
  p = ColliderPoses()
  shape = (nworld, max(ncollider, 1))
  p.pos = wp.zeros(shape, dtype=wp.vec3, device=device)
  p.rot = wp.zeros(shape, dtype=wp.mat33, device=device)
  p.vel = wp.zeros(shape, dtype=wp.vec3, device=device)
  p.omega = wp.zeros(shape, dtype=wp.vec3, device=device)
  p.com = wp.zeros(shape, dtype=wp.vec3, device=device)
  return p


@wp.func
def rotation_from_omega(w: wp.vec3, t: float):
  angle = wp.length(w) * t
  if angle < 1.0e-9:
    return wp.identity(3, dtype=float)
  return wp.quat_to_matrix(wp.quat_from_axis_angle(wp.normalize(w), angle))


@wp.kernel
def poses_between(
  # In:
  poses_a: ColliderPoses,  # at the substep's start
  poses_b: ColliderPoses,  # at its end
  frac: float,  # of the substep
  h: float,  # the substep, s
  # Out:
  poses_out: ColliderPoses,
):
  """Geom poses at a fraction of a substep. Within a substep a body moves with one velocity
  (`couplings.bodies.advance_motion`), so the pose in between is that motion's, not a blend."""
  worldid, cid = wp.tid()
  com_a = poses_a.com[worldid, cid]
  com_b = poses_b.com[worldid, cid]
  omega = poses_b.omega[worldid, cid]
  rot = rotation_from_omega(omega, frac * h)
  com = com_a + (com_b - com_a) * frac
  pos = com + rot @ (poses_a.pos[worldid, cid] - com_a)
  poses_out.com[worldid, cid] = com
  poses_out.pos[worldid, cid] = pos
  poses_out.rot[worldid, cid] = rot @ poses_a.rot[worldid, cid]
  # the velocity of the geom centre about the body's centre of mass where both are now
  poses_out.vel[worldid, cid] = poses_b.vel[worldid, cid] + wp.cross(omega, (pos - com) - (poses_b.pos[worldid, cid] - com_b))
  poses_out.omega[worldid, cid] = omega


@wp.func
def _sd_box(p: wp.vec3, half: wp.vec3):
  q = wp.vec3(wp.abs(p[0]) - half[0], wp.abs(p[1]) - half[1], wp.abs(p[2]) - half[2])
  outside = wp.vec3(wp.max(q[0], 0.0), wp.max(q[1], 0.0), wp.max(q[2], 0.0))
  lo = wp.length(outside)
  inside = wp.min(wp.max(q[0], wp.max(q[1], q[2])), 0.0)
  n = wp.vec3(0.0)
  if lo > 0.0:
    n = wp.vec3(wp.sign(p[0]) * outside[0], wp.sign(p[1]) * outside[1], wp.sign(p[2]) * outside[2]) / lo
  else:
    # nearest face inside
    if q[0] >= q[1] and q[0] >= q[2]:
      n = wp.vec3(wp.sign(p[0]), 0.0, 0.0)
    elif q[1] >= q[2]:
      n = wp.vec3(0.0, wp.sign(p[1]), 0.0)
    else:
      n = wp.vec3(0.0, 0.0, wp.sign(p[2]))
  return wp.vec4(lo + inside, n[0], n[1], n[2])


@wp.func
def _sd_cylinder(p: wp.vec3, r: float, hh: float):
  rho = wp.sqrt(p[0] * p[0] + p[1] * p[1])
  radial = wp.vec3(1.0, 0.0, 0.0)
  if rho > 1.0e-9:
    radial = wp.vec3(p[0] / rho, p[1] / rho, 0.0)
  dr = rho - r
  dz = wp.abs(p[2]) - hh
  sz = wp.sign(p[2])
  if dr > 0.0 and dz > 0.0:
    l = wp.sqrt(dr * dr + dz * dz)
    n = (radial * dr + wp.vec3(0.0, 0.0, sz * dz)) / l
    return wp.vec4(l, n[0], n[1], n[2])
  if dr > dz:
    return wp.vec4(dr, radial[0], radial[1], radial[2])
  return wp.vec4(dz, 0.0, 0.0, sz)


@wp.func
def geom_sdf_local(gtype: int, size: wp.vec3, mesh: wp.uint64, p: wp.vec3, max_dist: float):
  """(signed distance, outward normal) of point p given in the geom frame."""
  if gtype == _PLANE:  # the half-space z < 0 is solid
    return wp.vec4(p[2], 0.0, 0.0, 1.0)
  if gtype == _SPHERE:
    l = wp.length(p)
    n = wp.vec3(0.0, 0.0, 1.0)
    if l > 1.0e-9:
      n = p / l
    return wp.vec4(l - size[0], n[0], n[1], n[2])
  if gtype == _CAPSULE:  # along z
    z = wp.clamp(p[2], -size[1], size[1])
    d = p - wp.vec3(0.0, 0.0, z)
    l = wp.length(d)
    n = wp.vec3(1.0, 0.0, 0.0)
    if l > 1.0e-9:
      n = d / l
    return wp.vec4(l - size[0], n[0], n[1], n[2])
  if gtype == _ELLIPSOID:  # first-order distance estimate, exact on the surface
    q = wp.vec3(p[0] / size[0], p[1] / size[1], p[2] / size[2])
    q2 = wp.vec3(q[0] / size[0], q[1] / size[1], q[2] / size[2])
    k0 = wp.length(q)
    k1 = wp.length(q2)
    if k1 < 1.0e-12:
      m = wp.min(size[0], wp.min(size[1], size[2]))
      return wp.vec4(-m, 0.0, 0.0, 1.0)
    n = q2 / k1
    return wp.vec4(k0 * (k0 - 1.0) / k1, n[0], n[1], n[2])
  if gtype == _CYLINDER:  # along z
    return _sd_cylinder(p, size[0], size[1])
  if gtype == _BOX:
    return _sd_box(p, size)
  if gtype == _MESH:
    mq = wp.mesh_query_point_sign_normal(mesh, p, max_dist)
    if not mq.result:
      return wp.vec4(max_dist, 0.0, 0.0, 1.0)
    cp = wp.mesh_eval_position(mesh, mq.face, mq.u, mq.v)
    dm = p - cp
    lm = wp.length(dm)
    nm = wp.mesh_eval_face_normal(mesh, mq.face)
    if lm > 1.0e-6:
      nm = dm * (mq.sign / lm)
    return wp.vec4(mq.sign * lm, nm[0], nm[1], nm[2])
  return wp.vec4(max_dist, 0.0, 0.0, 1.0)


@wp.func
def collider_sdf(colliders: Colliders, poses: ColliderPoses, worldid: int, cid: int, x: wp.vec3, max_dist: float):
  """(signed distance, world-frame outward normal) of world point x to collider cid.

  Returns distance >= max_dist without evaluating the shape when x is clearly far.
  """
  gpos = poses.pos[worldid, cid]
  gtype = colliders.gtype[cid]
  r = x - gpos
  if gtype != _PLANE:
    if wp.length(r) > colliders.rbound[cid] + max_dist:
      return wp.vec4(max_dist, 0.0, 0.0, 1.0)
  rot = poses.rot[worldid, cid]
  local = wp.transpose(rot) @ r
  s = geom_sdf_local(gtype, colliders.size[cid], colliders.mesh[cid], local, max_dist)
  n = rot @ wp.vec3(s[1], s[2], s[3])
  return wp.vec4(s[0], n[0], n[1], n[2])


@wp.func
def add_body_impulse(
  colliders: Colliders,
  poses: ColliderPoses,
  worldid: int,
  cid: int,
  x: wp.vec3,
  impulse: wp.vec3,
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  """Adds an impulse (N s) at world point x to the body of collider cid (world body: dropped) and
  to the collider's own readout."""
  t = wp.cross(x - poses.com[worldid, cid], impulse)
  if worldid < colliders.impulse.shape[0] and cid < colliders.impulse.shape[1]:
    wp.atomic_add(colliders.impulse, worldid, cid, wp.spatial_vector(impulse, t))
  body = colliders.body[cid]
  if body == 0:
    return
  wp.atomic_add(body_impulse, worldid, body, wp.spatial_vector(impulse, t))


@wp.func
def collider_point_velocity(poses: ColliderPoses, worldid: int, cid: int, x: wp.vec3):
  return poses.vel[worldid, cid] + wp.cross(poses.omega[worldid, cid], x - poses.pos[worldid, cid])


@wp.kernel
def clearance(
  colliders: Colliders,
  ncollider: int,
  poses: ColliderPoses,
  max_dist: float,
  x_in: wp.array(dtype=wp.vec3),
  dist_out: wp.array(dtype=float),
):
  """Smallest signed distance from each point to any collider (world 0's poses)."""
  i = wp.tid()
  d = max_dist
  for cid in range(ncollider):
    d = wp.min(d, collider_sdf(colliders, poses, 0, cid, x_in[i], max_dist)[0])
  dist_out[i] = d


def host_poses(cs: ColliderSet, mjd: mujoco.MjData, device) -> ColliderPoses:
  """Collider poses of a host MjData (after kinematics), as a one-world ColliderPoses."""
  p = make_poses(1, cs.nposed, device)
  if cs.nposed:
    ids = cs.geom_ids
    body = cs.colliders.body.numpy()
    p.pos = wp.array(mjd.geom_xpos[ids][None].astype(np.float32), dtype=wp.vec3, device=device)
    p.rot = wp.array(mjd.geom_xmat[ids].reshape(1, -1, 3, 3).astype(np.float32), dtype=wp.mat33, device=device)
    p.com = wp.array(mjd.xipos[body][None].astype(np.float32), dtype=wp.vec3, device=device)
  return p


def points_clearance(cs: ColliderSet, mjd: mujoco.MjData, points: np.ndarray, max_dist: float, device) -> np.ndarray:
  if cs.ncollider == 0 or len(points) == 0:
    return np.full(len(points), max_dist)
  out = wp.zeros(len(points), dtype=float, device=device)
  x = wp.array(points.astype(np.float32), dtype=wp.vec3, device=device)
  poses = host_poses(cs, mjd, device)
  wp.launch(clearance, dim=len(points), inputs=[cs.colliders, cs.ncollider, poses, max_dist, x], outputs=[out], device=device)
  return out.numpy()


def build_colliders_subset(cs: ColliderSet, index: list, device) -> Colliders:
  """A Colliders struct holding only the listed colliders of cs."""
  idx = np.asarray(index, dtype=np.int32)
  c = Colliders()
  for field in ("geom", "body", "rootbody", "gtype", "size", "rbound", "mesh", "friction"):
    arr = getattr(cs.colliders, field)
    setattr(c, field, wp.array(arr.numpy()[idx], dtype=arr.dtype, device=device))
  c.impulse = wp.zeros((1, 1), dtype=wp.spatial_vector, device=device)
  return c


@wp.kernel
def _inside_flags(mesh: wp.uint64, x_in: wp.array(dtype=wp.vec3), inside_out: wp.array(dtype=int)):
  i = wp.tid()
  q = wp.mesh_query_point_sign_winding_number(mesh, x_in[i], 1.0e6)
  inside_out[i] = 0
  if q.result and q.sign < 0.0:
    inside_out[i] = 1


def enclosed_volume(x: np.ndarray, tri: np.ndarray) -> np.ndarray:
  """(nworld,) volume enclosed by the outward triangles tri over the points x (nworld, n, 3)."""
  x = x - x.mean(1, keepdims=True)  # about the centroid: float32 positions far from the origin stay accurate
  a, b, c = x[:, tri[:, 0]], x[:, tri[:, 1]], x[:, tri[:, 2]]
  return np.einsum("wij,wij->w", a, np.cross(b, c)) / 6.0


def points_inside(verts: np.ndarray, tris: np.ndarray, points: np.ndarray, device) -> np.ndarray:
  """Boolean (npoint,): inside the closed, outward-wound triangle surface (verts, tris)."""
  if len(points) == 0:
    return np.zeros(0, dtype=bool)
  mesh = wp.Mesh(
    points=wp.array(np.asarray(verts, dtype=np.float32), dtype=wp.vec3, device=device),
    indices=wp.array(np.asarray(tris, dtype=np.int32).ravel(), dtype=int, device=device),
  )
  out = wp.zeros(len(points), dtype=int, device=device)
  x = wp.array(np.asarray(points, dtype=np.float32), dtype=wp.vec3, device=device)
  wp.launch(_inside_flags, dim=len(points), inputs=[mesh.id, x], outputs=[out], device=device)
  return out.numpy().astype(bool)
