"""The dry sponge: Strain Based Dynamics (XPBD) on the disphenoid lattice.

Node arrays are flat over worlds, shape (nworld * nnode,), world w owning [w nnode,
(w + 1) nnode). Tet arrays are shared by every world, sorted by colour; a colour pass is one
launch over (nworld, tets of that colour) and touches each node at most once.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import warp as wp

from . import geometry, lattice
from .fluid import Health
from .geometry import ColliderPoses, Colliders, add_body_impulse, collider_point_velocity, collider_sdf

NCON = 7  # constraints per tet: 3 stretch, 3 shear, 1 volume


@wp.struct
class TetModel:
  """Static lattice data shared by all worlds; arrays (ntet,) unless noted."""

  nodes: wp.array(dtype=wp.vec4i)
  qinv: wp.array(dtype=wp.mat33)  # rest-shape inverse of the tet's class (Q0^-1 R^T / l)
  volume: wp.array(dtype=float)  # rest volume V0, m^3
  k_stretch: wp.array(dtype=float)  # normalised stiffnesses, Pa
  k_shear: wp.array(dtype=float)
  k_volume: wp.array(dtype=float)


@wp.struct
class NodeModel:
  """Per node (nnode,), shared by all worlds."""

  mass: wp.array(dtype=float)
  sponge: wp.array(dtype=int)  # which sponge the node belongs to
  pin_collider: wp.array(dtype=int)  # collider index the node is pinned to, or -1
  pin_local: wp.array(dtype=wp.vec3)  # node position in that geom's frame
  friction: wp.array(dtype=float)  # sponge friction coefficient
  no_contact: wp.array2d(dtype=int)  # (nsponge, ncollider): 1 where the geom's body holds the sponge


@wp.func
def _col(m: wp.mat33, i: int):
  return wp.vec3(m[0, i], m[1, i], m[2, i])


@wp.func
def _xpbd(
  x: wp.array(dtype=wp.vec3), ids: wp.vec4i, w: wp.vec4, c: float,
  g0: wp.vec3, g1: wp.vec3, g2: wp.vec3, g3: wp.vec3,
  alpha: float, lam: float,
):
  """One XPBD projection; returns the multiplier's increment."""
  den = w[0] * wp.dot(g0, g0) + w[1] * wp.dot(g1, g1) + w[2] * wp.dot(g2, g2) + w[3] * wp.dot(g3, g3) + alpha
  if den < 1.0e-20:
    return 0.0
  dl = (-c - alpha * lam) / den
  x[ids[0]] = x[ids[0]] + g0 * (w[0] * dl)
  x[ids[1]] = x[ids[1]] + g1 * (w[1] * dl)
  x[ids[2]] = x[ids[2]] + g2 * (w[2] * dl)
  x[ids[3]] = x[ids[3]] + g3 * (w[3] * dl)
  return dl


@wp.func
def _deformation(x: wp.array(dtype=wp.vec3), ids: wp.vec4i, qinv: wp.mat33):
  x0 = x[ids[0]]
  p = wp.matrix_from_cols(x[ids[1]] - x0, x[ids[2]] - x0, x[ids[3]] - x0)
  return p @ qinv


