"""Weakly compressible SPH water: model, state and solver.

All particle arrays are flat over worlds, shape (nworld * n,), with world w
owning the slice [w n, (w + 1) n). Every substep the particles are sorted by
grid cell (stable radix sort, then cell ranges), which both builds the
neighbour grid and keeps neighbour reads coalesced. Arrays keep the sorted
order between substeps; `pid` maps each slot back to the particle's original
index, so the public accessors return particles in a fixed order.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

from . import geometry
from .geometry import ColliderPoses, Colliders, add_body_impulse, collider_point_velocity, collider_sdf
from . import porous
from .grid import Grid, cell_coords, cell_keys, cell_ranges, make_grid
from .porous import ControlNodes
from .sph import cohesion_c, cubic_dw, cubic_w, table_lookup, wall_table

INT_MAX = 2147483647


@wp.struct
class FluidParams:
  n: int  # particles per world
  mass: float  # kg per particle
  rho0: float  # kg/m^3
  h: float  # kernel support radius, m
  stiffness: float  # Tait B, Pa
  nu: float  # kinematic viscosity, m^2/s
  alpha: float  # Monaghan artificial viscosity
  c: float  # speed of sound, m/s
  gamma: float  # surface tension coefficient
  xsph: float
  gravity: wp.vec3
  lo: wp.vec3  # domain box
  hi: wp.vec3


@wp.struct
class WallTables:
  d0: float
  step: float
  psi: wp.array(dtype=float)
  dpsi: wp.array(dtype=float)
  visc_n: wp.array(dtype=float)
  visc_t: wp.array(dtype=float)
  hyd_n: wp.array(dtype=float)
  hyd_t: wp.array(dtype=float)


@wp.struct
class Health:
  """First step at which a world went wrong (INT_MAX: never), shape (nworld,)."""

  nan_step: wp.array(dtype=int)
  escape_step: wp.array(dtype=int)
  step: wp.array(dtype=int)  # (nworld,) MuJoCo steps taken since load or reset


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


@wp.func
def wall_open_fraction(
  walls: WallTables, colliders: Colliders, poses: ColliderPoses, worldid: int, ncollider: int, x: wp.vec3, h: float
):
  """Product of (1 - psi) over walls: where walls meet (edges, corners), their solid regions
  overlap, and the union's kernel share is 1 - prod(1 - psi) rather than the sum."""
  open_frac = float(1.0)
  for cid in range(ncollider):
    s = collider_sdf(colliders, poses, worldid, cid, x, h)
    if s[0] < h:
      open_frac *= 1.0 - table_lookup(walls.psi, walls.d0, walls.step, s[0])
  return open_frac


@wp.kernel
def density_pressure(
  # Model:
  params: FluidParams,
  grid: Grid,
  walls: WallTables,
  colliders: Colliders,
  ncollider: int,
  # State in:
  poses: ColliderPoses,
  nodes: ControlNodes,
  x_in: wp.array(dtype=wp.vec3),
  cell_start_in: wp.array(dtype=int),
  cell_end_in: wp.array(dtype=int),
  # State out:
  rho_out: wp.array(dtype=float),
  p_out: wp.array(dtype=float),
  normal_out: wp.array(dtype=wp.vec3),
  chi_out: wp.array(dtype=float),
):
  worldid, k = wp.tid()
  i = worldid * params.n + k
  xi = x_in[i]
  h = params.h
  c = cell_coords(grid, xi)
  base = worldid * grid.ncell
  rho = float(0.0)
  nrm = wp.vec3(0.0)
  for a in range(wp.max(c[0] - 1, 0), wp.min(c[0] + 2, grid.nx)):
    for b in range(wp.max(c[1] - 1, 0), wp.min(c[1] + 2, grid.ny)):
      for cz in range(wp.max(c[2] - 1, 0), wp.min(c[2] + 2, grid.nz)):
        cell = base + (a * grid.ny + b) * grid.nz + cz
        for j in range(cell_start_in[cell], cell_end_in[cell]):
          r = xi - x_in[j]
          d = wp.length(r)
          if d < h:
            rho += cubic_w(d, h)
            if d > 1.0e-9:
              nrm += r * (cubic_dw(d, h) / d)
  rho *= params.mass
  rho += params.rho0 * (1.0 - wall_open_fraction(walls, colliders, poses, worldid, ncollider, xi, h))
  # sponge nodes add their solid share (1 - porosity) rho0, so that saturated pores sit at rest
  # density instead of in tension; chi, the nodes' kernel sum, normalises the drag shares
  chi = float(0.0)
  if nodes.nnode > 0:
    solid = float(0.0)
    for a in range(wp.max(c[0] - 1, 0), wp.min(c[0] + 2, grid.nx)):
      for b in range(wp.max(c[1] - 1, 0), wp.min(c[1] + 2, grid.ny)):
        for cz in range(wp.max(c[2] - 1, 0), wp.min(c[2] + 2, grid.nz)):
          cell = base + (a * grid.ny + b) * grid.nz + cz
          for jj in range(nodes.cell_start[cell], nodes.cell_end[cell]):
            nid = nodes.sorted[jj]
            d = wp.length(xi - nodes.x[nid])
            if d < h:
              k_ = nid - worldid * nodes.nnode
              wv = cubic_w(d, h) * nodes.volume[k_]
              chi += wv
              solid += wv * nodes.solid[k_]
    rho += params.rho0 * solid
  chi_out[i] = chi
  rho_out[i] = rho
  ratio = rho / params.rho0
  r2 = ratio * ratio
  p_out[i] = wp.max(params.stiffness * (r2 * r2 * r2 * ratio - 1.0), 0.0)
  normal_out[i] = nrm * (h * params.mass / params.rho0)


