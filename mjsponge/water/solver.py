"""Weakly compressible SPH water: the phases of one substep, as functions of (model, state).

A substep, in order (`mjsponge.stepper` interleaves the couplings' passes):
  bin         sort the particles by cell (the neighbour grid), gather sorted copies;
  densities   density (particles and walls), Tait pressure, colour-field normal;
  forces      pressure, viscosity, surface tension, walls and the couplings' acc_ext -> v*,
              then the implicit wall friction;
  integrate   x += (v* + xsph) dt, no particle left inside a solid, health flags.
Equations: docs/physics.md, "Water". The water knows nothing of sponges: the pore coupling
(`mjsponge.couplings.pores`) adds to rho and p, writes acc_ext and adds to v* between these phases.
"""

from __future__ import annotations

import warp as wp

from .. import fastmath
from ..geometry import ColliderPoses, Colliders, ColliderSet, add_body_impulse, collider_point_velocity, collider_sdf
from ..grid import Grid, neighbour_run, neighbourhood
from ..lanes import lane_sum, lane_sum3, lane_sum33
from ..types import Health
from .model import FluidMaterial, FluidModel, FluidParams, FluidState, WallTables
from .sph import cohesion_c, cubic_dw, cubic_w, table_lookup

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})


@wp.func
def tait_pressure(mat: FluidMaterial, rho: float):
  """Tait's equation of state with exponent 7, clamped at zero (no tension)."""
  ratio = rho / mat.rho0
  r2 = ratio * ratio
  return wp.max(mat.stiffness * (r2 * r2 * r2 * ratio - 1.0), 0.0)


@wp.kernel
def gather_sorted(
  perm_in: wp.array(dtype=int),
  x_in: wp.array(dtype=wp.vec3),
  v_in: wp.array(dtype=wp.vec3),
  pid_in: wp.array(dtype=int),
  x_out: wp.array(dtype=wp.vec3),
  v_out: wp.array(dtype=wp.vec3),
  pid_out: wp.array(dtype=int),
):
  i = wp.tid()
  j = perm_in[i]
  x_out[i] = x_in[j]
  v_out[i] = v_in[j]
  pid_out[i] = pid_in[j]


NEAR_BITS = wp.constant(32)  # colliders a particle's `near` mask holds; later ones are always tested


@wp.func
def is_near(near: wp.uint32, cid: int):
  """Whether collider cid may be within the kernel's reach, by the particle's `near` mask."""
  if cid >= NEAR_BITS:
    return True
  return ((near >> wp.uint32(cid)) & wp.uint32(1)) != wp.uint32(0)


@wp.func
def wall_open_fraction(
  walls: WallTables, colliders: Colliders, poses: ColliderPoses, worldid: int, ncollider: int, x: wp.vec3, h: float,
  near: wp.uint32,
):
  """Product of (1 - psi) over walls: where walls meet (edges, corners), their solid regions
  overlap, and the union's kernel share is 1 - prod(1 - psi) rather than the sum."""
  open_frac = float(1.0)
  for cid in range(ncollider):
    if not is_near(near, cid):
      continue
    s = collider_sdf(colliders, poses, worldid, cid, x, h)
    if s[0] < h:
      open_frac *= 1.0 - table_lookup(walls.psi, walls.d0, walls.step, s[0])
  return open_frac


@wp.func
def wall_open_fraction_marking(
  walls: WallTables, colliders: Colliders, poses: ColliderPoses, worldid: int, ncollider: int, x: wp.vec3, h: float,
  near_out: wp.array(dtype=wp.uint32), i: int,
):
  """`wall_open_fraction` over every collider, writing particle i's `near` mask on the way: the
  colliders closer than the kernel's support h."""
  near = wp.uint32(0)
  open_frac = float(1.0)
  for cid in range(ncollider):
    s = collider_sdf(colliders, poses, worldid, cid, x, h)
    if s[0] < h:
      open_frac *= 1.0 - table_lookup(walls.psi, walls.d0, walls.step, s[0])
      if cid < NEAR_BITS:
        near = near | (wp.uint32(1) << wp.uint32(cid))
  near_out[i] = near
  return open_frac