@wp.func
def _pin_reaction(
  nodes: NodeModel, poses: ColliderPoses, colliders: Colliders, worldid: int, local: int, xk: wp.vec3,
  impulse: wp.vec3, body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  cid = nodes.pin_collider[local]
  if cid >= 0:
    add_body_impulse(colliders, poses, worldid, cid, xk, impulse, body_impulse)


@wp.kernel
def solve_color(
  # Model:
  tets: TetModel,
  nodes: NodeModel,
  colliders: Colliders,
  nnode: int,
  first: int,
  dt: float,
  # In:
  poses: ColliderPoses,
  inv_mass: wp.array(dtype=float),  # (nworld * nnode,) this substep's, water dragged along included
  # In/out:
  x: wp.array(dtype=wp.vec3),
  lam: wp.array2d(dtype=float),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  worldid, k = wp.tid()
  t = first + k
  loc = tets.nodes[t]
  base = worldid * nnode
  ids = wp.vec4i(loc[0] + base, loc[1] + base, loc[2] + base, loc[3] + base)
  w = wp.vec4(inv_mass[ids[0]], inv_mass[ids[1]], inv_mass[ids[2]], inv_mass[ids[3]])
  qinv = tets.qinv[t]
  v0 = tets.volume[t]
  dt2 = dt * dt
  # per-node impulses from the constraints, handed to the body where a node is pinned
  imp0 = wp.vec3(0.0)
  imp1 = wp.vec3(0.0)
  imp2 = wp.vec3(0.0)
  imp3 = wp.vec3(0.0)
  for ci in range(NCON):
    f = _deformation(x, ids, qinv)
    g1 = wp.vec3(0.0)
    g2 = wp.vec3(0.0)
    g3 = wp.vec3(0.0)
    c = float(0.0)
    kstiff = float(0.0)
    if ci < 3:  # stretch along rest axis ci
      fi = _col(f, ci)
      li = wp.length(fi)
      if li < 1.0e-9:
        continue
      c = li - 1.0
      u = fi / li
      g1 = u * qinv[0, ci]
      g2 = u * qinv[1, ci]
      g3 = u * qinv[2, ci]
      kstiff = tets.k_stretch[t]
    elif ci < 6:  # shear between rest axes i < j
      i = 0
      j = 1
      if ci == 4:
        j = 2
      if ci == 5:
        i = 1
        j = 2
      fi = _col(f, i)
      fj = _col(f, j)
      li = wp.length(fi)
      lj = wp.length(fj)
      if li < 1.0e-9 or lj < 1.0e-9:
        continue
      sij = wp.dot(fi, fj)
      c = sij / (li * lj)
      di = fj / (li * lj) - fi * (sij / (li * li * li * lj))
      dj = fi / (li * lj) - fj * (sij / (li * lj * lj * lj))
      g1 = di * qinv[0, i] + dj * qinv[0, j]
      g2 = di * qinv[1, i] + dj * qinv[1, j]
      g3 = di * qinv[2, i] + dj * qinv[2, j]
      kstiff = tets.k_shear[t]
    else:  # volume
      f1 = _col(f, 0)
      f2 = _col(f, 1)
      f3 = _col(f, 2)
      c = wp.determinant(f) - 1.0
      cof = wp.matrix_from_cols(wp.cross(f2, f3), wp.cross(f3, f1), wp.cross(f1, f2))
      gm = cof @ wp.transpose(qinv)
      g1 = _col(gm, 0)
      g2 = _col(gm, 1)
      g3 = _col(gm, 2)
      kstiff = tets.k_volume[t]
    g0 = -(g1 + g2 + g3)
    alpha = 1.0 / (kstiff * v0 * dt2)
    li_ = lam[worldid, t * NCON + ci]
    dl = _xpbd(x, ids, w, c, g0, g1, g2, g3, alpha, li_)
    lam[worldid, t * NCON + ci] = li_ + dl
    imp0 += g0 * (dl / dt)
    imp1 += g1 * (dl / dt)
    imp2 += g2 * (dl / dt)
    imp3 += g3 * (dl / dt)
  if w[0] == 0.0:
    _pin_reaction(nodes, poses, colliders, worldid, loc[0], x[ids[0]], imp0, body_impulse)
  if w[1] == 0.0:
    _pin_reaction(nodes, poses, colliders, worldid, loc[1], x[ids[1]], imp1, body_impulse)
  if w[2] == 0.0:
    _pin_reaction(nodes, poses, colliders, worldid, loc[2], x[ids[2]], imp2, body_impulse)
  if w[3] == 0.0:
    _pin_reaction(nodes, poses, colliders, worldid, loc[3], x[ids[3]], imp3, body_impulse)


@wp.kernel
def predict(
  nodes: NodeModel,
  colliders: Colliders,
  nnode: int,
  gravity: wp.vec3,
  dt: float,
  poses_next: ColliderPoses,
  x: wp.array(dtype=wp.vec3),
  v: wp.array(dtype=wp.vec3),
  x_prev: wp.array(dtype=wp.vec3),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  worldid, k = wp.tid()
  i = worldid * nnode + k
  x_prev[i] = x[i]
  cid = nodes.pin_collider[k]
  if cid >= 0:
    # pinned: moves with its geom; the body carries the node's weight and its change of momentum
    target = poses_next.pos[worldid, cid] + poses_next.rot[worldid, cid] @ nodes.pin_local[k]
    vn = (target - x[i]) / dt
    m = nodes.mass[k]
    _pin_reaction(nodes, poses_next, colliders, worldid, k, target, m * gravity * dt - m * (vn - v[i]), body_impulse)
    v[i] = vn
    x[i] = target
  else:
    v[i] = v[i] + gravity * dt
    x[i] = x[i] + v[i] * dt


@wp.kernel
def contacts(
  nodes: NodeModel,
  colliders: Colliders,
  ncollider: int,
  nnode: int,
  margin: float,
  dt: float,
  poses: ColliderPoses,
  inv_mass: wp.array(dtype=float),
  x_prev: wp.array(dtype=wp.vec3),
  x: wp.array(dtype=wp.vec3),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  """Pushes nodes out of rigid geoms with Coulomb friction; the geom's body gets the reaction."""
  worldid, k = wp.tid()
  if nodes.pin_collider[k] >= 0:
    return
  i = worldid * nnode + k
  m = 1.0 / inv_mass[i]
  sp = nodes.sponge[k]
  for cid in range(ncollider):
    if nodes.no_contact[sp, cid] != 0:
      continue
    xi = x[i]
    s = collider_sdf(colliders, poses, worldid, cid, xi, margin)
    n = wp.vec3(s[1], s[2], s[3])
    depth = -s[0]
    vg = collider_point_velocity(poses, worldid, cid, xi)
    # Where the node started the substep, carried along with the geom: a node the lattice or the
    # water throws across a thin geom within one substep is inside it near the far face, or past
    # it altogether; it must leave by the face it came in through.
    xp = x_prev[i] + vg * dt
    travel = wp.length(xi - xp)
    if travel > wp.abs(s[0]):
      sp_ = collider_sdf(colliders, poses, worldid, cid, xp, margin)
      n_in = wp.vec3(sp_[1], sp_[2], sp_[3])
      crossed = wp.dot(n, n_in) < 0.0 and -sp_[0] < depth
      if s[0] >= 0.0:
        sm = collider_sdf(colliders, poses, worldid, cid, 0.5 * (xi + xp), margin)
        crossed = sm[0] < 0.0 and sp_[0] > sm[0]
      if crossed:
        n = n_in
        depth = -(wp.dot(xi - xp, n_in) + sp_[0])
    if depth > 0.0:
      corr = n * depth
      # friction: the node's motion over the substep relative to the geom surface
      rel = (xi + corr - x_prev[i]) - vg * dt
      rel_t = rel - n * wp.dot(rel, n)
      lt = wp.length(rel_t)
      mu = wp.max(nodes.friction[k], colliders.friction[cid])
      if lt > 0.0:
        cap = mu * depth
        if lt <= cap:
          corr -= rel_t
        else:
          corr -= rel_t * (cap / lt)
      x[i] = xi + corr
      add_body_impulse(colliders, poses, worldid, cid, xi, -corr * (m / dt), body_impulse)


@wp.struct
class RigidMoments:
  """Per (nworld, nsponge) sums over a sponge's nodes, positions r taken from its first node (which
  keeps float32 sums of large lattices far from the world origin accurate). The sum of m is the
  sponge's constant mass, `SpongeSolver.sponge_mass`."""

  first: wp.array2d(dtype=wp.vec3)  # sum m r
  linear: wp.array2d(dtype=wp.vec3)  # sum m v
  angular: wp.array2d(dtype=wp.vec3)  # sum m r x v
  second: wp.array2d(dtype=wp.mat33)  # sum m r r^T


@wp.kernel
def update_velocity(
  nodes: NodeModel,
  nnode: int,
  sponge_first: wp.array(dtype=int),
  damping: wp.array(dtype=float),
  dt: float,
  x_prev: wp.array(dtype=wp.vec3),
  x: wp.array(dtype=wp.vec3),
  v: wp.array(dtype=wp.vec3),
  moments: RigidMoments,
  health: Health,
):
  worldid, k = wp.tid()
  i = worldid * nnode + k
  if nodes.pin_collider[k] < 0:
    v[i] = (x[i] - x_prev[i]) / dt
  if not (wp.isfinite(x[i]) and wp.isfinite(v[i])):
    wp.atomic_min(health.nan_step, worldid, health.step[worldid])
  sp = nodes.sponge[k]
  if damping[sp] == 0.0:  # the moments serve the damping alone
    return
  m = nodes.mass[k]
  r = x[i] - x[worldid * nnode + sponge_first[sp]]
  vi = v[i]
  wp.atomic_add(moments.first, worldid, sp, m * r)
  wp.atomic_add(moments.linear, worldid, sp, m * vi)
  wp.atomic_add(moments.angular, worldid, sp, m * wp.cross(r, vi))
  wp.atomic_add(moments.second, worldid, sp, m * wp.outer(r, r))


@wp.kernel
def damp_velocity(
  nodes: NodeModel,
  nnode: int,
  sponge_first: wp.array(dtype=int),
  sponge_mass: wp.array(dtype=float),
  damping: wp.array(dtype=float),
  dt: float,
  x: wp.array(dtype=wp.vec3),
  moments: RigidMoments,
  v: wp.array(dtype=wp.vec3),
):
  """Relaxes velocities towards the sponge's rigid motion (centre-of-mass velocity plus the
  rotation that carries its angular momentum), so linear and angular momentum are both kept and
  only deformation is damped."""
  worldid, k = wp.tid()
  sp = nodes.sponge[k]
  if nodes.pin_collider[k] >= 0 or damping[sp] == 0.0:
    return
  i = worldid * nnode + k
  m = sponge_mass[sp]
  rc = moments.first[worldid, sp] / m
  vc = moments.linear[worldid, sp] / m
  # about the centre of mass: L = sum m r x v - M rc x vc, I = sum m (|r|^2 E - r r^T) - M (...)c
  ang = moments.angular[worldid, sp] - m * wp.cross(rc, vc)
  s2 = moments.second[worldid, sp] - m * wp.outer(rc, rc)
  inertia = wp.trace(s2) * wp.identity(n=3, dtype=float) - s2
  omega = wp.vec3(0.0)
  if wp.abs(wp.determinant(inertia)) > 0.0:
    omega = wp.inverse(inertia) @ ang
  r = x[i] - x[worldid * nnode + sponge_first[sp]] - rc
  vr = vc + wp.cross(omega, r)
  v[i] = vr + (v[i] - vr) / (1.0 + damping[sp] * dt)


@dataclasses.dataclass
class SpongeBlock:
  """One `mjsponge.sponge` instance: nodes [start, stop) and tets [tet_start, tet_stop)."""

  name: str
  start: int
  stop: int
  lattice: lattice.Lattice
  config: dict
  mass: float


def lame(young: float, poisson: float):
  mu = young / (2.0 * (1.0 + poisson))
  lam = young * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson))
  return mu, lam


def class_qinv(spacing: float) -> np.ndarray:
  """(12, 3, 3): Q_c^-1 = Q0^-1 R^T / l for each class: one matrix swizzled per class."""
  return np.stack([lattice.Q0_INV @ lattice.class_rotation(*c).T / spacing for c in lattice.classes()])


def _shape_inside(mjm, name: str, source: str, body: str, device):
  """(half extents, inside(points) in the shape's frame) for a geom or mesh asset name."""
  from .config import ConfigError

  gid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, name)
  mid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_MESH, name)
  if gid < 0 and mid < 0:
    raise ConfigError(source, body, "shape", f"no geom or mesh asset named '{name}'")
  if gid >= 0 and mjm.geom_type[gid] != geometry.GEOM_MESH:
    t, size = int(mjm.geom_type[gid]), mjm.geom_size[gid].copy()
    if t == geometry.GEOM_SPHERE:
      return np.full(3, size[0]), lambda p: np.linalg.norm(p, axis=1) <= size[0]
    if t == geometry.GEOM_BOX:
      return size, lambda p: np.all(np.abs(p) <= size, 1)
    if t == geometry.GEOM_ELLIPSOID:
      return size, lambda p: np.linalg.norm(p / size, axis=1) <= 1.0
    if t == geometry.GEOM_CYLINDER:
      return np.array([size[0], size[0], size[1]]), lambda p: (np.hypot(p[:, 0], p[:, 1]) <= size[0]) & (np.abs(p[:, 2]) <= size[1])
    if t == geometry.GEOM_CAPSULE:
      def cap(p):
        z = np.clip(p[:, 2], -size[1], size[1])
        return np.linalg.norm(p - np.stack([0 * z, 0 * z, z], 1), axis=1) <= size[0]
      return np.array([size[0], size[0], size[0] + size[1]]), cap
    raise ConfigError(source, body, "shape", f"geom '{name}' of type {mujoco.mjtGeom(t).name} cannot shape a sponge")
  if mid < 0:
    mid = int(mjm.geom_dataid[gid])
  va, vn = mjm.mesh_vertadr[mid], mjm.mesh_vertnum[mid]
  fa, fn = mjm.mesh_faceadr[mid], mjm.mesh_facenum[mid]
  # MuJoCo stores mesh vertices in the mesh's inertial frame; the sponge takes the asset's own
  rot = np.zeros(9)
  mujoco.mju_quat2Mat(rot, mjm.mesh_quat[mid])
  verts = (np.asarray(mjm.mesh_vert[va : va + vn]) @ rot.reshape(3, 3).T + mjm.mesh_pos[mid]).astype(np.float32)
  faces = np.asarray(mjm.mesh_face[fa : fa + fn], dtype=np.int32).reshape(-1)
  mesh = wp.Mesh(points=wp.array(verts, dtype=wp.vec3, device=device), indices=wp.array(faces, dtype=int, device=device))
  half = np.abs(verts).max(0)

  def inside(p):
    out = wp.zeros(len(p), dtype=float, device=device)
    wp.launch(_mesh_sign, dim=len(p), inputs=[mesh.id, wp.array(p.astype(np.float32), dtype=wp.vec3, device=device)], outputs=[out], device=device)
    return out.numpy() < 0.0

  return half, inside