@wp.kernel
def fluid_forces(
  # Model:
  params: FluidParams,
  grid: Grid,
  walls: WallTables,
  colliders: Colliders,
  ncollider: int,
  dt: float,
  # State in:
  poses_now: ColliderPoses,
  nodes: ControlNodes,
  x_in: wp.array(dtype=wp.vec3),
  v_in: wp.array(dtype=wp.vec3),
  rho_in: wp.array(dtype=float),
  p_in: wp.array(dtype=float),
  normal_in: wp.array(dtype=wp.vec3),
  chi_in: wp.array(dtype=float),
  cell_start_in: wp.array(dtype=int),
  cell_end_in: wp.array(dtype=int),
  # State out:
  v_star_out: wp.array(dtype=wp.vec3),
  vsmooth_out: wp.array(dtype=wp.vec3),
  pbar_out: wp.array(dtype=float),
  ksum_out: wp.array(dtype=float),
  body_impulse_out: wp.array2d(dtype=wp.spatial_vector),
):
  """Velocities after every force but the sponge's drag, which needs them lumped first."""
  worldid, k = wp.tid()
  i = worldid * params.n + k
  xi = x_in[i]
  vi = v_in[i]
  rhoi = rho_in[i]
  pi = p_in[i]
  ni = normal_in[i]
  h = params.h
  hs = 0.5 * h
  eps = 0.01 * hs * hs
  m = params.mass
  pri = pi / (rhoi * rhoi)
  acc = params.gravity
  vsmooth = wp.vec3(0.0)
  # pressure gradient with the first-order (Bonet-Lok) correction, so that it is right next to
  # walls too, where half of the neighbours are missing
  gp = wp.vec3(0.0)
  moment = wp.mat33(0.0)
  c = cell_coords(grid, xi)
  base = worldid * grid.ncell
  for a in range(wp.max(c[0] - 1, 0), wp.min(c[0] + 2, grid.nx)):
    for b in range(wp.max(c[1] - 1, 0), wp.min(c[1] + 2, grid.ny)):
      for cz in range(wp.max(c[2] - 1, 0), wp.min(c[2] + 2, grid.nz)):
        cell = base + (a * grid.ny + b) * grid.nz + cz
        for j in range(cell_start_in[cell], cell_end_in[cell]):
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
          coef += 10.0 * params.nu / rhoj * vr / (d * d + eps)
          # Monaghan artificial viscosity on approaching pairs
          if vr < 0.0:
            mu = hs * vr / (d * d + eps)
            coef += params.alpha * params.c * mu / (0.5 * (rhoi + rhoj))
          acc += grad * (m * coef)
          vj = m / rhoj
          gp += grad * (vj * (p_in[j] - pi))
          moment -= wp.outer(grad, r) * vj
          if params.gamma > 0.0:
            kij = 2.0 * params.rho0 / (rhoi + rhoj)
            st = -params.gamma * m * cohesion_c(d, h) * r / d - params.gamma * (ni - normal_in[j])
            acc += st * kij
          if params.xsph > 0.0:
            vsmooth += (v_in[j] - vi) * (2.0 * m / (rhoi + rhoj) * cubic_w(d, h))
  grad_p = wp.vec3(0.0)
  if wp.abs(wp.determinant(moment)) > 0.05:
    grad_p = wp.inverse(moment) @ gp
  # walls: the pressure force is the gradient of the fluid's energy with respect to the walls'
  # share of its density (Akinci 2012: p_i / rho_i^2 once, no mirrored second term, which would not
  # be conservative and makes water ring where walls meet); the gradient of the union's share
  # 1 - prod(1 - psi_k) weights each wall by the open share the others leave
  open_all = wall_open_fraction(walls, colliders, poses_now, worldid, ncollider, xi, h)
  for cid in range(ncollider):
    s = collider_sdf(colliders, poses_now, worldid, cid, xi, h)
    if s[0] < h:
      nrm = wp.vec3(s[1], s[2], s[3])
      others = open_all / wp.max(1.0 - table_lookup(walls.psi, walls.d0, walls.step, s[0]), 1.0e-3)
      dpsi = table_lookup(walls.dpsi, walls.d0, walls.step, s[0]) * others
      aw = nrm * (-pri * params.rho0 * dpsi)
      # the wall's lattice also carries the pressure a fluid neighbour there would have,
      # extrapolated with the local gradient (as Adami et al. 2012 extrapolate to wall
      # particles); without it the layers at a wall sit over-pressured
      gn = wp.dot(grad_p, nrm)
      hn = table_lookup(walls.hyd_n, walls.d0, walls.step, s[0])
      ht = table_lookup(walls.hyd_t, walls.d0, walls.step, s[0])
      aw -= (nrm * (hn * gn) + (grad_p - nrm * gn) * ht) * (params.rho0 / (rhoi * rhoi) * others)
      acc += aw
      add_body_impulse(colliders, poses_now, worldid, cid, xi, -m * dt * aw, body_impulse_out)
  # sponge nodes: the pressure on their solid share and the suction of their control pressure,
  # the exact opposite of what porous.node_pressure gives the node
  if nodes.nnode > 0:
    hsuc = nodes.h_suction
    chi_i = chi_in[i]
    r_ = nodes.reach
    # the control pressure interpolated here (Shepard) and the nodes' kernel sum: the suction
    # is the gradient of the control pressure, normalised where the sponge ends inside the
    # kernel (else a thin column would draw water up too little), plus the jump at the sponge's
    # boundary (the capillary barrier that holds water in)
    ksum = float(0.0)
    psum = float(0.0)
    for a in range(wp.max(c[0] - r_, 0), wp.min(c[0] + r_ + 1, grid.nx)):
      for b in range(wp.max(c[1] - r_, 0), wp.min(c[1] + r_ + 1, grid.ny)):
        for cz in range(wp.max(c[2] - r_, 0), wp.min(c[2] + r_ + 1, grid.nz)):
          cell = base + (a * grid.ny + b) * grid.nz + cz
          for jj in range(nodes.cell_start[cell], nodes.cell_end[cell]):
            nid = nodes.sorted[jj]
            d = wp.length(xi - nodes.x[nid])
            if d < hsuc:
              k_ = nid - worldid * nodes.nnode
              wv = porous.suction_weight(nodes, k_, chi_i) * nodes.volume[k_] * cubic_w(d, hsuc)
              ksum += wv
              psum += wv * nodes.pressure[nid]
    pbar = float(0.0)
    if ksum > 0.0:
      pbar = psum / ksum
    pbar_out[i] = pbar
    ksum_out[i] = ksum
    for a in range(wp.max(c[0] - r_, 0), wp.min(c[0] + r_ + 1, grid.nx)):
      for b in range(wp.max(c[1] - r_, 0), wp.min(c[1] + r_ + 1, grid.ny)):
        for cz in range(wp.max(c[2] - r_, 0), wp.min(c[2] + r_ + 1, grid.nz)):
          cell = base + (a * grid.ny + b) * grid.nz + cz
          for jj in range(nodes.cell_start[cell], nodes.cell_end[cell]):
            nid = nodes.sorted[jj]
            r = xi - nodes.x[nid]
            d = wp.length(r)
            if d < 1.0e-9:
              continue
            k_ = nid - worldid * nodes.nnode
            vn = nodes.volume[k_]
            if d < h:
              acc -= r * (cubic_dw(d, h) / d * nodes.solid[k_] * params.rho0 * vn * pri)
            if d < hsuc:
              cp = porous.suction_coef(nodes, k_, nodes.pressure[nid], chi_i, pbar, ksum) * vn / params.rho0
              acc -= r * (cubic_dw(d, hsuc) / d * cp)
  v = vi + acc * dt
  # walls: viscous friction, implicit so that large viscosity stays stable. As between particles,
  # the artificial viscosity acts only on approach (it is no physical friction), so slip stays free.
  nu_art = params.alpha * params.c * hs / 10.0
  for cid in range(ncollider):
    s = collider_sdf(colliders, poses_now, worldid, cid, xi, h)
    if s[0] < h:
      nrm = wp.vec3(s[1], s[2], s[3])
      vw = collider_point_velocity(poses_now, worldid, cid, xi)
      rel = v - vw
      rn = wp.dot(rel, nrm)
      rt = rel - nrm * rn
      nu_n = params.nu
      if rn < 0.0:
        nu_n += nu_art
      kn = -10.0 * nu_n * table_lookup(walls.visc_n, walls.d0, walls.step, s[0])
      kt = -10.0 * params.nu * table_lookup(walls.visc_t, walls.d0, walls.step, s[0])
      rel_new = nrm * (rn / (1.0 + kn * dt)) + rt / (1.0 + kt * dt)
      dv = rel_new - rel
      v += dv
      add_body_impulse(colliders, poses_now, worldid, cid, xi, -m * dv, body_impulse_out)
  v_star_out[i] = v
  vsmooth_out[i] = vsmooth


