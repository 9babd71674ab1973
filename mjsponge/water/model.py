"""The water's Model (static: material, wall tables, grid, rest particles) and State.

Particle arrays of the State are flat over worlds, shape (nworld * n,), world w owning the slice
[w n, (w + 1) n). Every substep the particles are sorted by grid cell, which both builds the
neighbour grid and keeps neighbour reads coalesced; arrays keep the sorted order between
substeps and `pid` maps each slot back to the particle's original index.

The material (`FluidMaterial`) is an array of shape (1,) when every world shares it, or
(nworld,) after `Simulation.set_param` gave worlds their own values; kernels read
`material[worldid % material.shape[0]]`, as MuJoCo Warp reads its batched model fields.
Equations: docs/physics.md, "Water".
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

from .. import geometry
from ..grid import CellSort, Grid, make_grid
from ..lanes import lanes_for
from ..loading.blocks import fluid_lattice
from ..loading.config import ConfigError
from .sph import wall_table


@wp.struct
class FluidParams:
  """What every world shares: counts, kernel support, gravity and the domain box."""

  n: int  # particles per world
  h: float  # kernel support radius, m
  gravity: wp.vec3
  lo: wp.vec3  # domain box, m
  hi: wp.vec3


@wp.struct
class FluidMaterial:
  """The SPH material of one world (or of all, when the material array has one entry)."""

  mass: float  # kg per particle, density * spacing^3
  rho0: float  # rest density, kg/m^3
  stiffness: float  # Tait B = rho0 c^2 / 7, Pa
  nu: float  # kinematic viscosity, m^2/s
  alpha: float  # Monaghan artificial viscosity
  c: float  # speed of sound, m/s
  gamma: float  # surface tension coefficient, N/m
  xsph: float  # XSPH smoothing factor


@wp.struct
class WallTables:
  """Kernel sums over the fluid's lattice continued into a solid, against signed distance."""

  d0: float
  step: float
  psi: wp.array(dtype=float)
  dpsi: wp.array(dtype=float)
  visc_n: wp.array(dtype=float)
  visc_t: wp.array(dtype=float)
  hyd_n: wp.array(dtype=float)
  hyd_t: wp.array(dtype=float)


@dataclasses.dataclass
class FluidBlock:
  """One fluid block: particles [start, stop) of each world."""

  name: str
  start: int
  stop: int
  config: dict


# fluid keys that `Simulation.set_param` may change per world (the rest change counts, the grid
# or the initial state)
MATERIAL_KEYS = ("density", "viscosity", "artificial_viscosity", "surface_tension", "xsph")


@dataclasses.dataclass
class FluidModel:
  """Static description of all fluid in a scene.

  blocks: the fluid blocks, in file order (pore water last).
  n: particles per world; spacing: particle spacing, m.
  params: shared parameters; grid: the neighbour grid over the domain; walls: wall tables.
  material: (1,) or (nworld,) FluidMaterial on the device.
  values: {key: (1,) or (nworld,) float64} the MJCF values the material was derived from.
  x0: (n, 3) initial positions in original order, m.
  """

  blocks: list
  n: int
  spacing: float
  params: FluidParams
  grid: Grid
  walls: WallTables
  material: wp.array
  values: dict
  x0: np.ndarray
  sound_speed: float  # m/s, the same in every world (it sets the initial compression)
  # on CUDA the pair walks (the water's density and forces, the pores' five) compiled with fast math
  # (`mjsponge.fastmath`); False: IEEE arithmetic, as on the CPU. Read at each launch, so set it
  # before the first step where the step is captured in a CUDA graph.
  fast_math: bool = True


def sound_speed(cfg_c: float, gravity: np.ndarray, height: float) -> float:
  if cfg_c > 0:
    return cfg_c
  g = float(np.linalg.norm(gravity)) or 9.81  # zero gravity: still scale with a 1 g column
  return 10.0 * math.sqrt(2.0 * g * max(height, 1e-6))


def material(values: dict, w: int, spacing: float, c: float) -> FluidMaterial:
  """World w's material from the MJCF values ((1,) or (nworld,) arrays by key)."""
  v = {k: float(a[w % len(a)]) for k, a in values.items()}
  m = FluidMaterial()
  m.mass = v["density"] * spacing**3
  m.rho0 = v["density"]
  m.stiffness = v["density"] * c * c / 7.0
  m.nu = v["viscosity"]
  m.alpha = v["artificial_viscosity"]
  m.c = c
  m.gamma = v["surface_tension"]
  m.xsph = v["xsph"]
  return m


