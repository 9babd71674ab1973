"""The sponges' Model (lattice, pins, materials) and State (node positions, velocities, ...).

Node arrays of the State are flat over worlds, shape (nworld * nnode,), world w owning
[w nnode, (w + 1) nnode). Tet arrays are shared by every world, sorted by colour, so that a colour
pass is one launch over (nworld, tets of that colour) and touches each node at most once.

Material arrays carry a leading world axis of 1 (all worlds alike) or nworld (after
`Simulation.set_param`), read as `a[worldid % a.shape[0], i]`. They are derived from the MJCF
values kept in `SpongeModel.values` by `material_arrays`, at load and after every change.
Equations: docs/physics.md, "Sponge".
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import warp as wp

from .. import geometry
from ..loading.config import MAX_PER_WORLD, ConfigError
from . import lattice, selfcontact, shapes

NCON = 7  # constraints per tet: 3 stretch, 3 shear, 1 volume

# sponge keys that `Simulation.set_param` may change per world (the others change counts or
# topology); `porosity`, `permeability` and `suction` are read by the pore coupling
MATERIAL_KEYS = ("young", "poisson", "density", "porosity", "permeability", "suction", "friction", "damping")


@wp.struct
class TetModel:
  """The lattice's tets, sorted by colour; arrays (ntet,) unless noted."""

  nodes: wp.array(dtype=wp.vec4i)
  qinv: wp.array(dtype=wp.mat33)  # inverse rest edge matrix [p1 - p0 | p2 - p0 | p3 - p0]^-1, 1/m
  volume: wp.array(dtype=float)  # rest volume V0, m^3
  k_stretch: wp.array2d(dtype=float)  # (1 or nworld, ntet) normalised stiffnesses, Pa
  k_shear: wp.array2d(dtype=float)
  k_volume: wp.array2d(dtype=float)


@wp.struct
class NodeModel:
  """Per node; arrays (nnode,) unless noted."""

  mass: wp.array2d(dtype=float)  # (1 or nworld, nnode), kg
  sponge: wp.array(dtype=int)  # which sponge the node belongs to
  pin_collider: wp.array(dtype=int)  # collider index the node is pinned to, or -1
  pin_local: wp.array(dtype=wp.vec3)  # node position in that geom's frame
  friction: wp.array2d(dtype=float)  # (1 or nworld, nnode) sponge friction coefficient
  no_contact: wp.array2d(dtype=int)  # (nsponge, ncollider): 1 where the geom's body holds the sponge


@dataclasses.dataclass
class SpongeBlock:
  """One sponge: nodes [start, stop) of each world."""

  name: str
  start: int
  stop: int
  lattice: lattice.Lattice
  config: dict