@wp.kernel
def fluid_integrate(
  # Model:
  params: FluidParams,
  grid: Grid,
  colliders: Colliders,
  ncollider: int,
  dt: float,
  # State in:
  poses_next: ColliderPoses,
  nodes: ControlNodes,
  x_in: wp.array(dtype=wp.vec3),
  v_in: wp.array(dtype=wp.vec3),
  vsmooth_in: wp.array(dtype=wp.vec3),
  chi_in: wp.array(dtype=float),
  pid_in: wp.array(dtype=int),
  health: Health,
  # State out:
  x_out: wp.array(dtype=wp.vec3),
  v_out: wp.array(dtype=wp.vec3),
  pid_out: wp.array(dtype=int),
  body_impulse_out: wp.array2d(dtype=wp.spatial_vector),
):
  worldid, k = wp.tid()
  i = worldid * params.n + k
  xi = x_in[i]
  v = v_in[i]
  h = params.h
  m = params.mass
  # sponge drag: this particle's shares of the implicit two-body updates of the nodes around it
  if nodes.nnode > 0:
    c = cell_coords(grid, xi)
    base = worldid * grid.ncell
    norm = 1.0 / wp.max(chi_in[i], 0.5)
    for a in range(wp.max(c[0] - 1, 0), wp.min(c[0] + 2, grid.nx)):
      for b in range(wp.max(c[1] - 1, 0), wp.min(c[1] + 2, grid.ny)):
        for cz in range(wp.max(c[2] - 1, 0), wp.min(c[2] + 2, grid.nz)):
          cell = base + (a * grid.ny + b) * grid.nz + cz
          for jj in range(nodes.cell_start[cell], nodes.cell_end[cell]):
            nid = nodes.sorted[jj]
            d = wp.length(xi - nodes.x[nid])
            if d < h:
              v += nodes.dv[nid] * (nodes.volume[nid - worldid * nodes.nnode] * cubic_w(d, h) * norm)
  xn = xi + (v + vsmooth_in[i] * params.xsph) * dt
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
  x0_in: wp.array(dtype=wp.vec3),
  v0_in: wp.array(dtype=wp.vec3),
  x_out: wp.array(dtype=wp.vec3),
  v_out: wp.array(dtype=wp.vec3),
  pid_out: wp.array(dtype=int),
):
  worldid, k = wp.tid()
  if not mask_in[worldid]:
    return
  i = worldid * n + k
  x_out[i] = x0_in[i]
  v_out[i] = v0_in[i]
  pid_out[i] = k


