"""The dry sponge: Strain Based Dynamics (XPBD) on the disphenoid lattice, as phases of a substep.

A substep, in order (`mjsponge.stepper` puts the pore coupling's passes around it):
  predict          x_prev = x; free nodes move under gravity, pinned ones with their geom;
  solve            `iterations` times: the 24 colour passes, the rigid contacts, then the
                   sponges' surfaces pushed out of each other (`selfcontact`);
  update_velocity  x = x_prev + dx, v from dx, NaN check, the damping's moments;
  damp             velocities relax towards the sponge's rigid motion (when damped).
The predict and the solve move the displacement dx from x_prev, not x: in float32 a substep's
correction is a few bits of a position (gravity moves a node 0.8 um per substep, 27 bits of the
last place at 0.26 m), so v = (x - x_prev) / dt lost momentum to rounding and a holder felt 97% of
its sponge's weight; the bits x cannot hold carry over to the next substep in x_lo.
Equations: docs/physics.md, "Sponge".
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .. import fastmath
from ..geometry import (
  GEOM_ELLIPSOID, GEOM_MESH, ColliderPoses, Colliders, ColliderSet, add_body_impulse, collider_point_velocity, collider_sdf,
  geom_sdf_local,
)
from ..types import Health
from . import lattice, selfcontact

from .model import NCON, NearGeoms, NodeModel, RigidMoments, SpongeModel, SpongeState, TetModel

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

NCOLOR_K = wp.constant(lattice.NCOLOR)
GEOM_ELLIPSOID_K = wp.constant(GEOM_ELLIPSOID)
GEOM_MESH_K = wp.constant(GEOM_MESH)
# The volume term is C = ln J (J = det F), the same as J - 1 to first order, so the small-strain
# moduli stand, but its force goes as ln J / J (25 times J - 1's at J = 0.1): with J - 1 a squeezed
# tet meets stretch and shear as well in its mirror image, and pads pressed into a sponge turned
# tets inside out under a moderate load. Below J_BARRIER, C goes on as its tangent there, so a tet
# already inverted is pushed back with 1 / J_BARRIER times the old term's gradient
# (docs/physics.md, "Volume term").
_J0 = 0.05
J_BARRIER = wp.constant(_J0)
LOG_J_BARRIER = wp.constant(float(np.log(_J0)))


LamVec = wp.types.vector(length=NCON, dtype=float)  # a tet's multipliers


@wp.func
def _col(m: wp.mat33, i: int):
  return wp.vec3(m[0, i], m[1, i], m[2, i])


@wp.func
def _pin_reaction(
  nodes: NodeModel, poses: ColliderPoses, colliders: Colliders, worldid: int, local: int, xk: wp.vec3,
  impulse: wp.vec3, body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  cid = nodes.pin_collider[local]
  if cid >= 0:
    add_body_impulse(colliders, poses, worldid, cid, xk, impulse, body_impulse)


@wp.struct
class TetStart:
  """What a tet's projections read that stays fixed through a solve: its nodes, their inverse
  masses and start positions, its rest shape and compliances, and its stretch denominators. `_sweeps` loads the next colour's
  before the barrier that ends the current one, so that after it a tet waits on one memory round
  trip (its displacements) instead of two (its node indices, then its nodes)."""

  loc: wp.vec4i  # the nodes within their world
  ids: wp.vec4i  # the nodes in inv_mass, xp and d (loc + base)
  w: wp.vec4  # inverse masses
  x0: wp.vec3  # node 0 at the substep's start
  e1: wp.vec3  # the edges from node 0 at the substep's start
  e2: wp.vec3
  e3: wp.vec3
  qinv: wp.mat33
  a_stretch: float  # compliances alpha = 1 / (k V0 dt^2)
  a_shear: float
  a_volume: float
  # the stretch projections' XPBD denominators, sum_k w_k |dC/dx_k|^2 + alpha, per rest axis: the
  # gradients are the unit stretch direction times the rest shape's qinv entries, so the sum
  # is fixed through the solve and computed here, before the barrier, off the projections' chain
  den_stretch: wp.vec3


@wp.func
def _tet_start(
  tets: TetModel,
  base: int,
  t: int,
  dt: float,
  worldid: int,
  inv_mass: wp.array(dtype=float),
  xp: wp.array(dtype=wp.vec3),
):
  """Tet t's `TetStart` in world `worldid`."""
  s = TetStart()
  loc = tets.nodes[t]
  s.loc = loc
  ids = wp.vec4i(loc[0] + base, loc[1] + base, loc[2] + base, loc[3] + base)
  s.ids = ids
  s.w = wp.vec4(inv_mass[ids[0]], inv_mass[ids[1]], inv_mass[ids[2]], inv_mass[ids[3]])
  # the edges at the substep's start (exact differences of nearby floats) plus the displacements'
  x0 = xp[ids[0]]
  s.x0 = x0
  s.e1 = xp[ids[1]] - x0
  s.e2 = xp[ids[2]] - x0
  s.e3 = xp[ids[3]] - x0
  s.qinv = tets.qinv[t]
  # the compliances, once per tet rather than per projection
  mw = worldid % tets.k_stretch.shape[0]
  v0 = tets.volume[t]
  dt2 = dt * dt
  s.a_stretch = 1.0 / (tets.k_stretch[mw, t] * v0 * dt2)
  s.a_shear = 1.0 / (tets.k_shear[mw, t] * v0 * dt2)
  s.a_volume = 1.0 / (tets.k_volume[mw, t] * v0 * dt2)
  q = s.qinv
  w = s.w
  ds = wp.vec3(0.0)
  for ci in range(3):
    qs = q[0, ci] + q[1, ci] + q[2, ci]  # node 0's share: its gradient is minus the others' sum
    ds[ci] = w[0] * qs * qs + w[1] * q[0, ci] * q[0, ci] + w[2] * q[1, ci] * q[1, ci] + w[3] * q[2, ci] * q[2, ci] + s.a_stretch
  s.den_stretch = ds
  return s