@wp.kernel
def density_pressure(
  # Model:
  params: FluidParams,
  material: wp.array(dtype=FluidMaterial),
  grid: Grid,
  walls: WallTables,
  colliders: Colliders,
  ncollider: int,
  lanes: int,  # threads per particle (`mjsponge.lanes`)
  # State in:
  poses: ColliderPoses,
  x_in: wp.array(dtype=wp.vec3),
  cell_start_in: wp.array(dtype=int),
  cell_end_in: wp.array(dtype=int),
  # State out:
  rho_out: wp.array(dtype=float),
  p_out: wp.array(dtype=float),
  normal_out: wp.array(dtype=wp.vec3),
  near_out: wp.array(dtype=wp.uint32),
):
  worldid, tl = wp.tid()
  k = tl // lanes
  lane = tl % lanes
  mat = material[worldid % material.shape[0]]
  i = worldid * params.n + k
  xi = x_in[i]
  h = params.h
  rho = float(0.0)
  nrm = wp.vec3(0.0)
  nb = neighbourhood(grid, worldid, xi, 1)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, cell_start_in, cell_end_in)
    for j in range(run[0] + lane, run[1], lanes):
      r = xi - x_in[j]
      d = wp.length(r)
      if d < h:
        rho += cubic_w(d, h)
        if d > 1.0e-9:
          nrm += r * (cubic_dw(d, h) / d)
  rho = lane_sum(rho, lanes)
  nrm = lane_sum3(nrm, lanes)
  if lane != 0:
    return
  rho *= mat.mass
  # this sweep over the colliders finds those within reach; the later sweeps of this substep at
  # the same position and poses (three in `fluid_forces`) test only them
  rho += mat.rho0 * (1.0 - wall_open_fraction_marking(walls, colliders, poses, worldid, ncollider, xi, h, near_out, i))
  rho_out[i] = rho
  p_out[i] = tait_pressure(mat, rho)
  normal_out[i] = nrm * (h * mat.mass / mat.rho0)