def particle_mass(model: "FluidModel", nworld: int) -> np.ndarray:
  """(nworld,) kg per particle, float32-rounded as the kernels see it."""
  d = model.values["density"]
  return np.array([float(np.float32(d[w % len(d)] * model.spacing**3)) for w in range(nworld)])


def material_array(values: dict, spacing: float, c: float, device) -> wp.array:
  nmat = max(len(a) for a in values.values())
  return wp.array([material(values, w, spacing, c) for w in range(nmat)], dtype=FluidMaterial, device=device)


def substep_bounds(model: FluidModel, gmag: float) -> dict:
  """The time-step limits (s) of each world's material that set the substep count: the worst."""
  h, c = float(model.params.h), model.sound_speed
  cfl = model.blocks[0].config["cfl"]
  nu = model.values["viscosity"]
  alpha = model.values["artificial_viscosity"]
  nu_eff = np.max(nu + alpha * c * 0.5 * h / 10.0)
  bounds = {"sound": cfl * h / c, "viscosity": 0.125 * h * h / max(float(nu_eff), 1e-12)}
  if gmag > 0:
    bounds["gravity"] = 0.25 * math.sqrt(h / gmag)
  return bounds


# spacings: a particle of a block (or of a sponge's pores) starts only where it is farther than this
# from every solid, so a body placed in the water takes the particles it would hold inside it
START_CLEARANCE = 0.25


def box_particles(size: np.ndarray, dx: float, xmat: np.ndarray, xpos: np.ndarray, up) -> np.ndarray:
  """(n, 3) world positions of a box block's particles (`loading.blocks.fluid_lattice`)."""
  counts, pitch, shift = fluid_lattice(size, dx, xmat, up)
  axes = [(np.arange(c) + 0.5) * p - c * p / 2 + o for c, p, o in zip(counts, pitch, shift)]
  local = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
  return local @ xmat.T + xpos


def _deepest_geom(colliders, mjm, mjd, points, dx, device) -> str:
  """The name of the geom that holds most of the points."""
  import mujoco  # pylint: disable=import-outside-toplevel

  counts = []
  for c in range(colliders.ncollider):
    one = geometry.ColliderSet(1, geometry.build_colliders_subset(colliders, [c], device), [], colliders.geom_ids[[c]])
    counts.append(int((geometry.points_clearance(one, mjd, points, dx, device) <= START_CLEARANCE * dx).sum()))
  g = int(colliders.geom_ids[int(np.argmax(counts))])
  return f"'{mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_GEOM, g) or f'#{g}'}'"