def _projection(pinned: bool):
  """The projections of a tet from its `TetStart`, for tets with a pinned node (pinned: the
  constraints' impulses on those nodes go to their bodies) or without (the impulses cost 12
  multiply-adds and a division per projection, an eighth of a free tet's instructions)."""

  def project(
    s: TetStart,
    nodes: NodeModel,
    colliders: Colliders,
    t: int,
    dt: float,
    worldid: int,
    poses: ColliderPoses,
    xp: wp.array(dtype=wp.vec3),
    d: wp.array(dtype=wp.vec3),
    lam: wp.array2d(dtype=float),
    body_impulse: wp.array2d(dtype=wp.spatial_vector),
    fresh: bool,
  ):
    """The projections of `_solve_tet` from the tet's `TetStart`.

    The four nodes stay in registers across the seven projections and are read and written once:
    the projections depend on each other, so a global round trip per projection made a colour
    pass wait on seven memory latencies (measured: 9 us per pass on an H200)."""
    loc = s.loc
    ids = s.ids
    w = s.w
    x0 = s.x0
    e1 = s.e1
    e2 = s.e2
    e3 = s.e3
    p0 = d[ids[0]]
    p1 = d[ids[1]]
    p2 = d[ids[2]]
    p3 = d[ids[3]]
    qinv = s.qinv
    a_stretch = s.a_stretch
    a_shear = s.a_shear
    a_volume = s.a_volume
    den_stretch = s.den_stretch
    lbase = t * NCON
    # the multipliers too, loaded together up front: read inside the projections, each would wait
    # on its own memory round trip
    lv = LamVec()
    if not fresh:
      lv = LamVec(lam[worldid, lbase], lam[worldid, lbase + 1], lam[worldid, lbase + 2], lam[worldid, lbase + 3],
                  lam[worldid, lbase + 4], lam[worldid, lbase + 5], lam[worldid, lbase + 6])
    # per-node impulses from the constraints, handed to the body where a node is pinned
    imp0 = wp.vec3(0.0)
    imp1 = wp.vec3(0.0)
    imp2 = wp.vec3(0.0)
    imp3 = wp.vec3(0.0)
    # No `continue` in this loop: Warp lowers a continue in an unrolled loop by guarding the rest of
    # the iteration, and every value the guarded part assigns (the four nodes, the impulses, the
    # multipliers) is then merged with a select: about 40 per projection, a sixth of a colour pass's
    # instructions on an H100 (benchmarks/ncu_step.py). A degenerate constraint (a collapsed edge,
    # a zero denominator) takes a zero increment instead; its divisors are replaced by 1 so that its
    # gradient stays finite and the zero increment leaves every sum as it was.
    for ci in range(NCON):
      f = wp.matrix_from_cols(e1 + (p1 - p0), e2 + (p2 - p0), e3 + (p3 - p0)) @ qinv
      g1 = wp.vec3(0.0)
      g2 = wp.vec3(0.0)
      g3 = wp.vec3(0.0)
      c = float(0.0)
      alpha = float(0.0)
      short = False  # an edge too short to give the constraint a direction
      if ci < 3:  # stretch along rest axis ci
        fi = _col(f, ci)
        li = wp.length(fi)
        short = li < 1.0e-9
        li = wp.where(short, 1.0, li)
        c = li - 1.0
        u = fi / li
        g1 = u * qinv[0, ci]
        g2 = u * qinv[1, ci]
        g3 = u * qinv[2, ci]
        alpha = a_stretch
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
        short = wp.min(li, lj) < 1.0e-9
        li = wp.where(li < 1.0e-9, 1.0, li)
        lj = wp.where(lj < 1.0e-9, 1.0, lj)
        sij = wp.dot(fi, fj)
        c = sij / (li * lj)
        di = fj / (li * lj) - fi * (sij / (li * li * li * lj))
        dj = fi / (li * lj) - fj * (sij / (li * lj * lj * lj))
        g1 = di * qinv[0, i] + dj * qinv[0, j]
        g2 = di * qinv[1, i] + dj * qinv[1, j]
        g3 = di * qinv[2, i] + dj * qinv[2, j]
        alpha = a_shear
      else:  # volume, as ln J (`J_BARRIER`)
        f1 = _col(f, 0)
        f2 = _col(f, 1)
        f3 = _col(f, 2)
        jac = wp.determinant(f)
        slope = 1.0 / J_BARRIER
        if jac > J_BARRIER:
          c = wp.log(jac)
          slope = 1.0 / jac
        else:
          c = LOG_J_BARRIER + (jac - J_BARRIER) / J_BARRIER
        cof = wp.matrix_from_cols(wp.cross(f2, f3), wp.cross(f3, f1), wp.cross(f1, f2))
        gm = (cof @ wp.transpose(qinv)) * slope
        g1 = _col(gm, 0)
        g2 = _col(gm, 1)
        g3 = _col(gm, 2)
        alpha = a_volume
      g0 = -(g1 + g2 + g3)
      # XPBD: the multiplier's increment for this constraint
      den = float(0.0)
      if ci < 3:  # a stretch's gradients are a unit vector times the rest shape's: `TetStart.den_stretch`
        den = den_stretch[ci]
      else:
        den = w[0] * wp.dot(g0, g0) + w[1] * wp.dot(g1, g1) + w[2] * wp.dot(g2, g2) + w[3] * wp.dot(g3, g3) + alpha
      li_ = lv[ci]
      dl = (-c - alpha * li_) / wp.where(den < 1.0e-20, 1.0, den)
      dl = wp.where(short, 0.0, dl)
      dl = wp.where(den < 1.0e-20, 0.0, dl)
      p0 = p0 + g0 * (w[0] * dl)
      p1 = p1 + g1 * (w[1] * dl)
      p2 = p2 + g2 * (w[2] * dl)
      p3 = p3 + g3 * (w[3] * dl)
      lv[ci] = li_ + dl
      if wp.static(pinned):
        imp0 += g0 * (dl / dt)
        imp1 += g1 * (dl / dt)
        imp2 += g2 * (dl / dt)
        imp3 += g3 * (dl / dt)
    for ci in range(NCON):
      lam[worldid, lbase + ci] = lv[ci]
    d[ids[0]] = p0
    d[ids[1]] = p1
    d[ids[2]] = p2
    d[ids[3]] = p3
    if wp.static(pinned):
      if w[0] == 0.0:
        _pin_reaction(nodes, poses, colliders, worldid, loc[0], x0 + p0, imp0, body_impulse)
      if w[1] == 0.0:
        _pin_reaction(nodes, poses, colliders, worldid, loc[1], xp[ids[1]] + p1, imp1, body_impulse)
      if w[2] == 0.0:
        _pin_reaction(nodes, poses, colliders, worldid, loc[2], xp[ids[2]] + p2, imp2, body_impulse)
      if w[3] == 0.0:
        _pin_reaction(nodes, poses, colliders, worldid, loc[3], xp[ids[3]] + p3, imp3, body_impulse)

  project.__name__ = project.__qualname__ = "_project_tet_pinned" if pinned else "_project_tet_free"
  return wp.func(project)