@dataclasses.dataclass
class SpongeModel:
  """Every sponge of a scene.

  blocks: the sponges in file order; nnode, ntet: nodes and tets per world.
  tets, nodes: the kernels' structs; color_start: (NCOLOR + 1,) tet offsets of the colours.
  rest: (nnode, 3) node positions at load (world frame), m, on the host; rest_d: the same on the device.
  values: [{key: (1,) or (nworld,) float64}] per block, the MJCF values of MATERIAL_KEYS.
  damping, sponge_mass: (1 or nworld, nsponge) 1/s and kg; sponge_first: (nsponge,) first node.
  iterations: XPBD iterations per solve; margin: contact margin, m; gravity: m/s^2.
  """

  blocks: list
  nnode: int
  ntet: int
  tets: TetModel
  nodes: NodeModel
  color_start: np.ndarray
  rest: np.ndarray
  rest_d: wp.array
  values: list
  damping: wp.array
  sponge_mass: wp.array
  sponge_first: wp.array
  iterations: int
  margin: float
  gravity: wp.vec3
  tet_block: np.ndarray  # (ntet,) block of each (colour-sorted) tet
  pinned: np.ndarray  # (nnode,) bool
  block_mass: np.ndarray = None  # (1 or nworld, nsponge) dry masses, kg (float64)
  color_start_d: wp.array = None  # color_start on the device
  fused_solve: bool = None  # None: `sponge.solver.use_fused` decides (device, graph capture, size)
  shared_solve: bool = False  # the fused solve with a world's nodes in shared memory (`sponge.solver.use_shared`)
  # gather each solve's contact candidates once (False: every iteration searches the BVH and
  # tests every geom, with the same results while no node moves more than REACH within a solve;
  # the benchmarks' baseline)
  candidates: bool = True
  # on CUDA the solve compiled with fast math (approximate division, square root and logarithm): the
  # whole fused launch (`sponge.solver.solve_fused_fast`), the tet passes of colour launches
  # (`solve_color_fast`); the shared-memory solve stays exact. False: IEEE arithmetic, as on the CPU.
  # Like `fused_solve` and `candidates`, read when the step is captured: set it before the first step.
  fast_math: bool = True
  # the fused solve's threads per world and register cap on CUDA (`sponge.solver.fused_shape`);
  # None: the measured rule. Read when the step is captured, like `fused_solve`.
  fused_block: int | None = None
  fused_regs: int | None = None

  @property
  def spacing_max(self) -> float:
    """The coarsest lattice spacing of the scene's sponges, m."""
    return max(b.lattice.spacing for b in self.blocks)

  @property
  def damped(self) -> bool:
    return any(np.any(v["damping"] > 0.0) for v in self.values)

  def dt_max(self, carried=None, only: str = None) -> float:
    """Substep bound of the sponge's solve, s: a stress wave crosses one spacing in at least
    `SWEEPS_PER_WAVE` sweeps.

    carried(block, values) -> kg/m^3: the water a block's nodes carry through the solve as added mass
    (wet scenes, `couplings.pores.node_lump`), which slows the wave; without it the dry density.
    only: the bound of that block alone (its body's name); all blocks' by default.

    XPBD's Gauss-Seidel sweeps converge per substep only where the constraints are soft next to the
    nodes' inertia, (l / (c dt))^2 >~ 1; measured (docs/physics.md, "The sponge's substep"), the effective
    stiffness depends on the sweeps per wave crossing, not on the iterations alone: 4 iterations
    at 13 substeps are as stiff as 8 at 7. Fewer iterations therefore run more substeps."""
    bound = math.inf
    for b, v in zip(self.blocks, self.values):
      if only is not None and b.name != only:
        continue
      rho = float(np.min(v["density"])) + (carried(b, v) if carried is not None else 0.0)
      bound = min(bound, b.lattice.spacing / math.sqrt(float(np.max(v["young"])) / rho))
    return bound * min(1.0, self.iterations / SWEEPS_PER_WAVE)


# sweeps of the colours per stress-wave crossing of a spacing that keep the effective Young's
# modulus within a few percent of the converged one (measured: 4.4 sweeps 17% low, 8-9 within 5%)
SWEEPS_PER_WAVE = 8


def lame(young: float, poisson: float):
  mu = young / (2.0 * (1.0 + poisson))
  lam = young * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson))
  return mu, lam


def _nworld_of(values: list) -> int:
  return max(len(a) for v in values for a in v.values())


def node_mass(model: SpongeModel, w: int) -> np.ndarray:
  """(nnode,) node masses (kg) of world w: a quarter of each tet's density V0."""
  nm = np.zeros(model.nnode)
  for bi, b in enumerate(model.blocks):
    rho = model.values[bi]["density"]
    rho = float(rho[w % len(rho)])
    nm[b.start : b.stop] = rho * b.lattice.node_volumes()
  return nm


def per_node(model: SpongeModel, key: str, w: int) -> np.ndarray:
  """(nnode,) the block value of `key` in world w at each node."""
  out = np.zeros(model.nnode)
  for bi, b in enumerate(model.blocks):
    a = model.values[bi][key]
    out[b.start : b.stop] = a[w % len(a)]
  return out