@dataclasses.dataclass
class FluidBlock:
  """One `mjsponge.fluid` instance: particles [start, stop) of each world."""

  name: str
  start: int
  stop: int
  config: dict


@dataclasses.dataclass
class FluidModel:
  """Static description of all fluid in a scene (shared by every world)."""

  blocks: list
  n: int
  nworld: int
  spacing: float
  params: FluidParams
  grid: Grid
  walls: WallTables
  x0: np.ndarray  # (n, 3) initial positions, original order
  substep_bounds: dict  # the time-step limits that set the substep count, s


class FluidState:
  """Device arrays of the fluid, flat over worlds (nworld * n,)."""

  def __init__(self, model: FluidModel, device):
    N = model.n * model.nworld
    ncell = model.grid.ncell * model.nworld
    z3 = lambda: wp.zeros(N, dtype=wp.vec3, device=device)
    zf = lambda: wp.zeros(N, dtype=float, device=device)
    x0 = np.tile(model.x0.astype(np.float32), (model.nworld, 1))
    self.x0 = wp.array(x0, dtype=wp.vec3, device=device)
    self.v0 = z3()
    self.x = wp.array(x0, dtype=wp.vec3, device=device)
    self.v = z3()
    pid = np.tile(np.arange(model.n, dtype=np.int32), model.nworld)
    self.pid = wp.array(pid, dtype=int, device=device)
    self.x_sorted, self.v_sorted = z3(), z3()
    self.pid_sorted = wp.zeros(N, dtype=int, device=device)
    self.rho, self.p = zf(), zf()
    self.normal = z3()
    self.chi = zf()  # sponge nodes' kernel sum at each particle
    self.pbar, self.ksum = zf(), zf()  # control pressure interpolated at each particle; its kernel sum
    self.v_star, self.vsmooth = z3(), z3()  # velocity after the force phase; XSPH smoothing
    self.keys = wp.zeros(2 * N, dtype=int, device=device)
    self.values = wp.zeros(2 * N, dtype=int, device=device)
    self.cell_start = wp.zeros(ncell, dtype=int, device=device)
    self.cell_end = wp.zeros(ncell, dtype=int, device=device)