_project_tet_pinned = _projection(True)
_project_tet_free = _projection(False)


@wp.func
def _project_tet(
  s: TetStart,
  nodes: NodeModel,
  colliders: Colliders,
  t: int,
  dt: float,
  worldid: int,
  poses: ColliderPoses,
  xp: wp.array(dtype=wp.vec3),
  d: wp.array(dtype=wp.vec3),
  lam: wp.array2d(dtype=float),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
  fresh: bool,
):
  """The seven projections of a tet (`_projection`): a tet with no pinned node (the warps with
  none take one branch) leaves out the impulses."""
  if wp.min(wp.min(s.w[0], s.w[1]), wp.min(s.w[2], s.w[3])) == 0.0:
    _project_tet_pinned(s, nodes, colliders, t, dt, worldid, poses, xp, d, lam, body_impulse, fresh)
  else:
    _project_tet_free(s, nodes, colliders, t, dt, worldid, poses, xp, d, lam, body_impulse, fresh)


@wp.func
def _solve_tet(
  tets: TetModel,
  nodes: NodeModel,
  colliders: Colliders,
  base: int,
  t: int,
  dt: float,
  worldid: int,
  poses: ColliderPoses,
  inv_mass: wp.array(dtype=float),
  xp: wp.array(dtype=wp.vec3),
  d: wp.array(dtype=wp.vec3),
  lam: wp.array2d(dtype=float),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
  fresh: bool,  # the solve's first sweep: the multipliers start at zero (not read, as `lam` is not cleared)
):
  """The 7 constraints of tet t in world `worldid`, projected in turn (XPBD), on x = xp + d.
  inv_mass, xp and d hold the nodes of every world (base: this world's first node) or views of
  this world's alone (base 0: `solve_shared`'s copies in shared memory)."""
  _project_tet(_tet_start(tets, base, t, dt, worldid, inv_mass, xp), nodes, colliders, t, dt, worldid, poses, xp, d, lam,
               body_impulse, fresh)


def _solve_color(
  # Model:
  tets: TetModel,
  nodes: NodeModel,
  colliders: Colliders,
  nnode: int,
  first: int,
  dt: float,
  # State in:
  poses: ColliderPoses,
  inv_mass: wp.array(dtype=float),  # (nworld * nnode,) this substep's, water dragged along included
  x_prev: wp.array(dtype=wp.vec3),
  # State in/out:
  dx: wp.array(dtype=wp.vec3),  # displacement from x_prev
  lam: wp.array2d(dtype=float),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
  fresh: bool,  # the solve's first sweep
):
  """One colour pass: tets [first, first + dim) of every world."""
  worldid, k = wp.tid()
  _solve_tet(tets, nodes, colliders, worldid * nnode, first + k, dt, worldid, poses, inv_mass, x_prev, dx, lam, body_impulse, fresh)


solve_color = wp.kernel(_solve_color)
solve_color_fast = fastmath.variant(solve_color)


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
  x_lo: wp.array(dtype=wp.vec3),  # what x could not hold of the last substep (`update_velocity`)
  sponge_first: wp.array(dtype=int),
  dx: wp.array(dtype=wp.vec3),  # out: the predicted displacement from x_prev
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
  moments: RigidMoments,  # out: cleared for `update_velocity`'s sums
):
  worldid, k = wp.tid()
  i = worldid * nnode + k
  sp = nodes.sponge[k]
  if k == sponge_first[sp]:
    moments.first[worldid, sp] = wp.vec3(0.0)
    moments.linear[worldid, sp] = wp.vec3(0.0)
    moments.angular[worldid, sp] = wp.vec3(0.0)
    moments.second[worldid, sp] = wp.mat33(0.0)
  x_prev[i] = x[i]
  cid = nodes.pin_collider[k]
  if cid >= 0:
    # pinned: moves with its geom; the body carries the node's weight and its change of momentum
    target = poses_next.pos[worldid, cid] + poses_next.rot[worldid, cid] @ nodes.pin_local[k]
    vn = (target - x[i]) / dt
    m = nodes.mass[worldid % nodes.mass.shape[0], k]
    _pin_reaction(nodes, poses_next, colliders, worldid, k, target, m * gravity * dt - m * (vn - v[i]), body_impulse)
    v[i] = vn
    dx[i] = target - x[i]
  else:
    v[i] = v[i] + gravity * dt
    dx[i] = x_lo[i] + v[i] * dt