def material_arrays(model: SpongeModel, device):
  """Writes the per-world material arrays of `model` from `model.values`."""
  nw = _nworld_of(model.values)
  kst, ksh, kvo, mass, fric, damp, smass = [], [], [], [], [], [], []
  for w in range(nw):
    mu_l = [lame(float(v["young"][w % len(v["young"])]), float(v["poisson"][w % len(v["poisson"])])) for v in model.values]
    mu = np.array([m for m, _ in mu_l])[model.tet_block]
    la = np.array([l for _, l in mu_l])[model.tet_block]
    kst.append(2 * mu), ksh.append(mu), kvo.append(la)
    nm = node_mass(model, w)
    mass.append(nm)
    fric.append(per_node(model, "friction", w))
    damp.append([float(v["damping"][w % len(v["damping"])]) for v in model.values])
    smass.append([nm[b.start : b.stop].sum() for b in model.blocks])
  f32 = lambda a: np.asarray(a, dtype=np.float32)
  model.tets.k_stretch = wp.array(f32(kst), dtype=float, device=device)
  model.tets.k_shear = wp.array(f32(ksh), dtype=float, device=device)
  model.tets.k_volume = wp.array(f32(kvo), dtype=float, device=device)
  model.nodes.mass = wp.array(f32(mass), dtype=float, device=device)
  model.nodes.friction = wp.array(f32(fric), dtype=float, device=device)
  model.damping = wp.array(f32(damp), dtype=float, device=device)
  model.sponge_mass = wp.array(f32(smass), dtype=float, device=device)
  model.block_mass = np.asarray(smass)


def _shape(mjm, name: str, source: str, body: str, device) -> shapes.Shape:
  """The sponge shape of a geom or mesh asset name, in the shape's frame."""
  gid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, name)
  mid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_MESH, name)
  if gid < 0 and mid < 0:
    raise ConfigError(source, body, "shape", f"no geom or mesh asset named '{name}'")
  if gid >= 0 and mjm.geom_type[gid] != geometry.GEOM_MESH:
    t, size = int(mjm.geom_type[gid]), mjm.geom_size[gid].copy()
    if t == geometry.GEOM_SPHERE:
      return shapes.sphere(size[0])
    if t == geometry.GEOM_BOX:
      return shapes.box(size)
    if t == geometry.GEOM_ELLIPSOID:
      return shapes.ellipsoid(size)
    if t == geometry.GEOM_CYLINDER:
      return shapes.cylinder(size[0], size[1])
    if t == geometry.GEOM_CAPSULE:
      return shapes.capsule(size[0], size[1])
    raise ConfigError(source, body, "shape", f"geom '{name}' of type {mujoco.mjtGeom(t).name} cannot shape a sponge")
  if mid < 0:
    mid = int(mjm.geom_dataid[gid])
  va, vn = mjm.mesh_vertadr[mid], mjm.mesh_vertnum[mid]
  fa, fn = mjm.mesh_faceadr[mid], mjm.mesh_facenum[mid]
  # MuJoCo stores mesh vertices in the mesh's inertial frame; the sponge takes the asset's own
  rot = np.zeros(9)
  mujoco.mju_quat2Mat(rot, mjm.mesh_quat[mid])
  verts = np.asarray(mjm.mesh_vert[va : va + vn]) @ rot.reshape(3, 3).T + mjm.mesh_pos[mid]
  faces = np.asarray(mjm.mesh_face[fa : fa + fn], dtype=np.int32).reshape(-1, 3)
  return shapes.mesh(verts, faces, device)


def _pins(spec, world, colliders, mjm, mjd, source, device):
  """(collider of each node or -1, node positions in that geom's frame, colliders of the pin bodies)."""
  l = spec.config["spacing"]
  pc = np.full(len(world), -1, dtype=np.int32)
  pl = np.zeros((len(world), 3))
  held = []
  for pname in spec.config["pin"].split():
    pb = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, pname)
    if pb < 0:
      raise ConfigError(source, spec.body, "pin", f"no body named '{pname}'")
    cids = [c for c, g in enumerate(colliders.geom_ids) if mjm.geom_bodyid[g] == pb]
    held += cids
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
      raise ConfigError(source, spec.body, "pin", f"no sponge node lies inside a geom of body '{pname}'")
  return pc, pl, held


def _check_free_nodes_outside_solids(spec, free, colliders, held, mjm, mjd, source, device):
  """A free node that starts deeper than a tenth of a spacing inside a geom it is not pinned to
  would be thrown out of it at the first substep and blow the sponge apart."""
  l = spec.config["spacing"]
  for c in range(colliders.ncollider):
    if c in held or len(free) == 0:
      continue
    one = geometry.ColliderSet(1, geometry.build_colliders_subset(colliders, [c], device), [], colliders.geom_ids[[c]])
    d = geometry.points_clearance(one, mjd, free, l, device)
    inside = int((d < -0.1 * l).sum())
    if inside:
      g = int(colliders.geom_ids[c])
      name = mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_GEOM, g) or f"#{g}"
      raise ConfigError(
        source, spec.body, "size",
        f"{inside} of the sponge's free nodes start inside geom '{name}' (up to {-d.min() * 1e3:.1f} mm deep); "
        "move the sponge out of it, or pin the sponge to that geom's body",
      )