@wp.kernel
def fluid_forces(
  # Model:
  params: FluidParams,
  material: wp.array(dtype=FluidMaterial),
  grid: Grid,
  walls: WallTables,
  colliders: Colliders,
  ncollider: int,
  dt: float,
  lanes: int,  # threads per particle (`mjsponge.lanes`)
  # State in:
  poses_now: ColliderPoses,
  x_in: wp.array(dtype=wp.vec3),
  v_in: wp.array(dtype=wp.vec3),
  rho_in: wp.array(dtype=float),
  p_in: wp.array(dtype=float),
  normal_in: wp.array(dtype=wp.vec3),
  near_in: wp.array(dtype=wp.uint32),
  acc_ext_in: wp.array(dtype=wp.vec3),
  cell_start_in: wp.array(dtype=int),
  cell_end_in: wp.array(dtype=int),
  # State out:
  v_star_out: wp.array(dtype=wp.vec3),
  vsmooth_out: wp.array(dtype=wp.vec3),
  body_impulse_out: wp.array2d(dtype=wp.spatial_vector),
):
  """Velocities after gravity, the other particles, the walls and the couplings' acceleration
  (acc_ext), with the walls' friction last."""
  worldid, tl = wp.tid()
  k = tl // lanes
  lane = tl % lanes
  mat = material[worldid % material.shape[0]]
  i = worldid * params.n + k
  xi = x_in[i]
  vi = v_in[i]
  rhoi = rho_in[i]
  pi = p_in[i]
  ni = normal_in[i]
  h = params.h
  hs = 0.5 * h
  eps = 0.01 * hs * hs
  m = mat.mass
  pri = pi / (rhoi * rhoi)
  # gravity in the first lane's sum, so that one thread (the CPU's) adds up in the order it always did
  acc = wp.where(lane == 0, params.gravity, wp.vec3(0.0))
  vsmooth = wp.vec3(0.0)
  # pressure gradient with the first-order (Bonet-Lok) correction, so that it is right next to
  # walls too, where half of the neighbours are missing
  gp = wp.vec3(0.0)
  moment = wp.mat33(0.0)
  nb = neighbourhood(grid, worldid, xi, 1)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, cell_start_in, cell_end_in)
    for j in range(run[0] + lane, run[1], lanes):
      if j == i:
        continue
      r = xi - x_in[j]
      d = wp.length(r)
      if d >= h or d < 1.0e-9:
        continue
      rhoj = rho_in[j]
      grad = r * (cubic_dw(d, h) / d)
      vij = vi - v_in[j]
      vr = wp.dot(vij, r)
      # pressure (symmetric, momentum conserving)
      coef = -(pri + p_in[j] / (rhoj * rhoj))
      # laminar viscosity
      coef += 10.0 * mat.nu / rhoj * vr / (d * d + eps)
      # Monaghan artificial viscosity on approaching pairs
      if vr < 0.0:
        mu = hs * vr / (d * d + eps)
        coef += mat.alpha * mat.c * mu / (0.5 * (rhoi + rhoj))
      acc += grad * (m * coef)
      vj = m / rhoj
      gp += grad * (vj * (p_in[j] - pi))
      moment -= wp.outer(grad, r) * vj
      if mat.gamma > 0.0:
        kij = 2.0 * mat.rho0 / (rhoi + rhoj)
        st = -mat.gamma * m * cohesion_c(d, h) * r / d - mat.gamma * (ni - normal_in[j])
        acc += st * kij
      if mat.xsph > 0.0:
        vsmooth += (v_in[j] - vi) * (2.0 * m / (rhoi + rhoj) * cubic_w(d, h))
  acc = lane_sum3(acc, lanes)
  vsmooth = lane_sum3(vsmooth, lanes)
  gp = lane_sum3(gp, lanes)
  moment = lane_sum33(moment, lanes)
  if lane != 0:  # the walls and the writes: the particle's first lane
    return
  grad_p = wp.vec3(0.0)
  if wp.abs(wp.determinant(moment)) > 0.05:
    grad_p = wp.inverse(moment) @ gp
  # walls: the pressure force is the gradient of the fluid's energy with respect to the walls'
  # share of its density (Akinci 2012: p_i / rho_i^2 once, no mirrored second term, which would not
  # be conservative and makes water ring where walls meet); the gradient of the union's share
  # 1 - prod(1 - psi_k) weights each wall by the open share the others leave
  near = near_in[i]
  open_all = wall_open_fraction(walls, colliders, poses_now, worldid, ncollider, xi, h, near)
  for cid in range(ncollider):
    if not is_near(near, cid):
      continue
    s = collider_sdf(colliders, poses_now, worldid, cid, xi, h)
    if s[0] < h:
      nrm = wp.vec3(s[1], s[2], s[3])
      others = open_all / wp.max(1.0 - table_lookup(walls.psi, walls.d0, walls.step, s[0]), 1.0e-3)
      dpsi = table_lookup(walls.dpsi, walls.d0, walls.step, s[0]) * others
      aw = nrm * (-pri * mat.rho0 * dpsi)
      # the wall's lattice also carries the pressure a fluid neighbour there would have,
      # extrapolated with the local gradient (as Adami et al. 2012 extrapolate to wall
      # particles); without it the layers at a wall sit over-pressured
      gn = wp.dot(grad_p, nrm)
      hn = table_lookup(walls.hyd_n, walls.d0, walls.step, s[0])
      ht = table_lookup(walls.hyd_t, walls.d0, walls.step, s[0])
      aw -= (nrm * (hn * gn) + (grad_p - nrm * gn) * ht) * (mat.rho0 / (rhoi * rhoi) * others)
      acc += aw
      add_body_impulse(colliders, poses_now, worldid, cid, xi, -m * dt * aw, body_impulse_out)
  acc += acc_ext_in[i]
  v = vi + acc * dt
  # walls: viscous friction, implicit so that large viscosity stays stable. As between particles,
  # the artificial viscosity acts only on approach (it is no physical friction), so slip stays free.
  nu_art = mat.alpha * mat.c * hs / 10.0
  # Impact: the wall stops approach at the first layer's rest distance (dx/2), inelastically. A
  # particle short of neighbours (spray, small drops) reaches rest density only much closer in
  # (a lone one at ~0.2 dx), where psi and Tait's law make the wall far too stiff for the acoustic
  # substep: one substep's kick threw drops back at up to 1.5 times their impact speed.
  d_rest = 0.5 * wp.pow(m / mat.rho0, 1.0 / 3.0)
  for cid in range(ncollider):
    if not is_near(near, cid):
      continue
    s = collider_sdf(colliders, poses_now, worldid, cid, xi, h)
    if s[0] < h:
      nrm = wp.vec3(s[1], s[2], s[3])
      vw = collider_point_velocity(poses_now, worldid, cid, xi)
      rel = v - vw
      rn = wp.dot(rel, nrm)
      rt = rel - nrm * rn
      nu_n = mat.nu
      if rn < 0.0:
        nu_n += nu_art
      kn = -10.0 * nu_n * table_lookup(walls.visc_n, walls.d0, walls.step, s[0])
      kt = -10.0 * mat.nu * table_lookup(walls.visc_t, walls.d0, walls.step, s[0])
      rn_new = rn / (1.0 + kn * dt)
      if rn_new < 0.0:  # approach ends at d_rest this substep (speculative contact)
        rn_new = wp.max(rn_new, wp.min(-(s[0] - d_rest) / dt, 0.0))
      rel_new = nrm * rn_new + rt / (1.0 + kt * dt)
      dv = rel_new - rel
      v += dv
      add_body_impulse(colliders, poses_now, worldid, cid, xi, -m * dv, body_impulse_out)
  v_star_out[i] = v
  vsmooth_out[i] = vsmooth