def sound_speed(cfg_c: float, gravity: np.ndarray, height: float) -> float:
  if cfg_c > 0:
    return cfg_c
  g = float(np.linalg.norm(gravity)) or 9.81  # zero gravity: still scale with a 1 g column
  return 10.0 * math.sqrt(2.0 * g * max(height, 1e-6))


def build_model(blocks_cfg, mjm, mjd, colliders, nworld: int, domain, device, source: str, keep_out=()) -> FluidModel:
  """blocks_cfg: list of (body name, body id, config, body xpos, body xmat) at load.

  keep_out: (vertices, triangles) of closed surfaces (dry sponges) that a block's water does not
  start in; a block with config["points"] gives its particles itself.

  The blocks share one material (mjcf.extract_instances checks config.FLUID_SHARED_KEYS).
  """
  from .config import ConfigError

  first_name, _, first, _, _ = blocks_cfg[0]
  dx = first["spacing"]
  gravity = np.asarray(mjm.opt.gravity, dtype=float)
  gmag = float(np.linalg.norm(gravity))
  up = -gravity / gmag if gmag > 0 else np.array([0.0, 0.0, 1.0])
  raw = []
  for name, bid, cfg, xpos, xmat in blocks_cfg:
    if cfg.get("points") is not None:  # water placed by the caller (a wet sponge's pores), world frame
      raw.append(np.asarray(cfg["points"], dtype=float).reshape(-1, 3))
      continue
    size = np.asarray(cfg["size"])
    counts = np.maximum(np.round(2 * size / dx).astype(int), 1)
    axes = [(np.arange(c) + 0.5) * dx - c * dx / 2 for c in counts]
    local = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    raw.append(local @ xmat.T + xpos)
  height = max(float(np.ptp(w @ up)) + dx for w in raw if len(w))
  c = sound_speed(first["sound_speed"], gravity, height)
  rho0 = first["density"]
  stiffness = rho0 * c * c / 7.0
  positions, blocks = [], []
  for (name, bid, cfg, xpos, xmat), world in zip(blocks_cfg, raw):
    if gmag > 0 and cfg.get("points") is None:
      # start in hydrostatic equilibrium: each particle's depth shrinks by rho0 / rho(depth) of
      # the Tait law, so the column does not first fall and then ring acoustically for seconds
      h_up = world @ up
      top = h_up.max() + 0.5 * dx
      depth = top - h_up
      ratio = (1.0 + rho0 * gmag * depth / stiffness) ** (1.0 / 7.0)
      world = world + np.outer(depth * (1.0 - 1.0 / ratio), up)
    # particles that would start inside a solid are not created (a body placed in the water)
    keep = geometry.points_clearance(colliders, mjd, world, dx, device) > 0.25 * dx
    if cfg.get("points") is None:
      for verts, tris in keep_out:
        keep &= ~porous.points_inside(verts, tris, world, device)
    world = world[keep]
    if len(world) == 0:
      raise ConfigError(source, name, "size", "every particle of the block starts inside a solid geom")
    start = sum(len(p) for p in positions)
    blocks.append(FluidBlock(name, start, start + len(world), cfg))
    positions.append(world)
  x0 = np.concatenate(positions)
  n = len(x0)
  h = first["smoothing"] * dx
  nu = first["viscosity"]

  p = FluidParams()
  p.n = n
  p.mass = rho0 * dx**3
  p.rho0 = rho0
  p.h = h
  p.stiffness = stiffness
  p.nu = nu
  p.alpha = first["artificial_viscosity"]
  p.c = c
  p.gamma = first["surface_tension"]
  p.xsph = first["xsph"]
  p.gravity = wp.vec3(*gravity)
  lo, hi = np.asarray(domain[:3]), np.asarray(domain[3:])
  p.lo, p.hi = wp.vec3(*lo), wp.vec3(*hi)

  g = make_grid(lo, hi, h)
  if g.ncell * nworld >= 2**31 - 1:
    raise ConfigError(
      source, first_name, "domain", f"the fluid domain needs {g.ncell} grid cells per world; give a smaller 'domain' box"
    )

  t = wall_table(dx, h)
  wt = WallTables()
  wt.d0, wt.step = t.d0, t.step
  wt.psi = wp.array(t.psi.astype(np.float32), dtype=float, device=device)
  wt.dpsi = wp.array(t.dpsi.astype(np.float32), dtype=float, device=device)
  wt.visc_n = wp.array(t.visc_n.astype(np.float32), dtype=float, device=device)
  wt.visc_t = wp.array(t.visc_t.astype(np.float32), dtype=float, device=device)
  wt.hyd_n = wp.array(t.hyd_n.astype(np.float32), dtype=float, device=device)
  wt.hyd_t = wp.array(t.hyd_t.astype(np.float32), dtype=float, device=device)

  nu_eff = nu + p.alpha * c * 0.5 * h / 10.0
  bounds = {"sound": first["cfl"] * h / c, "viscosity": 0.125 * h * h / max(nu_eff, 1e-12)}
  if gmag > 0:
    bounds["gravity"] = 0.25 * math.sqrt(h / gmag)
  return FluidModel(blocks, n, nworld, dx, p, g, wt, x0, bounds)