def build_model(specs: list, mjm, mjd, colliders: geometry.ColliderSet, device, source: str) -> SpongeModel:
  """The sponges of a scene from their SpongeSpecs (file order)."""
  rests, tets_all, col_all, block_of_tet, nodes_sponge, pin_c, pin_l = [], [], [], [], [], [], []
  no_contact = np.zeros((len(specs), max(colliders.nposed, 1)), dtype=np.int32)
  blocks, values, iterations, spacing_min = [], [], 1, math.inf
  for si, s in enumerate(specs):
    cfg = s.config
    l = cfg["spacing"]
    if cfg["shape"]:
      shape = _shape(mjm, cfg["shape"], source, s.body, device)
    else:
      if cfg["size"] is None:
        raise ConfigError(source, s.body, "size", "is required unless 'shape' names a geom or mesh")
      shape = shapes.box(cfg["size"])
    cells = np.maximum(np.ceil(2 * shape.half / l - 1e-9), 1)
    estimate = int(np.prod(cells + 1) + np.prod(cells))  # the box's nodes, before the shape trims them
    if estimate > MAX_PER_WORLD:
      raise ConfigError(
        source, s.body, "spacing",
        f"the sponge needs about {estimate} lattice nodes per world, more than the cap of {MAX_PER_WORLD}; raise the spacing",
      )
    try:
      lat = lattice.build(shape, l)
    except ValueError as e:
      raise ConfigError(source, s.body, "spacing", str(e)) from None
    if cfg["sponge_contact"] != "off":  # without spheres it meets no sponge: nothing to pass through
      selfcontact.warn_uncovered(lat, source, s.body)
    world = lat.rest @ s.xmat.T + s.xpos
    start = sum(len(r) for r in rests)
    pc, pl, held = _pins(s, world, colliders, mjm, mjd, source, device)
    no_contact[si, held] = 1
    _check_free_nodes_outside_solids(s, world[pc < 0], colliders, held, mjm, mjd, source, device)
    rests.append(world)
    tets_all.append(lat.tets + start)
    col_all.append(lat.color)
    block_of_tet.append(np.full(lat.ntet, si))
    nodes_sponge.append(np.full(lat.nnode, si))
    pin_c.append(pc), pin_l.append(pl)
    values.append({k: np.array([float(cfg[k])]) for k in MATERIAL_KEYS})
    iterations = max(iterations, cfg["iterations"])
    spacing_min = min(spacing_min, l)
    blocks.append(SpongeBlock(s.body, start, start + lat.nnode, lat, cfg))
  rest = np.concatenate(rests)
  tets = np.concatenate(tets_all)
  color = np.concatenate(col_all)
  order = np.argsort(color, kind="stable")
  tets, color = tets[order], color[order]
  tm = TetModel()
  qinv = np.concatenate([b.lattice.qinv for b in blocks])[order]
  tm.nodes = wp.array(tets.astype(np.int32), dtype=wp.vec4i, device=device)
  tm.qinv = wp.array(qinv.astype(np.float32), dtype=wp.mat33, device=device)
  vol = np.concatenate([b.lattice.volumes for b in blocks])[order]
  tm.volume = wp.array(vol.astype(np.float32), dtype=float, device=device)
  pc = np.concatenate(pin_c)
  nm = NodeModel()
  nm.sponge = wp.array(np.concatenate(nodes_sponge).astype(np.int32), dtype=int, device=device)
  nm.pin_collider = wp.array(pc, dtype=int, device=device)
  nm.pin_local = wp.array(np.concatenate(pin_l).astype(np.float32), dtype=wp.vec3, device=device)
  nm.no_contact = wp.array(no_contact, dtype=int, device=device)
  model = SpongeModel(
    blocks=blocks, nnode=len(rest), ntet=len(tets), tets=tm, nodes=nm,
    color_start=np.searchsorted(color, np.arange(lattice.NCOLOR + 1)), rest=rest,
    rest_d=wp.array(rest.astype(np.float32), dtype=wp.vec3, device=device), values=values,
    damping=None, sponge_mass=None,
    sponge_first=wp.array(np.array([b.start for b in blocks], dtype=np.int32), dtype=int, device=device),
    iterations=iterations, margin=spacing_min, gravity=wp.vec3(*mjm.opt.gravity),
    tet_block=np.concatenate(block_of_tet)[order], pinned=pc >= 0,
  )
  model.color_start_d = wp.array(model.color_start.astype(np.int32), dtype=int, device=device)
  material_arrays(model, device)
  return model