@wp.kernel
def fluid_integrate(
  # Model:
  params: FluidParams,
  material: wp.array(dtype=FluidMaterial),
  colliders: Colliders,
  ncollider: int,
  dt: float,
  # State in:
  poses_next: ColliderPoses,
  x_in: wp.array(dtype=wp.vec3),
  v_in: wp.array(dtype=wp.vec3),
  vsmooth_in: wp.array(dtype=wp.vec3),
  pid_in: wp.array(dtype=int),
  health: Health,
  # State out:
  x_out: wp.array(dtype=wp.vec3),
  v_out: wp.array(dtype=wp.vec3),
  pid_out: wp.array(dtype=int),
  body_impulse_out: wp.array2d(dtype=wp.spatial_vector),
):
  worldid, k = wp.tid()
  mat = material[worldid % material.shape[0]]
  i = worldid * params.n + k
  xi = x_in[i]
  v = v_in[i]
  h = params.h
  m = mat.mass
  xn = xi + (v + vsmooth_in[i] * mat.xsph) * dt
  # walls: no particle ends a substep inside a solid
  for cid in range(ncollider):
    s = collider_sdf(colliders, poses_next, worldid, cid, xn, h)
    if s[0] < 0.0:
      nrm = wp.vec3(s[1], s[2], s[3])
      xn = xn - nrm * s[0]
      vw = collider_point_velocity(poses_next, worldid, cid, xn)
      vn = wp.dot(v - vw, nrm)
      if vn < 0.0:
        dv = -vn * nrm
        v += dv
        add_body_impulse(colliders, poses_next, worldid, cid, xn, -m * dv, body_impulse_out)
  finite = wp.isfinite(xn) and wp.isfinite(v)
  if not finite:
    wp.atomic_min(health.nan_step, worldid, health.step[worldid])
  elif (
    xn[0] < params.lo[0] or xn[1] < params.lo[1] or xn[2] < params.lo[2]
    or xn[0] > params.hi[0] or xn[1] > params.hi[1] or xn[2] > params.hi[2]
  ):
    wp.atomic_min(health.escape_step, worldid, health.step[worldid])
  x_out[i] = xn
  v_out[i] = v
  pid_out[i] = pid_in[i]


@wp.kernel
def reset_worlds(
  n: int,
  mask_in: wp.array(dtype=bool),
  x0_in: wp.array(dtype=wp.vec3),  # (n,)
  x_out: wp.array(dtype=wp.vec3),
  v_out: wp.array(dtype=wp.vec3),
  pid_out: wp.array(dtype=int),
):
  worldid, k = wp.tid()
  if not mask_in[worldid]:
    return
  i = worldid * n + k
  x_out[i] = x0_in[k]
  v_out[i] = wp.vec3(0.0)
  pid_out[i] = k