# The contact pass tests a node against the geoms that may touch it within the solve, gathered
# once per solve (`gather_near`, `NearGeoms`): a geom is left out where even a node moved
# NEAR_REACH spacings from its predicted position could not reach it (`_lower_distance` further
# than the node's travel over the substep allows). Left out that way, a geom
# would have given no contact, so the pass does what testing every geom did, in the same order.
NEAR_REACH = 1.0


@wp.func
def _lower_distance(colliders: Colliders, poses: ColliderPoses, worldid: int, cid: int, x: wp.vec3):
  """A lower bound of the distance from x to collider cid that changes no faster than x moves: the
  signed distance of planes, spheres, capsules, cylinders and boxes (exact), the distance to the
  bounding sphere of ellipsoids and meshes (whose distances are estimates)."""
  r = x - poses.pos[worldid, cid]
  gtype = colliders.gtype[cid]
  if gtype == GEOM_ELLIPSOID_K or gtype == GEOM_MESH_K:
    return wp.length(r) - colliders.rbound[cid]
  local = wp.transpose(poses.rot[worldid, cid]) @ r
  return geom_sdf_local(gtype, colliders.size[cid], colliders.mesh[cid], local, 0.0)[0]


@wp.kernel
def gather_near(
  nodes: NodeModel,
  colliders: Colliders,
  ncollider: int,
  nnode: int,
  reach: float,  # m: how far a node may move from its predicted position within the solve
  dt: float,
  poses: ColliderPoses,  # the solve's
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),  # the predicted displacements
  near: NearGeoms,  # out: geom, count
):
  worldid, k = wp.tid()
  i = worldid * nnode + k
  n = int(0)
  if nodes.pin_collider[k] < 0:
    cap = near.geom.shape[1]
    sp = nodes.sponge[k]
    x = x_prev[i] + dx[i]
    for cid in range(ncollider):
      if nodes.no_contact[sp, cid] != 0:
        continue
      # the contact pass does nothing where the node is outside the geom by more than its travel
      # (`_contact_geom`); within `reach` of x the distance falls by at most reach and the travel
      # grows by at most reach (1 + |omega| dt)
      vg = collider_point_velocity(poses, worldid, cid, x)
      travel = wp.length(x - (x_prev[i] + vg * dt))
      slack = reach * (2.0 + wp.length(poses.omega[worldid, cid]) * dt)
      if _lower_distance(colliders, poses, worldid, cid, x) > travel + slack:
        continue
      if n < cap:
        near.geom[i, n] = cid
      n += 1
    if n > cap:
      n = -1
  near.count[i] = n


