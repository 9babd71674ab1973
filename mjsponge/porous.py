"""Sponge meets water: sponge nodes as SPH control nodes (PHYSICS.md section 5).

Every substep, between the fluid's kernels:
  1. nodes are sorted into the fluid's cell grid (their own cell ranges);
  2. the fluid's density counts each node's solid share (1 - porosity) rho0 V_n W, so saturated
     pores sit near zero pressure (fluid.density_pressure);
  3. `node_pressure`: each node's saturation (fluid density around it over porosity rho0) and
     its control pressure -suction (1 - s);
  4. the fluid's force phase adds the solid-share pressure and the suction over control nodes
     (fluid.fluid_forces); surface nodes pull only water that is already inside the sponge;
  5. `node_lump`: the force of step 4 gathered back, pair by pair, with the opposite sign (so the
     sponge gets exactly the opposite impulse), and the kernel-weighted fluid mass and velocity
     around the node. The Darcy drag is implicit in both: eliminating the fluid's new velocity
     leaves the node an added mass M dt / (tau + dt) moving at the fluid's velocity, which the
     sponge's constraint solve carries (so a stiff or pinned skeleton holds the water back as a
     whole, not node by node);
  6. the sponge substep; then `node_give_back`: the fluid's opposite velocity change from the
     nodes' final velocities, applied per particle in fluid.fluid_integrate.
Node arrays are flat over worlds like the sponge's, (nworld * nnode,); per-node material arrays
are shared by every world, (nnode,).
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .geometry import ColliderPoses, Colliders, add_body_impulse
from .grid import Grid, cell_coords, cell_index, cell_keys, cell_ranges
from .sph import cubic_dw, cubic_w


@wp.struct
class ControlNodes:
  """The sponge nodes as the fluid kernels see them."""

  nnode: int  # nodes per world (0: the scene has no sponge)
  reach: int  # grid cells searched on each side (suction support may exceed the fluid's)
  h_suction: float  # suction kernel support, m
  x: wp.array(dtype=wp.vec3)  # (nworld * nnode,) node positions at the start of the substep
  volume: wp.array(dtype=float)  # (nnode,) the node's share of the lattice volume V_n, m^3
  solid: wp.array(dtype=float)  # (nnode,) 1 - porosity
  surface: wp.array(dtype=int)  # (nnode,) 1 on the sponge's surface layer
  pressure: wp.array(dtype=float)  # (nworld * nnode,) control pressure, Pa (<= 0: suction)
  dv: wp.array(dtype=wp.vec3)  # (nworld * nnode,) drag velocity change of the fluid lumped at the node
  sorted: wp.array(dtype=int)  # node slots ordered by cell (values of the radix sort)
  cell_start: wp.array(dtype=int)  # (nworld * ncell,)
  cell_end: wp.array(dtype=int)


@wp.struct
class PoreModel:
  """Per node (nnode,), shared by all worlds."""

  suction: wp.array(dtype=float)  # capillary pressure p_c, Pa
  porosity: wp.array(dtype=float)
  drag_rate: wp.array(dtype=float)  # nu porosity / permeability, 1/s


@wp.func
def surface_share(chi: float):
  """How much a particle feels the suction of surface nodes: fully once it is inside the sponge
  (the nodes' kernel sum chi near one), not at all outside, so that water inside sees the whole
  suction field while the fluid surface outside does not wrap the sponge."""
  return wp.clamp((chi - 0.3) * 2.5, 0.0, 1.0)


@wp.func
def suction_weight(nodes: ControlNodes, k: int, chi: float):
  if nodes.surface[k] != 0:
    return surface_share(chi)
  return 1.0


@wp.func
def suction_coef(nodes: ControlNodes, k: int, pn: float, chi: float, pbar: float, ksum: float):
  """Pressure of node k in the suction template for a particle with the given chi, pbar, ksum."""
  return suction_weight(nodes, k, chi) * ((pn - pbar) / wp.max(ksum, 0.5) + pbar)


@wp.kernel
def node_pressure(
  # Model:
  nodes: ControlNodes,
  pores: PoreModel,
  grid: Grid,
  mass: float,
  rho0: float,
  h: float,
  # State in:
  x_in: wp.array(dtype=wp.vec3),
  cell_start_in: wp.array(dtype=int),
  cell_end_in: wp.array(dtype=int),
  # State out:
  saturation_out: wp.array(dtype=float),
):
  worldid, k = wp.tid()
  n = worldid * nodes.nnode + k
  xn = nodes.x[n]
  c = cell_coords(grid, xn)
  rho_f = float(0.0)
  for ix in range(wp.max(c[0] - 1, 0), wp.min(c[0] + 2, grid.nx)):
    for iy in range(wp.max(c[1] - 1, 0), wp.min(c[1] + 2, grid.ny)):
      for iz in range(wp.max(c[2] - 1, 0), wp.min(c[2] + 2, grid.nz)):
        cell = cell_index(grid, worldid, ix, iy, iz)
        for j in range(cell_start_in[cell], cell_end_in[cell]):
          d = wp.length(x_in[j] - xn)
          if d < h:
            rho_f += cubic_w(d, h)
  s = wp.clamp(mass * rho_f / (pores.porosity[k] * rho0), 0.0, 1.0)
  saturation_out[n] = s
  nodes.pressure[n] = -pores.suction[k] * (1.0 - s)


@wp.kernel
def node_lump(
  # Model:
  nodes: ControlNodes,
  pores: PoreModel,
  node_mass: wp.array(dtype=float),
  pin_collider: wp.array(dtype=int),
  colliders: Colliders,
  grid: Grid,
  mass: float,
  h: float,
  gravity: wp.vec3,
  dt: float,
  rho0: float,
  # State in:
  poses: ColliderPoses,
  x_in: wp.array(dtype=wp.vec3),
  v_in: wp.array(dtype=wp.vec3),  # fluid velocity after the force phase
  rho_in: wp.array(dtype=float),
  p_in: wp.array(dtype=float),
  chi_in: wp.array(dtype=float),
  pbar_in: wp.array(dtype=float),
  ksum_in: wp.array(dtype=float),
  cell_start_in: wp.array(dtype=int),
  cell_end_in: wp.array(dtype=int),
  # State out:
  v_node: wp.array(dtype=wp.vec3),
  inv_mass_out: wp.array(dtype=float),
  lump_v_out: wp.array(dtype=wp.vec3),
  drag_mass_out: wp.array(dtype=float),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  """Gathers the fluid's force on each node and the fluid lumped at it, and hands the node its
  share of the implicit drag: a node dragging fluid of mass M with relaxation time tau moves in
  this substep as if it carried the added mass M dt / (tau + dt) at the fluid's velocity."""
  worldid, k = wp.tid()
  n = worldid * nodes.nnode + k
  xn = nodes.x[n]
  vol = nodes.volume[k]
  c = cell_coords(grid, xn)
  hs = nodes.h_suction
  pn = nodes.pressure[n]
  lump_m = float(0.0)
  lump_p = wp.vec3(0.0)
  f = wp.vec3(0.0)  # the force the fluid puts on the node: minus fluid.fluid_forces' node terms
  r_ = nodes.reach
  for ix in range(wp.max(c[0] - r_, 0), wp.min(c[0] + r_ + 1, grid.nx)):
    for iy in range(wp.max(c[1] - r_, 0), wp.min(c[1] + r_ + 1, grid.ny)):
      for iz in range(wp.max(c[2] - r_, 0), wp.min(c[2] + r_ + 1, grid.nz)):
        cell = cell_index(grid, worldid, ix, iy, iz)
        for j in range(cell_start_in[cell], cell_end_in[cell]):
          r = x_in[j] - xn
          d = wp.length(r)
          if d < 1.0e-9:
            continue
          if d < h:
            # the particle's share at this node: shares are normalised by the nodes' kernel sum,
            # so a particle inside the sponge is dragged once over, even near its faces where
            # the kernel is cut; outside (sum below one half) the drag fades out
            wgt = vol * cubic_w(d, h) / wp.max(chi_in[j], 0.5)
            lump_m += wgt
            lump_p += v_in[j] * wgt
            f += r * (cubic_dw(d, h) / d * nodes.solid[k] * rho0 * vol * p_in[j] / (rho_in[j] * rho_in[j]))
          if d < hs:
            cp = suction_coef(nodes, k, pn, chi_in[j], pbar_in[j], ksum_in[j])
            f += r * (cubic_dw(d, hs) / d * vol * cp / rho0)
  lump_m *= mass
  lump_p *= mass
  f *= mass
  vf = wp.vec3(0.0)
  if lump_m > 0.0:
    vf = lump_p / lump_m
  rate = dt * pores.drag_rate[k]
  md = lump_m * rate / (1.0 + rate)
  lump_v_out[n] = vf
  drag_mass_out[n] = md
  cid = pin_collider[k]
  if cid >= 0:
    add_body_impulse(colliders, poses, worldid, cid, xn, f * dt, body_impulse)
    inv_mass_out[n] = 0.0
  else:
    m = node_mass[k]
    # sponge.predict adds gravity for the node's own mass only
    v_node[n] = (v_node[n] * m + f * dt + (vf - gravity * dt) * md) / (m + md)
    inv_mass_out[n] = 1.0 / (m + md)


@wp.kernel
def node_give_back(
  # Model:
  nodes: ControlNodes,
  pin_collider: wp.array(dtype=int),
  colliders: Colliders,
  dt: float,
  # State in:
  poses: ColliderPoses,
  x_prev: wp.array(dtype=wp.vec3),
  x: wp.array(dtype=wp.vec3),
  lump_v_in: wp.array(dtype=wp.vec3),
  drag_mass_in: wp.array(dtype=float),
  lump_m_ratio: wp.array(dtype=float),
  # State out:
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  """The fluid's side of the implicit drag, from the node's velocity after the sponge's solve."""
  worldid, k = wp.tid()
  n = worldid * nodes.nnode + k
  vs = (x[n] - x_prev[n]) / dt  # before the sponge's damping, which is internal to the sponge
  md = drag_mass_in[n]
  dvf = (vs - lump_v_in[n]) * lump_m_ratio[k]
  if md <= 0.0:
    dvf = wp.vec3(0.0)
  nodes.dv[n] = dvf
  cid = pin_collider[k]
  if cid >= 0 and md > 0.0:
    add_body_impulse(colliders, poses, worldid, cid, nodes.x[n], (lump_v_in[n] - vs) * md, body_impulse)


@wp.kernel
def _inside_count(
  meshes: wp.array(dtype=wp.uint64),  # (nworld * nsponge,)
  nsponge: int,
  n: int,
  x_in: wp.array(dtype=wp.vec3),
  count_out: wp.array(dtype=int),  # (nworld * nsponge,)
):
  worldid, k = wp.tid()
  x = x_in[worldid * n + k]
  for s in range(nsponge):
    q = wp.mesh_query_point_sign_winding_number(meshes[worldid * nsponge + s], x, 1.0e6)
    if q.result and q.sign < 0.0:
      wp.atomic_add(count_out, worldid * nsponge + s, 1)


@wp.kernel
def _inside_flags(mesh: wp.uint64, x_in: wp.array(dtype=wp.vec3), inside_out: wp.array(dtype=int)):
  i = wp.tid()
  q = wp.mesh_query_point_sign_winding_number(mesh, x_in[i], 1.0e6)
  inside_out[i] = 0
  if q.result and q.sign < 0.0:
    inside_out[i] = 1


def points_inside(verts: np.ndarray, tris: np.ndarray, points: np.ndarray, device) -> np.ndarray:
  """Boolean (npoint,): inside the closed, outward-wound triangle surface (verts, tris)."""
  if len(points) == 0:
    return np.zeros(0, dtype=bool)
  mesh = wp.Mesh(
    points=wp.array(verts.astype(np.float32), dtype=wp.vec3, device=device),
    indices=wp.array(tris.astype(np.int32).ravel(), dtype=int, device=device),
  )
  out = wp.zeros(len(points), dtype=int, device=device)
  x = wp.array(points.astype(np.float32), dtype=wp.vec3, device=device)
  wp.launch(_inside_flags, dim=len(points), inputs=[mesh.id, x], outputs=[out], device=device)
  return out.numpy().astype(bool)


def pore_water(surface_verts: np.ndarray, tris: np.ndarray, porosity: float, saturation: float, spacing: float, device):
  """Particles (m, world frame) that fill a sponge's pores to `saturation` at rest.

  Water in pores has the density porosity * saturation * rho0, so the particles of mass
  rho0 spacing^3 sit on a cubic grid of pitch spacing / (porosity saturation)^(1/3).
  """
  pitch = spacing / (porosity * saturation) ** (1.0 / 3.0)
  lo, hi = surface_verts.min(0), surface_verts.max(0)
  counts = np.maximum(np.round((hi - lo) / pitch).astype(int), 1)
  step = (hi - lo) / counts  # cell centres of a grid that fills the bounding box exactly
  axes = [lo[a] + step[a] * (np.arange(counts[a]) + 0.5) for a in range(3)]
  grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
  return grid[points_inside(surface_verts, tris, grid, device)]


class PoreCoupling:
  """Owns the control-node arrays and launches the node passes inside a fluid substep."""

  def __init__(self, sponge, fluid_model, device):
    self.sponge, self.device = sponge, device
    nw, nn = sponge.nworld, sponge.nnode
    fp, grid = fluid_model.params, fluid_model.grid
    self.mass, self.rho0, self.h = float(fp.mass), float(fp.rho0), float(fp.h)
    self.grid = grid
    vol = np.zeros(nn)
    suction, porosity, rate = np.zeros(nn), np.zeros(nn), np.zeros(nn)
    surface = np.zeros(nn, dtype=np.int32)
    h_s = 0.0
    for b in sponge.blocks:
      cfg, lat = b.config, b.lattice
      sl = slice(b.start, b.stop)
      v = np.zeros(lat.nnode)
      np.add.at(v, lat.tets.ravel(), lat.spacing**3 / 48.0)  # a quarter of each tet's l^3 / 12
      # pinned nodes lie inside their body's geom, which the fluid already sees as a wall
      v[sponge.nodes.pin_collider.numpy()[sl] >= 0] = 0.0
      vol[sl] = v
      suction[sl] = cfg["suction"]
      surface[b.start + lat.surface_nodes] = 1
      porosity[sl] = cfg["porosity"]
      rate[sl] = fp.nu * cfg["porosity"] / cfg["permeability"]
      h_s = max(h_s, cfg["suction_radius"] or self.h)
    cn = ControlNodes()
    cn.nnode = nn
    cn.h_suction = h_s
    cn.reach = int(math.ceil(h_s / self.h - 1e-6))
    cn.x = wp.zeros_like(sponge.x)  # node positions at the start of the substep
    cn.volume = wp.array(vol.astype(np.float32), dtype=float, device=device)
    cn.surface = wp.array(surface, dtype=int, device=device)
    cn.solid = wp.array((1.0 - porosity).astype(np.float32), dtype=float, device=device)
    cn.pressure = wp.zeros(nw * nn, dtype=float, device=device)
    cn.dv = wp.zeros(nw * nn, dtype=wp.vec3, device=device)
    self.keys = wp.zeros(2 * nw * nn, dtype=int, device=device)
    self.values = wp.zeros(2 * nw * nn, dtype=int, device=device)
    cn.sorted = self.values
    cn.cell_start = wp.zeros(nw * grid.ncell, dtype=int, device=device)
    cn.cell_end = wp.zeros(nw * grid.ncell, dtype=int, device=device)
    self.nodes = cn
    pm = PoreModel()
    pm.suction = wp.array(suction.astype(np.float32), dtype=float, device=device)
    pm.porosity = wp.array(porosity.astype(np.float32), dtype=float, device=device)
    pm.drag_rate = wp.array(rate.astype(np.float32), dtype=float, device=device)
    self.pores = pm
    self._rate_np = rate
    self.ratio = wp.zeros(nn, dtype=float, device=device)  # (dt/tau) / (1 + dt/tau) per node
    self.lump_v = wp.zeros(nw * nn, dtype=wp.vec3, device=device)
    self.drag_mass = wp.zeros(nw * nn, dtype=float, device=device)

  def sort_nodes(self):
    s, cn = self.sponge, self.nodes
    total = s.nworld * s.nnode
    wp.launch(cell_keys, dim=(s.nworld, s.nnode), inputs=[self.grid, s.nnode, cn.x], outputs=[self.keys, self.values], device=self.device)
    wp.utils.radix_sort_pairs(self.keys, self.values, total)
    cn.cell_start.zero_()
    cn.cell_end.zero_()
    wp.launch(cell_ranges, dim=total, inputs=[total, self.keys], outputs=[cn.cell_start, cn.cell_end], device=self.device)

  def pressure_pass(self, state):
    s, g = self.sponge, self.grid
    wp.launch(
      node_pressure, dim=(s.nworld, s.nnode),
      inputs=[self.nodes, self.pores, g, self.mass, self.rho0, self.h,
              state.x_sorted, state.cell_start, state.cell_end],
      outputs=[s.saturation], device=self.device,
    )

  def set_substep(self, dt: float):
    """Fixes the substep (the drag's per-node ratios depend on it); call before stepping."""
    rate = self._rate_np * dt
    self.ratio.assign((rate / (1.0 + rate)).astype(np.float32))

  def begin(self):
    wp.copy(self.nodes.x, self.sponge.x)

  def lump_pass(self, state, poses, dt: float, body_impulse):
    s, g = self.sponge, self.grid
    wp.launch(
      node_lump, dim=(s.nworld, s.nnode),
      inputs=[self.nodes, self.pores, s.nodes.mass, s.nodes.pin_collider, s.colliders.colliders,
              g, self.mass, self.h, s.gravity, dt, self.rho0,
              poses, state.x_sorted, state.v_star, state.rho, state.p, state.chi, state.pbar, state.ksum,
              state.cell_start, state.cell_end],
      outputs=[s.v, s.inv_mass, self.lump_v, self.drag_mass, body_impulse], device=self.device,
    )

  def give_back_pass(self, poses, dt: float, body_impulse):
    s = self.sponge
    wp.launch(
      node_give_back, dim=(s.nworld, s.nnode),
      inputs=[self.nodes, s.nodes.pin_collider, s.colliders.colliders, dt, poses, s.x_prev, s.x,
              self.lump_v, self.drag_mass, self.ratio],
      outputs=[body_impulse], device=self.device,
    )


class AbsorbedMass:
  """Counts, per world and sponge, the fluid particles inside the sponge's deformed surface."""

  def __init__(self, sponge, fluid_solver, device):
    self.sponge, self.fluid, self.device = sponge, fluid_solver, device
    nn = sponge.nnode
    self.meshes = []
    for w in range(sponge.nworld):
      pts = sponge.x[w * nn : (w + 1) * nn]  # a live view: refit picks up the current positions
      for b in sponge.blocks:
        tris = (b.lattice.surface + b.start).astype(np.int32).ravel()
        self.meshes.append(wp.Mesh(points=pts, indices=wp.array(tris, dtype=int, device=device)))
    self.ids = wp.array(np.array([m.id for m in self.meshes], dtype=np.uint64), dtype=wp.uint64, device=device)
    self.count = wp.zeros(len(self.meshes), dtype=int, device=device)

  def __call__(self) -> np.ndarray:
    """(nworld, nsponge) kg."""
    for m in self.meshes:
      m.refit()
    fm = self.fluid.model
    self.count.zero_()
    ns = len(self.sponge.blocks)
    wp.launch(_inside_count, dim=(fm.nworld, fm.n), inputs=[self.ids, ns, fm.n, self.fluid.state.x], outputs=[self.count], device=self.device)
    return self.count.numpy().reshape(fm.nworld, ns) * float(fm.params.mass)