@wp.kernel
def reorder(
  n: int,
  to_original: int,  # 1: slot order -> original order; 0: back
  pid_in: wp.array(dtype=int),
  x_in: wp.array(dtype=wp.vec3),
  v_in: wp.array(dtype=wp.vec3),
  x_out: wp.array(dtype=wp.vec3),
  v_out: wp.array(dtype=wp.vec3),
):
  i = wp.tid()
  j = (i // n) * n + pid_in[i]
  if to_original != 0:
    x_out[j] = x_in[i]
    v_out[j] = v_in[i]
  else:
    x_out[i] = x_in[j]
    v_out[i] = v_in[j]


# the pair walks with fast math on CUDA (`FluidModel.fast_math`)
fastmath.variant(density_pressure)
fastmath.variant(fluid_forces)


# -- the phases ---------------------------------------------------------------------------------


def bin(model: FluidModel, state: FluidState):
  """Sorts the particles into the cell grid and gathers the sorted copies the phases read."""
  state.cells.bin(state.x)
  wp.launch(
    gather_sorted, dim=model.n * state.nworld,
    inputs=[state.cells.values, state.x, state.v, state.pid],
    outputs=[state.x_sorted, state.v_sorted, state.pid_sorted], device=state.x.device,
  )


def densities(model: FluidModel, state: FluidState, cs: ColliderSet, poses: ColliderPoses):
  c = state.cells
  wp.launch(
    fastmath.choose(density_pressure, model.fast_math, state.x.device), dim=(state.nworld, model.n * state.lanes),
    inputs=[model.params, model.material, model.grid, model.walls, cs.colliders, cs.ncollider, state.lanes, poses,
            state.x_sorted, c.cell_start, c.cell_end],
    outputs=[state.rho, state.p, state.normal, state.near], device=state.x.device,
  )


def forces(model: FluidModel, state: FluidState, cs: ColliderSet, poses: ColliderPoses, dt: float, body_impulse):
  c = state.cells
  wp.launch(
    fastmath.choose(fluid_forces, model.fast_math, state.x.device), dim=(state.nworld, model.n * state.lanes),
    inputs=[model.params, model.material, model.grid, model.walls, cs.colliders, cs.ncollider, dt, state.lanes, poses,
            state.x_sorted, state.v_sorted, state.rho, state.p, state.normal, state.near, state.acc_ext, c.cell_start,
            c.cell_end],
    outputs=[state.v_star, state.vsmooth, body_impulse], device=state.x.device,
  )


def integrate(model: FluidModel, state: FluidState, cs: ColliderSet, poses_next: ColliderPoses, dt: float,
              health: Health, body_impulse):
  wp.launch(
    fluid_integrate, dim=(state.nworld, model.n),
    inputs=[model.params, model.material, cs.colliders, cs.ncollider, dt, poses_next,
            state.x_sorted, state.v_star, state.vsmooth, state.pid_sorted, health],
    outputs=[state.x, state.v, state.pid, body_impulse], device=state.x.device,
  )


def reset(model: FluidModel, state: FluidState, mask: wp.array):
  wp.launch(
    reset_worlds, dim=(state.nworld, model.n), inputs=[model.n, mask, state.x0],
    outputs=[state.x, state.v, state.pid], device=state.x.device,
  )


def publish(model: FluidModel, state: FluidState):
  """Writes x, v into the original-order arrays the views read (end of a step)."""
  wp.launch(
    reorder, dim=model.n * state.nworld, inputs=[model.n, 1, state.pid, state.x, state.v],
    outputs=[state.x_ordered, state.v_ordered], device=state.x.device,
  )


def adopt(model: FluidModel, state: FluidState):
  """Reads x, v back from the original-order arrays, where users may have written (start of a step)."""
  wp.launch(
    reorder, dim=model.n * state.nworld, inputs=[model.n, 0, state.pid, state.x_ordered, state.v_ordered],
    outputs=[state.x, state.v], device=state.x.device,
  )