def build_model(specs: list, mjm, mjd, colliders, domain, device, source: str, keep_out=()) -> FluidModel:
  """The fluid of a scene from its blocks (WaterSpec, file order, pore water last).

  keep_out: (vertices, triangles) of closed surfaces (dry sponges) that a box block's water does
  not start in. The blocks share one material (`mjcf.extract_instances` checks it).
  """
  first = specs[0].config
  dx = first["spacing"]
  gravity = np.asarray(mjm.opt.gravity, dtype=float)
  gmag = float(np.linalg.norm(gravity))
  up = -gravity / gmag if gmag > 0 else np.array([0.0, 0.0, 1.0])
  raw = []
  for s in specs:
    if s.points is not None:  # water placed by the caller (a wet sponge's pores), world frame
      raw.append(np.asarray(s.points, dtype=float).reshape(-1, 3))
      continue
    raw.append(box_particles(np.asarray(s.config["size"]), dx, s.xmat, s.xpos, up if gmag > 0 else None))
  height = max(float(np.ptp(w @ up)) + dx for w in raw if len(w))
  c = sound_speed(first["sound_speed"], gravity, height)
  rho0 = first["density"]
  stiffness = rho0 * c * c / 7.0
  positions, blocks = [], []
  for s, world in zip(specs, raw):
    if gmag > 0 and s.points is None:
      # start in hydrostatic equilibrium: each particle's depth shrinks by rho0 / rho(depth) of
      # the Tait law, so the column does not first fall and then ring acoustically for seconds
      h_up = world @ up
      top = h_up.max() + 0.5 * dx
      depth = top - h_up
      ratio = (1.0 + rho0 * gmag * depth / stiffness) ** (1.0 / 7.0)
      world = world + np.outer(depth * (1.0 - 1.0 / ratio), up)
    # particles that would start inside a solid are not created (a body placed in the water)
    keep = geometry.points_clearance(colliders, mjd, world, dx, device) > START_CLEARANCE * dx
    if s.points is None and len(world) and keep.mean() < 0.5:
      raise ConfigError(
        source, s.body, "size",
        f"{(~keep).sum()} of the block's {len(world)} particles would start inside geom {_deepest_geom(colliders, mjm, mjd, world[~keep], dx, device)}; "
        "move the block out of it (a body placed in the water may take some of its volume, not most)",
      )
    if s.points is None:
      for verts, tris in keep_out:
        keep &= ~geometry.points_inside(verts, tris, world, device)
    world = world[keep]
    if len(world) == 0:
      raise ConfigError(source, s.body, "size", "every particle of the block starts inside a solid geom or a sponge")
    start = sum(len(p) for p in positions)
    blocks.append(FluidBlock(s.body, start, start + len(world), s.config))
    positions.append(world)
  x0 = np.concatenate(positions)
  h = first["smoothing"] * dx

  p = FluidParams()
  p.n = len(x0)
  p.h = h
  p.gravity = wp.vec3(*gravity)
  lo, hi = np.asarray(domain[:3]), np.asarray(domain[3:])
  p.lo, p.hi = wp.vec3(*lo), wp.vec3(*hi)
  g = make_grid(lo, hi, h)

  t = wall_table(dx, h)
  wt = WallTables()
  wt.d0, wt.step = t.d0, t.step
  for name in ("psi", "dpsi", "visc_n", "visc_t", "hyd_n", "hyd_t"):
    setattr(wt, name, wp.array(getattr(t, name).astype(np.float32), dtype=float, device=device))

  values = {k: np.array([float(first[k])]) for k in MATERIAL_KEYS}
  mat = material_array(values, dx, c, device)
  return FluidModel(blocks, p.n, dx, p, g, wt, mat, values, x0, c)


class FluidState:
  """The water of `nworld` worlds; arrays (nworld * n,) in cell-sorted slot order.

  x, v: positions (m) and velocities (m/s) at the start of a substep; pid: each slot's particle.
  x_ordered, v_ordered: the same in original particle order, between steps (the views' arrays).
  The rest is per-substep scratch: the sorted copies, density rho (kg/m^3), pressure p (Pa), the
  colour-field normal, acc_ext (m/s^2, the couplings' acceleration of the particles, 0 without
  them), v_star (m/s, the velocity after the forces), the XSPH smoothing vsmooth (m/s) and near
  (uint32, the colliders within the kernel's reach, one bit each, from the density pass).
  lanes: threads per particle in the density and force passes (`mjsponge.lanes`; 1 on the CPU).
  """

  def __init__(self, model: FluidModel, nworld: int, device):
    self.nworld = nworld
    N = model.n * nworld
    z3 = lambda: wp.zeros(N, dtype=wp.vec3, device=device)
    zf = lambda: wp.zeros(N, dtype=float, device=device)
    self.x = wp.array(np.tile(model.x0.astype(np.float32), (nworld, 1)), dtype=wp.vec3, device=device)
    self.v = z3()
    self.pid = wp.array(np.tile(np.arange(model.n, dtype=np.int32), nworld), dtype=int, device=device)
    self.x_sorted, self.v_sorted = z3(), z3()
    self.pid_sorted = wp.zeros(N, dtype=int, device=device)
    self.rho, self.p = zf(), zf()
    self.normal = z3()
    # bit c set: collider c is within the kernel's reach of the particle (density pass, poses at
    # the substep's start); the force pass tests only those (colliders 32 and up: always)
    self.near = wp.zeros(N, dtype=wp.uint32, device=device)
    self.acc_ext, self.v_star, self.vsmooth = z3(), z3(), z3()
    self.cells = CellSort(model.grid, nworld, model.n, device)
    self.lanes = lanes_for(wp.get_device(device), N)  # threads per particle in the density and force walks
    self.x0 = wp.array(model.x0.astype(np.float32), dtype=wp.vec3, device=device)  # (n,) reset target
    # x and v in original particle order: what the views show and write; the step reads them at
    # its start and writes them at its end
    self.x_ordered = wp.clone(self.x)
    self.v_ordered = wp.zeros_like(self.v)