@wp.kernel
def _mesh_sign(mesh: wp.uint64, x: wp.array(dtype=wp.vec3), sign_out: wp.array(dtype=float)):
  i = wp.tid()
  q = wp.mesh_query_point_sign_winding_number(mesh, x[i], 1.0e6)
  sign_out[i] = q.sign


class SpongeSolver:
  """All sponges of a scene, batched over worlds."""

  def __init__(self, blocks_cfg, mjm, mjd, colliders: geometry.ColliderSet, nworld: int, device, source: str):
    from .config import ConfigError

    self.device, self.nworld, self.colliders = device, nworld, colliders
    rests, tets_all, cls_all, col_all, nodes_sponge = [], [], [], [], []
    kst, ksh, kvo, vol = [], [], [], []
    masses, pin_c, pin_l, fric = [], [], [], []
    no_contact = np.zeros((len(blocks_cfg), max(colliders.ncollider, 1)), dtype=np.int32)
    self.blocks = []
    damping, self.iterations, spacing_min = [], 1, math.inf
    for si, (name, bid, cfg, xpos, xmat) in enumerate(blocks_cfg):
      l = cfg["spacing"]
      if cfg["shape"]:
        half, inside = _shape_inside(mjm, cfg["shape"], source, name, device)
      else:
        if cfg["size"] is None:
          raise ConfigError(source, name, "size", "is required unless 'shape' names a geom or mesh")
        half, inside = np.asarray(cfg["size"]), None
      try:
        lat = lattice.build(half, l, inside)
      except ValueError as e:
        raise ConfigError(source, name, "spacing", str(e)) from None
      world = lat.rest @ xmat.T + xpos
      start = sum(len(r) for r in rests)
      mu, la = lame(cfg["young"], cfg["poisson"])
      v0 = l**3 / 12.0
      nm = np.zeros(lat.nnode)
      np.add.at(nm, lat.tets.ravel(), cfg["density"] * v0 / 4.0)
      pc = np.full(lat.nnode, -1, dtype=np.int32)
      pl = np.zeros((lat.nnode, 3))
      for pname in cfg["pin"].split():
        pb = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, pname)
        if pb < 0:
          raise ConfigError(source, name, "pin", f"no body named '{pname}'")
        cids = [c for c, g in enumerate(colliders.geom_ids) if mjm.geom_bodyid[g] == pb]
        no_contact[si, cids] = 1
        found = 0
        for c in cids:
          g = colliders.geom_ids[c]
          one = geometry.ColliderSet(1, geometry.build_colliders_subset(colliders, [c], device), [], colliders.geom_ids[[c]])
          d = geometry.points_clearance(one, mjd, world, l, device)
          sel = (d <= 0.0) & (pc < 0)
          pc[sel] = c
          pl[sel] = (world[sel] - mjd.geom_xpos[g]) @ mjd.geom_xmat[g].reshape(3, 3)
          found += int(sel.sum())
        if found == 0:
          raise ConfigError(source, name, "pin", f"no sponge node lies inside a colliding geom of body '{pname}'")
      rests.append(world)
      tets_all.append(lat.tets + start)
      cls_all.append(lat.tet_class)
      col_all.append(lat.color)
      nodes_sponge.append(np.full(lat.nnode, si))
      kst.append(np.full(lat.ntet, 2 * mu)), ksh.append(np.full(lat.ntet, mu)), kvo.append(np.full(lat.ntet, la))
      vol.append(np.full(lat.ntet, v0))
      masses.append(nm), pin_c.append(pc), pin_l.append(pl), fric.append(np.full(lat.nnode, cfg["friction"]))
      damping.append(cfg["damping"])
      self.iterations = max(self.iterations, cfg["iterations"])
      spacing_min = min(spacing_min, l)
      self.blocks.append(SpongeBlock(name, start, start + lat.nnode, lat, cfg, float(nm.sum())))
    rest = np.concatenate(rests)
    tets = np.concatenate(tets_all)
    color = np.concatenate(col_all)
    order = np.argsort(color, kind="stable")
    tets, color = tets[order], color[order]
    tclass = np.concatenate(cls_all)[order]
    self.color_start = np.searchsorted(color, np.arange(lattice.NCOLOR + 1))
    self.nnode, self.ntet = len(rest), len(tets)
    # one constant rest matrix per class, swizzled: store each tet's class matrix
    qinv = np.concatenate([class_qinv(b.lattice.spacing)[b.lattice.tet_class] for b in self.blocks])[order]
    tm = TetModel()
    tm.nodes = wp.array(tets.astype(np.int32), dtype=wp.vec4i, device=device)
    tm.qinv = wp.array(qinv.astype(np.float32), dtype=wp.mat33, device=device)
    tm.volume = wp.array(np.concatenate(vol)[order].astype(np.float32), dtype=float, device=device)
    tm.k_stretch = wp.array(np.concatenate(kst)[order].astype(np.float32), dtype=float, device=device)
    tm.k_shear = wp.array(np.concatenate(ksh)[order].astype(np.float32), dtype=float, device=device)
    tm.k_volume = wp.array(np.concatenate(kvo)[order].astype(np.float32), dtype=float, device=device)
    self.tets = tm
    mass = np.concatenate(masses)
    pc = np.concatenate(pin_c)
    nmod = NodeModel()
    inv = np.where(pc >= 0, 0.0, 1.0 / mass)
    nmod.mass = wp.array(mass.astype(np.float32), dtype=float, device=device)
    nmod.sponge = wp.array(np.concatenate(nodes_sponge).astype(np.int32), dtype=int, device=device)
    nmod.pin_collider = wp.array(pc, dtype=int, device=device)
    nmod.pin_local = wp.array(np.concatenate(pin_l).astype(np.float32), dtype=wp.vec3, device=device)
    nmod.friction = wp.array(np.concatenate(fric).astype(np.float32), dtype=float, device=device)
    nmod.no_contact = wp.array(no_contact, dtype=int, device=device)
    self.nodes = nmod
    self.damping = wp.array(np.asarray(damping, dtype=np.float32), dtype=float, device=device)
    self.gravity = wp.vec3(*mjm.opt.gravity)
    self.rest_world = rest
    x0 = np.tile(rest.astype(np.float32), (nworld, 1))
    self.x0 = wp.array(x0, dtype=wp.vec3, device=device)
    self.x = wp.array(x0, dtype=wp.vec3, device=device)
    self.v = wp.zeros(nworld * self.nnode, dtype=wp.vec3, device=device)
    self.x_prev = wp.zeros_like(self.x)
    self.saturation = wp.zeros(nworld * self.nnode, dtype=float, device=device)  # per node, [0, 1]
    # per world and node (0 for pinned nodes): the coupling adds the water each node drags along
    # for the substep
    self.inv_mass = wp.array(np.tile(inv.astype(np.float32), nworld), dtype=float, device=device)
    self.lam = wp.zeros((nworld, self.ntet * NCON), dtype=float, device=device)  # XPBD multipliers, per substep
    ns = len(self.blocks)
    self.sponge_first = wp.array(np.array([b.start for b in self.blocks], dtype=np.int32), dtype=int, device=device)
    self.sponge_mass = wp.array(np.array([b.mass for b in self.blocks], dtype=np.float32), dtype=float, device=device)
    self.damped = any(d > 0.0 for d in damping)
    self.moments = RigidMoments()
    self.moments.first = wp.zeros((nworld, ns), dtype=wp.vec3, device=device)
    self.moments.linear = wp.zeros((nworld, ns), dtype=wp.vec3, device=device)
    self.moments.angular = wp.zeros((nworld, ns), dtype=wp.vec3, device=device)
    self.moments.second = wp.zeros((nworld, ns), dtype=wp.mat33, device=device)
    self.margin = spacing_min
    # substep bound: a stress wave crosses one spacing per substep at most
    rho = min(b.config["density"] for b in self.blocks)
    young = max(b.config["young"] for b in self.blocks)
    self.dt_max = spacing_min / math.sqrt(young / rho)

  def substep(self, poses_next: ColliderPoses, dt: float, health, body_impulse):
    cs, dev, nw, nn = self.colliders, self.device, self.nworld, self.nnode
    self.lam.zero_()
    wp.launch(
      predict, dim=(nw, nn),
      inputs=[self.nodes, cs.colliders, nn, self.gravity, dt, poses_next, self.x, self.v, self.x_prev, body_impulse],
      device=dev,
    )
    for _ in range(self.iterations):
      for c in range(lattice.NCOLOR):
        a, b = int(self.color_start[c]), int(self.color_start[c + 1])
        if b > a:
          wp.launch(
            solve_color, dim=(nw, b - a),
            inputs=[self.tets, self.nodes, cs.colliders, nn, a, dt, poses_next, self.inv_mass, self.x, self.lam, body_impulse],
            device=dev,
          )
      if cs.ncollider:
        wp.launch(
          contacts, dim=(nw, nn),
          inputs=[self.nodes, cs.colliders, cs.ncollider, nn, self.margin, dt, poses_next, self.inv_mass, self.x_prev, self.x, body_impulse],
          device=dev,
        )
    mo = self.moments
    if self.damped:
      for a in (mo.first, mo.linear, mo.angular, mo.second):
        a.zero_()
    wp.launch(
      update_velocity, dim=(nw, nn),
      inputs=[self.nodes, nn, self.sponge_first, self.damping, dt, self.x_prev, self.x, self.v, mo, health], device=dev,
    )
    if self.damped:
      wp.launch(
        damp_velocity, dim=(nw, nn),
        inputs=[self.nodes, nn, self.sponge_first, self.sponge_mass, self.damping, dt, self.x, mo, self.v], device=dev,
      )

  def reset(self, mask: wp.array):
    wp.launch(_reset_nodes, dim=(self.nworld, self.nnode), inputs=[self.nnode, mask, self.x0], outputs=[self.x, self.v], device=self.device)


@wp.kernel
def _reset_nodes(nnode: int, mask: wp.array(dtype=bool), x0: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3)):
  worldid, k = wp.tid()
  if mask[worldid]:
    i = worldid * nnode + k
    x[i] = x0[i]
    v[i] = wp.vec3(0.0)