@wp.func
def _contact_geom(
  nodes: NodeModel,
  colliders: Colliders,
  cid: int,
  margin: float,
  dt: float,
  worldid: int,
  k: int,
  i: int,
  m: float,
  poses: ColliderPoses,
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  """Node k (index i in the node arrays, mass m) pushed out of collider cid."""
  xi = x_prev[i] + dx[i]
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
    rel = (dx[i] + corr) - vg * dt
    rel_t = rel - n * wp.dot(rel, n)
    lt = wp.length(rel_t)
    mu = wp.max(nodes.friction[worldid % nodes.friction.shape[0], k], colliders.friction[cid])
    if lt > 0.0:
      cap = mu * depth
      if lt <= cap:
        corr -= rel_t
      else:
        corr -= rel_t * (cap / lt)
    dx[i] = dx[i] + corr
    add_body_impulse(colliders, poses, worldid, cid, xi, -corr * (m / dt), body_impulse)


@wp.func
def _contact_node(
  nodes: NodeModel,
  colliders: Colliders,
  ncollider: int,
  near: NearGeoms,
  nnode: int,
  base: int,
  margin: float,
  dt: float,
  worldid: int,
  k: int,
  poses: ColliderPoses,
  inv_mass: wp.array(dtype=float),
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  """Pushes node k (at x_prev + dx) out of the rigid geoms near it with Coulomb friction; the
  geom's body gets the reaction. The node arrays as for `_solve_tet`."""
  if nodes.pin_collider[k] >= 0:
    return
  i = base + k
  m = 1.0 / inv_mass[i]
  row = worldid * nnode + k
  ncand = near.count[row]
  if ncand >= 0:
    for c in range(ncand):
      _contact_geom(nodes, colliders, near.geom[row, c], margin, dt, worldid, k, i, m, poses, x_prev, dx, body_impulse)
  else:
    sp = nodes.sponge[k]
    for cid in range(ncollider):
      if nodes.no_contact[sp, cid] == 0:
        _contact_geom(nodes, colliders, cid, margin, dt, worldid, k, i, m, poses, x_prev, dx, body_impulse)


@wp.kernel
def contacts(
  nodes: NodeModel,
  colliders: Colliders,
  ncollider: int,
  near: NearGeoms,
  nnode: int,
  margin: float,
  dt: float,
  poses: ColliderPoses,
  inv_mass: wp.array(dtype=float),
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  worldid, k = wp.tid()
  _contact_node(nodes, colliders, ncollider, near, nnode, worldid * nnode, margin, dt, worldid, k, poses, inv_mass, x_prev, dx, body_impulse)


@wp.func_native("""#if defined(__CUDA_ARCH__)
__syncthreads();
#endif
""")
def _block_sync():
  """Every thread of the block waits here; their global writes are then visible to each other."""
  ...


@wp.func
def _sweeps(
  tets: TetModel,
  nodes: NodeModel,
  colliders: Colliders,
  ncollider: int,
  near: NearGeoms,
  nnode: int,
  base: int,  # the world's first node in inv_mass, x_prev and dx (0 for views of one world's)
  margin: float,
  iterations: int,
  color_start: wp.array(dtype=int),
  surf: selfcontact.SurfaceNodes,
  rest: wp.array(dtype=wp.vec3),
  dt: float,
  nlane: int,
  worldid: int,
  lane: int,
  poses: ColliderPoses,
  inv_mass: wp.array(dtype=float),
  x_prev: wp.array(dtype=wp.vec3),
  pairs: selfcontact.Pairs,
  dx: wp.array(dtype=wp.vec3),
  lam: wp.array2d(dtype=float),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
  push: wp.array(dtype=wp.vec3),
):
  """A block's sweeps of one world: the colours, then the contacts and the surfaces' pushes, in
  turn, with a block barrier between them. The same arithmetic as the colour launches of `solve`,
  in the same order for each tet and node (but with `SpongeModel.fast_math` the fused launch's
  contacts and pushes are compiled with fast math too, the colour launches' are not)."""
  # A lane's first tet of each colour is loaded while the colour before is being solved
  # (`TetStart`: nothing in it changes within the solve); after the barrier only its
  # displacements are read. A tet index past its colour (a lane with no tet there) is replaced by
  # a valid one and its load goes unused.
  last = tets.nodes.shape[0] - 1
  t_next = color_start[0] + lane
  nxt = _tet_start(tets, base, wp.min(t_next, last), dt, worldid, inv_mass, x_prev)
  for _it in range(iterations):
    for c in range(NCOLOR_K):
      cur = nxt
      t = t_next
      t_next = color_start[(c + 1) % NCOLOR_K] + lane
      nxt = _tet_start(tets, base, wp.min(t_next, last), dt, worldid, inv_mass, x_prev)
      end = color_start[c + 1]
      if t < end:
        _project_tet(cur, nodes, colliders, t, dt, worldid, poses, x_prev, dx, lam, body_impulse, _it == 0)
      # further tets of a colour larger than the block (on the CPU, one lane: every tet after the first)
      t += nlane
      while t < end:
        _solve_tet(tets, nodes, colliders, base, t, dt, worldid, poses, inv_mass, x_prev, dx, lam, body_impulse, _it == 0)
        t += nlane
      _block_sync()
    if ncollider > 0:
      k = lane
      while k < nnode:
        _contact_node(nodes, colliders, ncollider, near, nnode, base, margin, dt, worldid, k, poses, inv_mass, x_prev, dx, body_impulse)
        k += nlane
      _block_sync()
    # every push is computed from the same positions before any is applied: a pair's two nodes
    # see the same overlap, and no lane reads a dx that another lane is writing
    nsurf = surf.node.shape[0]
    s = lane
    while s < nsurf:
      push[worldid * nsurf + s] = selfcontact.push_node(surf, nodes.sponge, nodes.friction, rest, base, pairs, worldid, s, inv_mass,
                                                        x_prev, dx)
      s += nlane
    _block_sync()
    s = lane
    while s < nsurf:
      i = base + surf.node[s]
      dx[i] = dx[i] + push[worldid * nsurf + s]
      s += nlane
    _block_sync()


def _solve_fused(
  # Model:
  tets: TetModel,
  nodes: NodeModel,
  colliders: Colliders,
  ncollider: int,
  near: NearGeoms,  # the geoms near each node (`gather_near`)
  nnode: int,
  margin: float,
  iterations: int,
  color_start: wp.array(dtype=int),  # (NCOLOR + 1,)
  surf: selfcontact.SurfaceNodes,
  rest: wp.array(dtype=wp.vec3),  # (nnode,) load positions
  dt: float,
  nlane: int,  # threads per block, one block per world
  # State in:
  poses: ColliderPoses,
  inv_mass: wp.array(dtype=float),
  x_prev: wp.array(dtype=wp.vec3),
  pairs: selfcontact.Pairs,  # the surface spheres' candidate contacts (`selfcontact.SelfContact`)
  # State in/out:
  dx: wp.array(dtype=wp.vec3),
  lam: wp.array2d(dtype=float),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
  push: wp.array(dtype=wp.vec3),  # (nworld * nsurf,) scratch
):
  """All iterations of the solve in one launch, a block per world (`_sweeps`)."""
  worldid, lane = wp.tid()
  _sweeps(tets, nodes, colliders, ncollider, near, nnode, worldid * nnode, margin, iterations, color_start, surf, rest, dt, nlane, worldid, lane,
          poses, inv_mass, x_prev, pairs, dx, lam, body_impulse, push)


solve_fused = wp.kernel(_solve_fused)
# The same solve compiled with CUDA's fast math (`SpongeModel.fast_math`): approximate division
# and square root (within 2 ulp), the hardware logarithm of the volume term (absolute error about
# 2^-21, 5e-7 of ln J), denormals flushed to zero. It covers the whole fused launch (the tets,
# the rigid contacts, the surfaces' pushes); for colour launches only the tet passes
# (`solve_color_fast`). A colour pass waits on its tets' seven dependent projections, each with a
# square root and divisions in its chain: on an H100 a pass of the paper scene took 3.40 us
# instead of 4.83 (benchmarks/phases.py, one run). The CPU ignores the option.
solve_fused_fast = fastmath.variant(solve_fused)


# nodes per world solve_shared holds: dx and the inverse mass, 16 KB of shared memory (a block may
# have 48 KB of static shared memory, and the BVH queries of the surfaces' pushes take 32 KB)
SHARED_NODES = wp.constant(1000)


@wp.func_native(f"""#if defined(__CUDA_ARCH__)
__shared__ float nodes[{4 * SHARED_NODES}];
#else
static float nodes[{4 * SHARED_NODES}];  // the CPU runs one block at a time, one thread each
#endif
return (uint64_t)(&nodes[0]);
""")
def _shared_nodes() -> wp.uint64:
  """The block's shared buffer for one world's nodes: dx (SHARED_NODES vec3), then the inverse
  masses. Plain loads and stores: Warp's shared tiles end every element store with a block
  barrier, which threads storing different numbers of elements must not reach."""
  ...


# its own module, so the CPU compiles it only where asked to run it (`SpongeModel.shared_solve`)
@wp.kernel(module="unique", enable_backward=False)
def solve_shared(
  # Model:
  tets: TetModel,
  nodes: NodeModel,
  colliders: Colliders,
  ncollider: int,
  near: NearGeoms,
  nnode: int,  # at most SHARED_NODES
  margin: float,
  iterations: int,
  color_start: wp.array(dtype=int),  # (NCOLOR + 1,)
  surf: selfcontact.SurfaceNodes,
  rest: wp.array(dtype=wp.vec3),  # (nnode,) load positions
  dt: float,
  nlane: int,  # threads per block, one block per world
  # State in:
  poses: ColliderPoses,
  inv_mass: wp.array(dtype=float),
  x_prev: wp.array(dtype=wp.vec3),
  pairs: selfcontact.Pairs,
  # State in/out:
  dx: wp.array(dtype=wp.vec3),
  lam: wp.array2d(dtype=float),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
  push: wp.array(dtype=wp.vec3),  # (nworld * nsurf,) scratch
):
  """solve_fused with the world's displacements and inverse masses copied into shared memory for
  the solve: every colour phase waits on the nodes its tets read and write, and shared memory
  answers in tens of cycles where global memory takes hundreds. The start positions, read once per
  tet and never written, stay in global memory (a view of this world's)."""
  worldid, lane = wp.tid()
  base = worldid * nnode
  buf = _shared_nodes()
  sd = wp.array(ptr=buf, shape=(SHARED_NODES,), dtype=wp.vec3)
  sw = wp.array(ptr=buf + wp.uint64(12 * SHARED_NODES), shape=(SHARED_NODES,), dtype=float)
  sx = wp.array(ptr=x_prev.ptr + wp.uint64(12 * base), shape=(nnode,), dtype=wp.vec3)
  k = lane
  while k < nnode:
    sd[k] = dx[base + k]
    sw[k] = inv_mass[base + k]
    k += nlane
  _block_sync()
  _sweeps(tets, nodes, colliders, ncollider, near, nnode, 0, margin, iterations, color_start, surf, rest, dt, nlane, worldid, lane,
          poses, sw, sx, pairs, sd, lam, body_impulse, push)
  k = lane
  while k < nnode:
    dx[base + k] = sd[k]
    k += nlane


@wp.kernel
def update_velocity(
  nodes: NodeModel,
  nnode: int,
  sponge_first: wp.array(dtype=int),
  damping: wp.array2d(dtype=float),
  dt: float,
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),  # the substep's displacement from x_prev (the last remainder in it)
  x_lo: wp.array(dtype=wp.vec3),  # in: the last substep's remainder; out: this one's
  x: wp.array(dtype=wp.vec3),
  v: wp.array(dtype=wp.vec3),
  moments: RigidMoments,
  health: Health,
):
  worldid, k = wp.tid()
  i = worldid * nnode + k
  di = dx[i]
  xi = x_prev[i] + di
  x[i] = xi
  if nodes.pin_collider[k] < 0:
    v[i] = (di - x_lo[i]) / dt
    x_lo[i] = di - (xi - x_prev[i])  # exact: xi and x_prev are close
  if not (wp.isfinite(x[i]) and wp.isfinite(v[i])):
    wp.atomic_min(health.nan_step, worldid, health.step[worldid])
  sp = nodes.sponge[k]
  if damping[worldid % damping.shape[0], sp] == 0.0:  # the moments serve the damping alone
    return
  m = nodes.mass[worldid % nodes.mass.shape[0], k]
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
  sponge_mass: wp.array2d(dtype=float),
  damping: wp.array2d(dtype=float),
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
  rate = damping[worldid % damping.shape[0], sp]
  if nodes.pin_collider[k] >= 0 or rate == 0.0:
    return
  i = worldid * nnode + k
  m = sponge_mass[worldid % sponge_mass.shape[0], sp]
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
  v[i] = vr + (v[i] - vr) / (1.0 + rate * dt)


@wp.kernel
def reset_nodes(
  nnode: int,
  mask_in: wp.array(dtype=bool),
  rest_in: wp.array(dtype=wp.vec3),  # (nnode,)
  x_out: wp.array(dtype=wp.vec3),
  v_out: wp.array(dtype=wp.vec3),
  x_lo_out: wp.array(dtype=wp.vec3),
):
  worldid, k = wp.tid()
  if mask_in[worldid]:
    i = worldid * nnode + k
    x_out[i] = rest_in[k]
    v_out[i] = wp.vec3(0.0)
    x_lo_out[i] = wp.vec3(0.0)


# -- the phases ---------------------------------------------------------------------------------


def predict_positions(model: SpongeModel, state: SpongeState, cs: ColliderSet, poses_next: ColliderPoses, dt: float, body_impulse):
  wp.launch(
    predict, dim=(state.nworld, model.nnode),
    inputs=[model.nodes, cs.colliders, model.nnode, model.gravity, dt, poses_next, state.x, state.v, state.x_prev, state.x_lo,
            model.sponge_first, state.dx, body_impulse, state.moments],
    device=state.x.device,
  )


FUSED_BLOCK = 256  # threads per world in the fused solve
# Measured on an H200 (2026-12-15, benchmarks/results/sponge_h200_2026-12-15.json, ms per
# iteration, fused / colour launches): 1,233 nodes x 1 world 0.221 / 0.272, x 256 worlds 0.464 /
# 0.558, x 4096 worlds 7.30 / 6.07; 10,737 nodes x 1 world 2.04 / 0.305. A colour pass is bound by
# the latency of each tet's seven dependent projections, not by launches, so one block per world
# wins only where a colour fits in one sweep of the block and the worlds leave the card idle.
# Measured again on an H200 on 2026-12-21 with the step replayed from a CUDA graph (surfaces'
# spheres in the solve since 2026-12-18; benchmarks/results/sponge_h200_2026-12-21.json): 1,625
# nodes x 1 world 0.099 / 0.071, x 256 worlds 0.203 / 0.178; 12,479 nodes x 1 0.642 / 0.077. From
# a graph a launch costs a few microseconds, so the colour launches won at every size measured there
# (a free sponge, no geoms near it).
# Measured on H100s on 2026-12-22 (two calls), step replayed from a graph
# (benchmarks/results/robot_h100_2026-12-22b.json, kernels_h100_2026-12-22.json): the Panda's
# 557-node sponge (largest colour 90 tets), ms per MuJoCo step, fused / colour launches: 1 world
# 11.49 / 13.13, 16 worlds 11.91 / 16.07, 256 worlds 24.19 / 21.99, 1,024 worlds 94.4 / 58.3; the
# paper scene (996 nodes, largest colour 180) at 1 world 26.09 / 26.78. sponge.py's 1,625-node
# cube (largest colour 288, two sweeps of the block per colour) 0.098 / 0.068 ms per iteration.
# The colour launches' tiny kernels each wait on their own launch from the graph (10.8 us per
# solver launch in the Panda's step), so for a few worlds with colours that fit the block the
# fused launch wins even captured.
# Measured on an H200 on 2026-12-25 (benchmarks/results/robot_h200_2026-12-25_shapes.json), the
# Panda's sponge, ms per MuJoCo step from the graph, colour launches / fused in 256 threads /
# fused in 96 threads under 168 registers: 1 world 7.29 / 4.20 / 4.73, 16 worlds 11.40 / 4.33 /
# 4.93, 64 11.97 / 4.44 / 5.08, 256 14.57 / 8.16 / 6.48, 1,024 35.42 / 29.67 / 18.21, 4,096
# 100.96 / 113.01 / 66.82. The fused launch wins at every world count once its shape follows them:
# up to one world per SM a block of 256 threads (its ~240 registers fill the SM, and the idle
# warps cost little), beyond that the largest colour's warps under FUSED_BATCH_REGS registers,
# four worlds to an SM where 96 threads do. Lift-v0 at 4,096 worlds 7,852 -> 12,336 env-steps/s,
# Squeeze-v0 4,933 -> 5,292 (its water carries the rest).
FUSED_MAX_COLOR = FUSED_BLOCK  # tets in the largest colour
FUSED_BATCH_REGS = 168  # registers a thread of the batched fused solve (at 1 world it costs 4.20 -> 4.73 ms)
SM_COUNT = 132  # an H100's or H200's SMs, where the device does not say
SM_REGISTERS = 65536  # 32-bit registers of an SM (sm_70 to sm_90), which a block's threads share


def use_fused(model: SpongeModel, device, nworld: int = 1, captured: bool | None = None) -> bool:
  """Whether `solve` runs as one launch per substep (`SpongeModel.fused_solve` overrides the
  measured rule): always on the CPU, where a launch runs its threads in turn, so one launch does
  the colour launches' work in their order without their overhead; on CUDA where its largest
  colour has at most FUSED_MAX_COLOR tets, at any world count (`fused_shape` fits the block to
  the worlds), else colour launches. nworld and captured are kept for the callers: the rule no
  longer depends on them (until 2026-12-25 more than 16 captured worlds took colour launches)."""
  del nworld, captured
  if model.fused_solve is not None:
    return bool(model.fused_solve)
  if not device.is_cuda:
    return True
  return int(np.max(np.diff(model.color_start))) <= FUSED_MAX_COLOR


_FUSED_SHAPES = {}  # (fast, block, regs) -> the fused solve compiled for that block and register cap


def fused_shape(model: SpongeModel, device, nworld: int = 1) -> tuple[int, int | None]:
  """The fused solve's threads per world (a block each) and register cap on CUDA
  (`SpongeModel.fused_block` and `fused_regs` override the rule): up to one world per SM,
  FUSED_BLOCK threads and the compiler's registers; beyond, the largest colour rounded up to whole
  warps under FUSED_BATCH_REGS registers, so that several worlds share an SM."""
  if model.fused_block is not None:
    block = int(model.fused_block)
  elif nworld > int(getattr(device, "sm_count", 0) or SM_COUNT):
    ncolor = int(np.max(np.diff(model.color_start)))
    block = min(FUSED_BLOCK, max(32, -(-ncolor // 32) * 32))
  else:
    block = FUSED_BLOCK
  if block < 32 or block > 1024 or block % 32:
    raise ValueError(f"SpongeModel.fused_block must be a multiple of 32 from 32 to 1024, not {block}")
  regs = model.fused_regs
  if regs is None and model.fused_block is None and block < FUSED_BLOCK:
    regs = FUSED_BATCH_REGS
  if regs is None and block > FUSED_BLOCK:  # the solve takes ~240 registers; an SM has 64k
    regs = min(255, SM_REGISTERS // block) // 8 * 8
  # the card hands out registers 8 a thread at a time
  if regs is not None and not (16 <= regs <= 255 and -(-regs // 8) * 8 * block <= SM_REGISTERS):
    raise ValueError(f"SpongeModel.fused_regs must be 16 to 255 with fused_regs (rounded up to 8) x fused_block at most "
                     f"{SM_REGISTERS}, not {regs} x {block}")
  return block, regs


def fused_kernel(fast: bool, device, block: int = FUSED_BLOCK, regs: int | None = None) -> wp.Kernel:
  """The fused solve to launch with `block` threads per world: `solve_fused` (or its fast-math
  variant) for FUSED_BLOCK threads and no register cap, else its own module whose default block
  is `block` (so that benchmarks/aot_cache.py compiles the build that is launched) and, with
  `regs`, compiled for at most that many registers a thread (`__maxnreg__`, CUDA 12.4 and later),
  so that more blocks (worlds) share an SM."""
  dev = wp.get_device(device)
  fast = bool(fast) and dev.is_cuda
  if not dev.is_cuda or (block == FUSED_BLOCK and regs is None):
    return fastmath.choose(solve_fused, fast, dev)
  return fused_variant(fast, block, regs)


def fused_variant(fast: bool, block: int, regs: int | None) -> wp.Kernel:
  """`solve_fused` in a module of its own for `block` threads and at most `regs` registers
  (`fused_kernel`; `benchmarks/aot_cache.py` compiles them ahead of time)."""
  key = (bool(fast), int(block), regs)
  if key not in _FUSED_SHAPES:
    _FUSED_SHAPES[key] = wp.kernel(_solve_fused, module="unique", cuda_max_registers=regs,
                                   module_options={"fast_math": bool(fast), "enable_backward": False, "block_dim": int(block)})
  return _FUSED_SHAPES[key]


def use_shared(model: SpongeModel, device) -> bool:
  """Whether the fused solve runs as `solve_shared`: if `SpongeModel.shared_solve` asks for it and
  a world's nodes fit (SHARED_NODES). Off by default until it has been timed and checked on a card
  (the CPU runs it too, for its tests)."""
  return bool(model.shared_solve) and model.nnode <= SHARED_NODES


def launch_fused(model: SpongeModel, state: SpongeState, cs: ColliderSet, poses_next: ColliderPoses, dt: float, body_impulse,
                 ncollider: int | None = None, surf: selfcontact.SurfaceNodes | None = None, iterations: int | None = None,
                 pairs: selfcontact.Pairs | None = None, near: NearGeoms | None = None):
  """The fused solve's launch, one block per world. ncollider, surf, iterations, pairs and near replace
  the scene's (`benchmarks/phases.py` times the solve with parts of it left out or done the old way)."""
  nw, nn, dev = state.nworld, model.nnode, state.x.device
  block, regs = fused_shape(model, dev, nw)
  if use_shared(model, dev):
    # one build, without a register cap: it takes ~240 registers, so at most FUSED_BLOCK threads
    kernel, block = solve_shared, min(block, FUSED_BLOCK)
  else:
    kernel = fused_kernel(model.fast_math, dev, block, regs)
  nlane = block if dev.is_cuda else 1
  sc = state.surfaces
  wp.launch_tiled(
    kernel, dim=[nw], block_dim=nlane,
    inputs=[model.tets, model.nodes, cs.colliders, cs.ncollider if ncollider is None else ncollider, state.near if near is None else near, nn, model.margin,
            model.iterations if iterations is None else iterations, model.color_start_d, sc.surf if surf is None else surf,
            model.rest_d, dt, nlane, poses_next, state.inv_mass, state.x_prev, sc.pairs if pairs is None else pairs, state.dx, state.lam, body_impulse, sc.corr],
    device=dev,
  )


def solve(model: SpongeModel, state: SpongeState, cs: ColliderSet, poses_next: ColliderPoses, dt: float, body_impulse):
  """`iterations` sweeps of the 24 conflict-free colour passes, the rigid contacts and the
  sponges' surfaces pushed out of each other (`selfcontact`): launches per colour and sweep, or
  (`use_fused`) all of them in one launch."""
  nw, nn, dev = state.nworld, model.nnode, state.x.device
  state.surfaces.refit(state, model.candidates)
  if cs.ncollider and not model.candidates:
    state.near.count.fill_(-1)
  elif cs.ncollider:
    wp.launch(
      gather_near, dim=(nw, nn),
      inputs=[model.nodes, cs.colliders, cs.ncollider, nn, NEAR_REACH * model.spacing_max, dt, poses_next, state.x_prev, state.dx],
      outputs=[state.near], device=dev,
    )
  if use_fused(model, dev, nw):
    launch_fused(model, state, cs, poses_next, dt, body_impulse)
    return
  color_kernel = fastmath.choose(solve_color, model.fast_math, dev)
  for it in range(model.iterations):
    for c in range(lattice.NCOLOR):
      a, b = int(model.color_start[c]), int(model.color_start[c + 1])
      if b > a:
        wp.launch(
          color_kernel, dim=(nw, b - a),
          inputs=[model.tets, model.nodes, cs.colliders, nn, a, dt, poses_next, state.inv_mass, state.x_prev, state.dx, state.lam,
                  body_impulse, it == 0],
          device=dev,
        )
    if cs.ncollider:
      wp.launch(
        contacts, dim=(nw, nn),
        inputs=[model.nodes, cs.colliders, cs.ncollider, state.near, nn, model.margin, dt, poses_next, state.inv_mass, state.x_prev,
                state.dx, body_impulse],
        device=dev,
      )
    state.surfaces.push(model, state)


def finish(model: SpongeModel, state: SpongeState, dt: float, health: Health):
  """Velocities from the positions, then the damping."""
  nw, nn, dev = state.nworld, model.nnode, state.x.device
  mo = state.moments
  damped = model.damped
  wp.launch(
    update_velocity, dim=(nw, nn),
    inputs=[model.nodes, nn, model.sponge_first, model.damping, dt, state.x_prev, state.dx, state.x_lo, state.x, state.v, mo, health],
    device=dev,
  )
  if damped:
    wp.launch(
      damp_velocity, dim=(nw, nn),
      inputs=[model.nodes, nn, model.sponge_first, model.sponge_mass, model.damping, dt, state.x, mo, state.v], device=dev,
    )


def reset(model: SpongeModel, state: SpongeState, mask: wp.array):
  wp.launch(reset_nodes, dim=(state.nworld, model.nnode), inputs=[model.nnode, mask, model.rest_d], outputs=[state.x, state.v, state.x_lo], device=state.x.device)