@wp.struct
class RigidMoments:
  """Per (nworld, nsponge) sums over a sponge's nodes, positions r taken from its first node (which
  keeps float32 sums of large lattices far from the world origin accurate). The sum of m is the
  sponge's constant mass, `SpongeModel.sponge_mass`."""

  first: wp.array2d(dtype=wp.vec3)  # sum m r
  linear: wp.array2d(dtype=wp.vec3)  # sum m v
  angular: wp.array2d(dtype=wp.vec3)  # sum m r x v
  second: wp.array2d(dtype=wp.mat33)  # sum m r r^T


# geoms kept per node and solve; a node near more (a finger between pads) tests every geom
MAX_NEAR = 8


@wp.struct
class NearGeoms:
  """One solve's geoms near each node of every world (`gather_near`)."""

  geom: wp.array2d(dtype=int)  # (nworld * nnode, MAX_NEAR) collider ids, ascending
  count: wp.array(dtype=int)  # (nworld * nnode,) geoms; -1: more than MAX_NEAR, test every geom



class SpongeState:
  """The sponges of `nworld` worlds; node arrays (nworld * nnode,).

  x, v: node positions (m) and velocities (m/s); x_prev: positions at the start of the substep;
  saturation: pore saturation in [0, 1] (written by the pore coupling; 0 without water);
  inv_mass: this substep's inverse mass, 1/kg (0 where pinned; the pore coupling adds the water a
  node drags along); lam: (nworld, ntet * NCON) XPBD multipliers; moments: the damping's sums.
  dx: the displacement from x_prev that a substep's predict and solve move, m; x_lo: the part of
  the last substep's that float32 x could not hold (the position is x + x_lo, |x_lo| <= half the
  last place of x), m.
  surfaces: the surface spheres' BVH and pushes (`selfcontact.SelfContact`).
  near: the geoms near each node in the current solve (`NearGeoms`, `solver.gather_near`).
  """

  def __init__(self, model: SpongeModel, nworld: int, device):
    self.nworld = nworld
    nn = model.nnode
    x0 = np.tile(model.rest.astype(np.float32), (nworld, 1))
    self.x = wp.array(x0, dtype=wp.vec3, device=device)
    self.v = wp.zeros(nworld * nn, dtype=wp.vec3, device=device)
    self.x_prev = wp.zeros_like(self.x)
    self.dx = wp.zeros_like(self.x)
    self.x_lo = wp.zeros_like(self.x)
    self.saturation = wp.zeros(nworld * nn, dtype=float, device=device)
    self.inv_mass = wp.zeros(nworld * nn, dtype=float, device=device)
    set_inv_mass(model, self)
    self.lam = wp.zeros((nworld, model.ntet * NCON), dtype=float, device=device)
    ns = len(model.blocks)
    mo = RigidMoments()
    mo.first = wp.zeros((nworld, ns), dtype=wp.vec3, device=device)
    mo.linear = wp.zeros((nworld, ns), dtype=wp.vec3, device=device)
    mo.angular = wp.zeros((nworld, ns), dtype=wp.vec3, device=device)
    mo.second = wp.zeros((nworld, ns), dtype=wp.mat33, device=device)
    self.moments = mo
    self.surfaces = selfcontact.SelfContact(model, self, device)
    self.near = NearGeoms()
    self.near.geom = wp.zeros((nworld * nn, MAX_NEAR), dtype=int, device=device)
    self.near.count = wp.zeros(nworld * nn, dtype=int, device=device)


def set_inv_mass(model: SpongeModel, state: SpongeState):
  """The dry inverse masses of every world (0 where pinned), from the node masses."""
  mass = np.stack([node_mass(model, w) for w in range(state.nworld)])
  inv = np.where(model.pinned[None], 0.0, 1.0 / mass)
  state.inv_mass.assign(inv.astype(np.float32).reshape(-1))