def _empty_nodes(device) -> ControlNodes:
  """Control nodes of a scene without sponges (the kernels skip them)."""
  cn = ControlNodes()
  cn.nnode, cn.reach, cn.h_suction = 0, 1, 0.0
  one3 = lambda: wp.zeros(1, dtype=wp.vec3, device=device)
  cn.x, cn.dv = one3(), one3()
  cn.volume, cn.solid, cn.pressure = (wp.zeros(1, dtype=float, device=device) for _ in range(3))
  cn.surface = wp.zeros(1, dtype=int, device=device)
  cn.sorted, cn.cell_start, cn.cell_end = (wp.zeros(1, dtype=int, device=device) for _ in range(3))
  return cn


class FluidSolver:
  """Runs fluid substeps against the rigid colliders (and the sponges' control nodes, if any)."""

  def __init__(self, model: FluidModel, colliders: geometry.ColliderSet, device):
    self.model = model
    self.colliders = colliders
    self.state = FluidState(model, device)
    self.device = device
    self.pores = None  # porous.PoreCoupling, set by the simulation when the scene has sponges
    self._no_nodes = _empty_nodes(device)

  def _bin(self):
    """Sorts the particles (and the sponges' control nodes) into the cell grid; returns the nodes."""
    m, s = self.model, self.state
    N = m.n * m.nworld
    wp.launch(cell_keys, dim=(m.nworld, m.n), inputs=[m.grid, m.n, s.x], outputs=[s.keys, s.values], device=self.device)
    wp.utils.radix_sort_pairs(s.keys, s.values, N)
    s.cell_start.zero_()
    s.cell_end.zero_()
    wp.launch(cell_ranges, dim=N, inputs=[N, s.keys], outputs=[s.cell_start, s.cell_end], device=self.device)
    wp.launch(
      gather_sorted,
      dim=N,
      inputs=[s.values, s.x, s.v, s.pid],
      outputs=[s.x_sorted, s.v_sorted, s.pid_sorted],
      device=self.device,
    )
    if self.pores is None:
      return self._no_nodes
    self.pores.begin()
    self.pores.sort_nodes()
    return self.pores.nodes

  def prime_saturation(self):
    """The sponges' saturation for the state as it stands (after load or reset), so that it does
    not read 0 until the first step. Only the sorted copies and the node arrays are written."""
    if self.pores is not None:
      self._bin()
      self.pores.pressure_pass(self.state)

  def substep(self, poses_now: ColliderPoses, poses_next: ColliderPoses, dt: float, health: Health, body_impulse, sponge_substep=None):
    """One substep; `sponge_substep()` runs between the force phase and the integration, where the
    implicit drag couples the two."""
    m, s = self.model, self.state
    dim = (m.nworld, m.n)
    nodes = self._bin()
    pores = self.pores
    cs = self.colliders
    wp.launch(
      density_pressure,
      dim=dim,
      inputs=[m.params, m.grid, m.walls, cs.colliders, cs.ncollider, poses_now, nodes, s.x_sorted, s.cell_start, s.cell_end],
      outputs=[s.rho, s.p, s.normal, s.chi],
      device=self.device,
    )
    if pores is not None:
      pores.pressure_pass(s)
    wp.launch(
      fluid_forces,
      dim=dim,
      inputs=[
        m.params, m.grid, m.walls, cs.colliders, cs.ncollider, dt,
        poses_now, nodes, s.x_sorted, s.v_sorted, s.rho, s.p, s.normal, s.chi, s.cell_start, s.cell_end,
      ],
      outputs=[s.v_star, s.vsmooth, s.pbar, s.ksum, body_impulse],
      device=self.device,
    )
    if pores is not None:
      pores.lump_pass(s, poses_now, dt, body_impulse)
    if sponge_substep is not None:
      sponge_substep()
    if pores is not None:
      pores.give_back_pass(poses_next, dt, body_impulse)
    wp.launch(
      fluid_integrate,
      dim=dim,
      inputs=[
        m.params, m.grid, cs.colliders, cs.ncollider, dt,
        poses_next, nodes, s.x_sorted, s.v_star, s.vsmooth, s.chi, s.pid_sorted, health,
      ],
      outputs=[s.x, s.v, s.pid, body_impulse],
      device=self.device,
    )

  def reset(self, mask: wp.array):
    m, s = self.model, self.state
    wp.launch(
      reset_worlds, dim=(m.nworld, m.n), inputs=[m.n, mask, s.x0, s.v0], outputs=[s.x, s.v, s.pid], device=self.device
    )

  # host-side accessors (original particle order)
  def _unsort(self, arr: wp.array) -> np.ndarray:
    m = self.model
    a = arr.numpy().reshape(m.nworld, m.n, -1)
    pid = self.state.pid.numpy().reshape(m.nworld, m.n)
    out = np.empty_like(a)
    np.put_along_axis(out, pid[..., None], a, axis=1)
    return out

  def positions(self) -> np.ndarray:
    return self._unsort(self.state.x)

  def velocities(self) -> np.ndarray:
    return self._unsort(self.state.v)

  def _assign_sorted(self, arr: wp.array, values: np.ndarray):
    """Writes per-particle values given in original order into a slot-ordered state array."""
    m = self.model
    values = np.broadcast_to(np.asarray(values, dtype=np.float32), (m.nworld, m.n, 3))
    pid = self.state.pid.numpy().reshape(m.nworld, m.n)
    arr.assign(wp.array(np.take_along_axis(values, pid[..., None], axis=1).reshape(-1, 3), dtype=wp.vec3, device=self.device))

  def set_velocities(self, v: np.ndarray):
    self._assign_sorted(self.state.v, v)

  def set_positions(self, x: np.ndarray):
    self._assign_sorted(self.state.x, x)

  def densities(self) -> np.ndarray:
    """Density (kg/m^3) from the last substep, (nworld, n) in original order."""
    return self._unsort(self.state.rho)[..., 0]

  def pressures(self) -> np.ndarray:
    """Pressure (Pa) from the last substep, (nworld, n) in original order."""
    return self._unsort(self.state.p)[..., 0]
