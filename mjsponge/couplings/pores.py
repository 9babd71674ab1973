"""Sponge meets water: the sponges' nodes as SPH control nodes.

This coupling sits above both solvers: it takes the water's and the sponges' Model and State
explicitly and adds its terms between their phases. Each substep (`mjsponge.stepper`):
  begin       the nodes' positions at the start of the substep, sorted into the water's grid;
  densities   each particle counts the nodes' solid share (1 - porosity) rho0 V_n W, so that
              saturated pores sit near zero pressure (`pore_density`); each node's saturation
              (over the share of its kernel the sponge fills at rest) and control pressure
              -suction (1 - s), rising past full pores as suction (s_in - 1) (`node_pressure`);
  forces      every water-node pair's force (the pressure on the node's solid share and the
              suction of its control pressure), computed once: added to the particle and, with
              the opposite sign, to the node (`pore_forces`), so both sides get exactly opposite
              impulses by construction;
  lump        the water around each node, kernel-weighted, and the node's share of the implicit
              Darcy drag: eliminating the water's new velocity leaves the node an added mass
              M h / (tau + h) moving at the water's velocity, which the sponge's constraint
              solve carries (`node_lump`; h the sponges' solve, the substep or a part of it);
  drag        between the sponges' solves of one substep: the water lumped at each node takes
              its side of the last solve's drag and a solve's share of its own acceleration,
              and the node takes its added mass again (`node_drag`), so momentum is exchanged
              solve by solve and both sides accelerate together (a full sponge falls freely);
  give_back   after the sponge's last solve, the water's side of its drag (`node_drag`), then
              every particle's share of the water's velocity change (`pore_give_back`).
Node arrays are flat over worlds like the sponge's, (nworld * nnode,); material arrays have a
leading world axis of 1 or nworld. Equations: docs/physics.md, "Sponge and water".
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import warp as wp

from .. import fastmath
from ..geometry import ColliderPoses, Colliders, ColliderSet, add_body_impulse, enclosed_volume, points_inside
from ..grid import CellSort, Grid, neighbour_run, neighbourhood
from ..lanes import lane_sum, lane_sum3, lanes_for
from ..loading.config import ConfigError
from ..sponge.model import NodeModel, SpongeModel, SpongeState
from ..types import WaterSpec
from ..water import model as water_model
from ..water.model import FluidMaterial, FluidModel, FluidParams, FluidState
from ..water.solver import tait_pressure
from ..water.sph import cubic_dw, cubic_w

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})


@wp.struct
class ControlNodes:
  """The sponges' nodes as the particle-side pore kernels see them."""

  nnode: int  # nodes per world
  reach: int  # grid cells searched on each side (suction support may exceed the fluid's)
  h_suction: float  # suction kernel support, m
  x: wp.array(dtype=wp.vec3)  # (nworld * nnode,) node positions at the start of the substep
  volume: wp.array(dtype=float)  # (nnode,) the node's share of the lattice volume V_n, m^3 (0 if pinned)
  coverage: wp.array(dtype=float)  # (nnode,) at rest, sum_k V_k W(X_n - X_k, h) over its sponge's nodes
  solid: wp.array2d(dtype=float)  # (1 or nworld, nnode) 1 - porosity
  surface: wp.array(dtype=int)  # (nnode,) 1 on the sponge's surface layer
  pressure: wp.array(dtype=float)  # (nworld * nnode,) control pressure, Pa (<= 0: suction)
  inside: wp.array(dtype=float)  # (nworld * nnode,) saturation of the water inside the sponge only, in [0, 1]
  force: wp.array(dtype=wp.vec3)  # (nworld * nnode,) the water's force on the node this substep, N
  dv: wp.array(dtype=wp.vec3)  # (nworld * nnode,) drag velocity change of the water lumped at the node this substep
  sorted: wp.array(dtype=int)  # node slots ordered by cell (values of the radix sort)
  cell_start: wp.array(dtype=int)  # (nworld * ncell,)
  cell_end: wp.array(dtype=int)


@wp.struct
class PoreMaterial:
  """Per world (1 or nworld) and node."""

  suction: wp.array2d(dtype=float)  # capillary pressure p_c, Pa
  porosity: wp.array2d(dtype=float)
  drag_rate: wp.array2d(dtype=float)  # 1 / tau = nu porosity / permeability, 1/s
  ratio: wp.array2d(dtype=float)  # (h / tau) / (1 + h / tau) at the sponges' solve h


# a floor on a node's kernel share: only pinned nodes with no free node within h reach it (pinned
# nodes have no volume of their own); their saturation is reported but drives nothing
COVERAGE_MIN = wp.constant(1.0e-3)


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
def pore_density(
  # Model:
  params: FluidParams,
  material: wp.array(dtype=FluidMaterial),
  grid: Grid,
  nodes: ControlNodes,
  lanes: int,  # threads per particle (`mjsponge.lanes`)
  # State in:
  x_in: wp.array(dtype=wp.vec3),  # particles, sorted
  # State in/out:
  rho: wp.array(dtype=float),
  # State out:
  p_out: wp.array(dtype=float),
  chi_out: wp.array(dtype=float),
):
  """The nodes' solid share of each particle's density (so that saturated pores sit at rest
  density instead of in tension) and chi, the nodes' kernel sum, which normalises the drag."""
  worldid, tl = wp.tid()
  k = tl // lanes
  lane = tl % lanes
  mat = material[worldid % material.shape[0]]
  sw = worldid % nodes.solid.shape[0]
  i = worldid * params.n + k
  xi = x_in[i]
  h = params.h
  chi = float(0.0)
  solid = float(0.0)
  nb = neighbourhood(grid, worldid, xi, 1)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, nodes.cell_start, nodes.cell_end)
    for jj in range(run[0] + lane, run[1], lanes):
      nid = nodes.sorted[jj]
      d = wp.length(xi - nodes.x[nid])
      if d < h:
        k_ = nid - worldid * nodes.nnode
        wv = cubic_w(d, h) * nodes.volume[k_]
        chi += wv
        solid += wv * nodes.solid[sw, k_]
  chi = lane_sum(chi, lanes)
  solid = lane_sum(solid, lanes)
  if lane == 0:
    r = rho[i] + mat.rho0 * solid
    rho[i] = r
    p_out[i] = tait_pressure(mat, r)
    chi_out[i] = chi


@wp.kernel
def node_pressure(
  # Model:
  params: FluidParams,
  material: wp.array(dtype=FluidMaterial),
  grid: Grid,
  nodes: ControlNodes,
  pores: PoreMaterial,
  # State in:
  x_in: wp.array(dtype=wp.vec3),  # particles, sorted
  chi_in: wp.array(dtype=float),
  cell_start_in: wp.array(dtype=int),
  cell_end_in: wp.array(dtype=int),
  lanes: int,  # threads per node (`mjsponge.lanes`)
  # State out:
  saturation_out: wp.array(dtype=float),
):
  """Saturation and control pressure. s is the water's density around the node over what full
  pores give there: porosity x rest density x the share of the kernel its sponge filled at rest
  (about one inside, a half at a face, less at edges and corners; without it a full sponge read
  0.6-0.75 at 1 cm water and kept sucking in more than its pores hold). The pressure follows the
  linear retention curve -p_c (1 - s) and, past full, goes on rising as p_c (s - 1), counted on
  the water inside the sponge only (a face under water must not push the pool away), so over-full
  pores push their surplus out."""
  worldid, tl = wp.tid()
  k = tl // lanes
  lane = tl % lanes
  mat = material[worldid % material.shape[0]]
  pw = worldid % pores.suction.shape[0]
  n = worldid * nodes.nnode + k
  xn = nodes.x[n]
  h = params.h
  rho_f = float(0.0)
  rho_in = float(0.0)
  cover = wp.max(nodes.coverage[k], COVERAGE_MIN)
  nb = neighbourhood(grid, worldid, xn, 1)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, cell_start_in, cell_end_in)
    for j in range(run[0] + lane, run[1], lanes):
      d = wp.length(x_in[j] - xn)
      if d < h:
        w = cubic_w(d, h)
        rho_f += w
        rho_in += w * wp.clamp((chi_in[j] / cover - 0.5) * 2.0, 0.0, 1.0)
  rho_f = lane_sum(rho_f, lanes)
  rho_in = lane_sum(rho_in, lanes)
  if lane != 0:
    return
  full = pores.porosity[pw, k] * mat.rho0 * cover / mat.mass
  s = wp.clamp(rho_f / full, 0.0, 1.0)
  saturation_out[n] = s
  nodes.inside[n] = wp.clamp(rho_in / full, 0.0, 1.0)
  pc = pores.suction[pw, k]
  nodes.pressure[n] = -pc * (1.0 - s) + pc * wp.max(rho_in / full - 1.0, 0.0)


@wp.kernel
def pore_forces(
  # Model:
  params: FluidParams,
  material: wp.array(dtype=FluidMaterial),
  grid: Grid,
  nodes: ControlNodes,
  lanes: int,  # threads per particle (`mjsponge.lanes`)
  # State in:
  x_in: wp.array(dtype=wp.vec3),  # particles, sorted
  rho_in: wp.array(dtype=float),
  p_in: wp.array(dtype=float),
  chi_in: wp.array(dtype=float),
  # State out:
  acc_out: wp.array(dtype=wp.vec3),  # the nodes' acceleration of each particle, m/s^2
  node_force: wp.array(dtype=wp.vec3),  # the water's force on each node, N (accumulated)
):
  """Each water-node pair's force, once: the pressure on the node's solid share and the suction
  of its control pressure, added to the particle and, opposite, to the node."""
  worldid, tl = wp.tid()
  k = tl // lanes
  lane = tl % lanes
  mat = material[worldid % material.shape[0]]
  sw = worldid % nodes.solid.shape[0]
  i = worldid * params.n + k
  xi = x_in[i]
  h = params.h
  m = mat.mass
  rhoi = rho_in[i]
  pri = p_in[i] / (rhoi * rhoi)
  hsuc = nodes.h_suction
  chi_i = chi_in[i]
  # the control pressure interpolated here (Shepard) and the nodes' kernel sum: the suction is
  # the gradient of the control pressure, normalised where the sponge ends inside the kernel
  # (else a thin column would draw water up too little), plus the jump at the sponge's boundary
  # (the capillary barrier that holds water in)
  ksum = float(0.0)
  psum = float(0.0)
  nb = neighbourhood(grid, worldid, xi, nodes.reach)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, nodes.cell_start, nodes.cell_end)
    for jj in range(run[0] + lane, run[1], lanes):
      nid = nodes.sorted[jj]
      d = wp.length(xi - nodes.x[nid])
      if d < hsuc:
        k_ = nid - worldid * nodes.nnode
        wv = suction_weight(nodes, k_, chi_i) * nodes.volume[k_] * cubic_w(d, hsuc)
        ksum += wv
        psum += wv * nodes.pressure[nid]
  ksum = lane_sum(ksum, lanes)
  psum = lane_sum(psum, lanes)
  pbar = float(0.0)
  if ksum > 0.0:
    pbar = psum / ksum
  a = wp.vec3(0.0)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, nodes.cell_start, nodes.cell_end)
    for jj in range(run[0] + lane, run[1], lanes):
      nid = nodes.sorted[jj]
      r = xi - nodes.x[nid]
      d = wp.length(r)
      if d < 1.0e-9:
        continue
      k_ = nid - worldid * nodes.nnode
      vn = nodes.volume[k_]
      pair = wp.vec3(0.0)
      if d < h:
        t = r * (cubic_dw(d, h) / d * nodes.solid[sw, k_] * mat.rho0 * vn * pri)
        a -= t
        pair += t
      if d < hsuc:
        cp = suction_coef(nodes, k_, nodes.pressure[nid], chi_i, pbar, ksum) * vn / mat.rho0
        t = r * (cubic_dw(d, hsuc) / d * cp)
        a -= t
        pair += t
      if d < hsuc or d < h:
        wp.atomic_add(node_force, nid, pair * m)
  a = lane_sum3(a, lanes)
  if lane == 0:
    acc_out[i] = a


@wp.kernel
def node_lump(
  # Model:
  params: FluidParams,
  material: wp.array(dtype=FluidMaterial),
  grid: Grid,
  nodes: ControlNodes,
  pores: PoreMaterial,
  sponge_nodes: NodeModel,
  colliders: Colliders,
  gravity: wp.vec3,
  dt: float,
  ncycle: int,
  h_solve: float,  # the sponges' solve, dt / ncycle (as their predict gets it)
  # State in:
  poses: ColliderPoses,
  x_in: wp.array(dtype=wp.vec3),  # particles, sorted
  v_start_in: wp.array(dtype=wp.vec3),  # the water's velocity at the substep's start
  v_in: wp.array(dtype=wp.vec3),  # the water's velocity after the force phase
  chi_in: wp.array(dtype=float),
  cell_start_in: wp.array(dtype=int),
  cell_end_in: wp.array(dtype=int),
  lanes: int,  # threads per node (`mjsponge.lanes`)
  # State out:
  v_node: wp.array(dtype=wp.vec3),
  inv_mass_out: wp.array(dtype=float),
  lump_v_out: wp.array(dtype=wp.vec3),
  lump_step_out: wp.array(dtype=wp.vec3),
  drag_mass_out: wp.array(dtype=float),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  """The water lumped at each node and the node's share of the implicit drag: a node dragging
  water of mass M with relaxation time tau moves in a solve of length h as if it carried the
  added mass M h / (tau + h) at the water's velocity; the water's pair force (`pore_forces`) acts
  too. With several solves per substep the lumped water starts a solve's share of its
  acceleration over the substep into it and gains a share before each further solve
  (`node_drag`)."""
  worldid, tl = wp.tid()
  k = tl // lanes
  lane = tl % lanes
  mat = material[worldid % material.shape[0]]
  pw = worldid % pores.drag_rate.shape[0]
  n = worldid * nodes.nnode + k
  xn = nodes.x[n]
  vol = nodes.volume[k]
  h = params.h
  lump_m = float(0.0)
  lump_p = wp.vec3(0.0)
  lump_p0 = wp.vec3(0.0)
  nb = neighbourhood(grid, worldid, xn, 1)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, cell_start_in, cell_end_in)
    for j in range(run[0] + lane, run[1], lanes):
      d = wp.length(x_in[j] - xn)
      if d < 1.0e-9:
        continue
      if d < h:
        # the particle's share at this node: shares are normalised by the nodes' kernel sum,
        # so a particle inside the sponge is dragged once over, even near its faces where the
        # kernel is cut; outside (sum below one half) the drag fades out
        wgt = vol * cubic_w(d, h) / wp.max(chi_in[j], 0.5)
        lump_m += wgt
        lump_p += v_in[j] * wgt
        lump_p0 += v_start_in[j] * wgt
  lump_m = lane_sum(lump_m, lanes)
  lump_p = lane_sum3(lump_p, lanes)
  lump_p0 = lane_sum3(lump_p0, lanes)
  if lane != 0:
    return
  lump_m *= mat.mass
  lump_p *= mat.mass
  lump_p0 *= mat.mass
  f = nodes.force[n]
  vf = wp.vec3(0.0)
  step = wp.vec3(0.0)
  if lump_m > 0.0:
    vf = lump_p / lump_m
    step = (vf - lump_p0 / lump_m) / float(ncycle)
  # the first solve's water velocity: a solve's share of the substep's acceleration in it (one
  # solve: all of it, vf exactly)
  u = vf - step * float(ncycle - 1)
  hc = h_solve
  rate = hc * pores.drag_rate[pw, k]
  md = lump_m * rate / (1.0 + rate)
  lump_v_out[n] = u
  lump_step_out[n] = step
  drag_mass_out[n] = md
  nodes.dv[n] = wp.vec3(0.0)
  cid = sponge_nodes.pin_collider[k]
  if cid >= 0:
    add_body_impulse(colliders, poses, worldid, cid, xn, f * dt, body_impulse)
    inv_mass_out[n] = 0.0
  else:
    m = sponge_nodes.mass[worldid % sponge_nodes.mass.shape[0], k]
    # the sponge's predict adds gravity for the node's own mass only
    v_node[n] = (v_node[n] * m + f * dt + (u - gravity * hc) * md) / (m + md)
    inv_mass_out[n] = 1.0 / (m + md)


@wp.kernel
def node_drag(
  # Model:
  nodes: ControlNodes,
  pores: PoreMaterial,
  sponge_nodes: NodeModel,
  colliders: Colliders,
  gravity: wp.vec3,
  h: float,  # the solve's length, s
  last: int,  # 1 after the substep's last solve
  # State in:
  poses: ColliderPoses,  # the colliders at the solve's end
  x: wp.array(dtype=wp.vec3),
  x_prev: wp.array(dtype=wp.vec3),  # the nodes at the solve's start
  drag_mass_in: wp.array(dtype=float),
  lump_step_in: wp.array(dtype=wp.vec3),
  # State in/out:
  lump_v: wp.array(dtype=wp.vec3),
  v_node: wp.array(dtype=wp.vec3),
  body_impulse: wp.array2d(dtype=wp.spatial_vector),
):
  """The water's side of a solve's implicit drag, from the node's velocity over that solve (its
  positions; a pinned node's drag goes to its body); before a further solve the lumped water
  gains that solve's share of its acceleration and the node takes its added mass again. Each
  solve's exchange is opposite on the two sides (to the float32 remainder the node's velocity
  keeps, `sponge.solver.update_velocity`), and every solve's velocity counts alike, so a
  vibrating stiff sponge drains at Darcy's rate, not at whatever velocity its last solve ended
  with."""
  worldid, k = wp.tid()
  n = worldid * nodes.nnode + k
  md = drag_mass_in[n]
  u = lump_v[n]
  cid = sponge_nodes.pin_collider[k]
  if md > 0.0:
    vs = (x[n] - x_prev[n]) / h
    dvf = (vs - u) * pores.ratio[worldid % pores.ratio.shape[0], k]
    nodes.dv[n] = nodes.dv[n] + dvf
    if cid >= 0:
      add_body_impulse(colliders, poses, worldid, cid, x_prev[n], (u - vs) * md, body_impulse)
    u = u + dvf
  if last == 0:
    u = u + lump_step_in[n]
    lump_v[n] = u
    if cid < 0 and md > 0.0:
      m = sponge_nodes.mass[worldid % sponge_nodes.mass.shape[0], k]
      v_node[n] = (v_node[n] * m + (u - gravity * h) * md) / (m + md)


@wp.kernel
def pore_give_back(
  # Model:
  params: FluidParams,
  grid: Grid,
  nodes: ControlNodes,
  lanes: int,  # threads per particle (`mjsponge.lanes`)
  # State in:
  x_in: wp.array(dtype=wp.vec3),  # particles, sorted
  chi_in: wp.array(dtype=float),
  # State in/out:
  v_star: wp.array(dtype=wp.vec3),
):
  """Each particle's shares of the implicit drag updates of the nodes around it."""
  worldid, tl = wp.tid()
  k = tl // lanes
  lane = tl % lanes
  i = worldid * params.n + k
  xi = x_in[i]
  h = params.h
  # lane 0 starts from the particle's velocity, so one lane adds in the single thread's order
  v = wp.vec3(0.0)
  if lane == 0:
    v = v_star[i]
  norm = 1.0 / wp.max(chi_in[i], 0.5)
  nb = neighbourhood(grid, worldid, xi, 1)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, nodes.cell_start, nodes.cell_end)
    for jj in range(run[0] + lane, run[1], lanes):
      nid = nodes.sorted[jj]
      d = wp.length(xi - nodes.x[nid])
      if d < h:
        v += nodes.dv[nid] * (nodes.volume[nid - worldid * nodes.nnode] * cubic_w(d, h) * norm)
  v = lane_sum3(v, lanes)
  if lane == 0:
    v_star[i] = v


# -- loading ------------------------------------------------------------------------------------


FREE_SAMPLES = 1 << 16  # the free fraction's standard error is under 0.2% of the shape


# the walks with fast math on CUDA (`FluidModel.fast_math`)
for _k in (pore_density, node_pressure, pore_forces, node_lump, pore_give_back):
  fastmath.variant(_k)


def pore_water(surface_verts: np.ndarray, tris: np.ndarray, porosity: float, saturation: float, spacing: float, device,
               clearance=None):
  """Particles (m, world frame) that fill a sponge's pores to `saturation` at rest.

  Water in pores has the density porosity * saturation * rho0, so the particles of mass
  rho0 spacing^3 number porosity * saturation * V / spacing^3 for the shape's free volume V: the
  volume inside its surface less what solid geoms take of it (a gripper's jaws closed into the
  sponge), measured by sampling. `clearance(points, reach)` gives each point's distance to the
  nearest solid, negative inside one, exact up to `reach` at least (None: no solids); a particle is
  placed only where it is over `water.model.START_CLEARANCE` spacings, as the water's own blocks
  are. They sit
  on a grid that fills the bounding box exactly, of pitch near spacing / (porosity
  saturation)^(1/3); of the grids with whole counts per axis near that pitch and near-cubic cells,
  the one whose points inside the shape come nearest that number is taken (so a small sponge at a
  coarse water spacing may start a few particles over or under). (Rounding each axis's count to the
  nearest whole number alone, as before 2026-12-18, put 1 / 0.9 of the water in the 0.9-porous
  sponges of the shipped scenes: a 3 cm side at pitch 1.036 cm rounds to 3 cells of 1 cm.)
  """
  volume = abs(float(enclosed_volume(surface_verts[None], tris)[0]))
  lo, hi = surface_verts.min(0), surface_verts.max(0)
  ext = np.maximum(hi - lo, 1e-12)
  if clearance is not None:
    # the solids' share of the shape, from FREE_SAMPLES random points (seeded): a grid samples a
    # jaw's face to half a cell, which the particles' grid is too coarse for (models/wring.xml's
    # free part, 75% of the shape, started 4% over-full when the target counted the whole shape;
    # a grid of a third of the water's spacing read 76.7%)
    probe = lo + ext * np.random.default_rng(0).random((FREE_SAMPLES, 3))
    probe = probe[points_inside(surface_verts, tris, probe, device)]
    if len(probe):
      # a mesh's distance is capped at `reach`: as far as the sponge's diagonal, so a solid's
      # inside reads inside across the whole sponge
      volume *= float(np.mean(clearance(probe, float(np.linalg.norm(ext)) + spacing) > 0.0))
  target = porosity * saturation * volume / spacing**3
  pitch = spacing / (porosity * saturation) ** (1.0 / 3.0)
  n0 = np.round(ext / pitch).astype(int)
  per_axis = [sorted({max(1, int(n0[a]) + d) for d in (-2, -1, 0, 1, 2)}) for a in range(3)]
  share = volume / float(np.prod(ext))  # of the box's grid points, the share inside the shape
  n_round = tuple(int(max(1, n)) for n in n0)
  cands = []
  for counts in itertools.product(*per_axis):
    c = np.asarray(counts)
    # near-cubic cells only, over the axes with more than one cell (an SPH block starts calm on an
    # even grid); one cell across only where the side is under 1.5 pitches (a sheet otherwise)
    if np.any((c == 1) & (n0 > 1)):
      continue
    step = ext[c > 1] / c[c > 1]
    if step.size and step.max() > 1.25 * step.min():
      continue
    cands.append((abs(np.prod(counts) * share - target), counts))
  if not cands:
    cands = [(0.0, n_round)]
  best = None
  # the few nearest by the expected count; the points inside decide between them
  for _, counts in sorted(cands)[:6]:
    grid = _box_grid(lo, ext, np.asarray(counts))
    pts = grid[points_inside(surface_verts, tris, grid, device)]
    if clearance is not None and len(pts):
      pts = pts[clearance(pts, spacing) > water_model.START_CLEARANCE * spacing]
    # a wet sponge gets water: an empty grid is taken only where every grid is empty
    if best is None or (len(pts) > 0, -abs(len(pts) - target)) > (len(best) > 0, -abs(len(best) - target)):
      best = pts
  return best


def _box_grid(lo: np.ndarray, ext: np.ndarray, counts: np.ndarray) -> np.ndarray:
  """The cell centres of a grid of `counts` cells that fills the box [lo, lo + ext] exactly."""
  step = ext / counts
  axes = [lo[a] + step[a] * (np.arange(counts[a]) + 0.5) for a in range(3)]
  return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def pore_water_specs(sponges: SpongeModel, water: WaterSpec, device, clearance=None, source: str = "<MJCF>") -> list:
  """Fluid blocks '<sponge>:pores' of the particles that start a wet sponge's pores full; they
  take the material of the scene's first water block. `clearance`: as `pore_water`'s."""
  out = []
  for b in sponges.blocks:
    sat = b.config["saturation"]
    if sat <= 0:
      continue
    verts = sponges.rest[b.start : b.stop]
    pts = pore_water(verts, b.lattice.surface, b.config["porosity"], sat, water.config["spacing"], device, clearance)
    if len(pts) == 0:
      raise ConfigError(
        source, b.name, "saturation",
        f"no particle of the water's spacing ({water.config['spacing']} m) fits in the sponge's pores outside solid geoms; "
        "give the water a finer spacing, or free more of the sponge from the geoms it is held in",
      )
    out.append(WaterSpec(f"{b.name}:pores", -1, dict(water.config), None, None, pts))
  return out


@wp.kernel
def _coverage(
  grid: wp.uint64,
  x: wp.array(dtype=wp.vec3),  # one sponge's rest nodes
  volume: wp.array(dtype=float),
  h: float,
  out: wp.array(dtype=float),
):
  n = wp.tid()
  xn = x[n]
  c = float(0.0)
  query = wp.hash_grid_query(grid, xn, h)
  k = int(0)
  while wp.hash_grid_query_next(query, k):
    d = wp.length(x[k] - xn)
    if d < h:
      c += volume[k] * cubic_w(d, h)
  out[n] = c


def rest_coverage(sm: SpongeModel, volume: np.ndarray, h: float, device) -> np.ndarray:
  """(nnode,) the share of each node's kernel (support h) that its sponge fills at rest: the
  lattice's own kernel sum of the node volumes (pinned nodes' are zero). The node saturation
  divides by it, so a full sponge reads one at its faces as inside."""
  out = np.zeros(sm.nnode)
  for b in sm.blocks:  # on the simulation's device: a CUDA run compiles no CPU module for it
    x = wp.array(np.asarray(sm.rest[b.start : b.stop], dtype=np.float32), dtype=wp.vec3, device=device)
    vol = wp.array(np.asarray(volume[b.start : b.stop], dtype=np.float32), dtype=float, device=device)
    grid = wp.HashGrid(64, 64, 64, device=device)
    grid.build(x, h)
    c = wp.zeros(b.stop - b.start, dtype=float, device=device)
    wp.launch(_coverage, dim=b.stop - b.start, inputs=[grid.id, x, vol, h], outputs=[c], device=device)
    out[b.start : b.stop] = c.numpy()
  return out


def _f32(v: float) -> float:
  return float(np.float32(v))


class PoreCoupling:
  """The pore coupling's own model and state arrays, and its passes."""

  def __init__(self, fm: FluidModel, sm: SpongeModel, nworld: int, device):
    self.device = device
    nn = sm.nnode
    h = float(fm.params.h)
    vol = np.zeros(nn)
    surface = np.zeros(nn, dtype=np.int32)
    h_s = 0.0
    for b in sm.blocks:
      lat = b.lattice
      vol[b.start : b.stop] = lat.node_volumes()
      surface[b.start + lat.surface_nodes] = 1
      # the suction sums sample the lattice: a kernel narrower than two spacings sees a node or
      # two and draws water up only part of the way (water at 5 mm in a 1 cm lattice rose 3.0 cm
      # of p_c / (rho g) = 8 cm, 6.6 cm with this; docs/physics.md, "Sponge and water")
      h_s = max(h_s, b.config["suction_radius"] or max(h, 2.0 * lat.spacing))
    # pinned nodes lie inside their body's geom, which the water already sees as a wall
    vol[sm.pinned] = 0.0
    cn = ControlNodes()
    cn.nnode = nn
    cn.h_suction = h_s
    cn.reach = int(math.ceil(h_s / h - 1e-6))
    cn.x = wp.zeros(nworld * nn, dtype=wp.vec3, device=device)
    cn.volume = wp.array(vol.astype(np.float32), dtype=float, device=device)
    cn.coverage = wp.array(rest_coverage(sm, vol, h, device).astype(np.float32), dtype=float, device=device)
    cn.surface = wp.array(surface, dtype=int, device=device)
    cn.pressure = wp.zeros(nworld * nn, dtype=float, device=device)
    cn.inside = wp.zeros(nworld * nn, dtype=float, device=device)
    cn.force = wp.zeros(nworld * nn, dtype=wp.vec3, device=device)
    cn.dv = wp.zeros(nworld * nn, dtype=wp.vec3, device=device)
    self.cells = CellSort(fm.grid, nworld, nn, device)
    cn.sorted = self.cells.values
    cn.cell_start, cn.cell_end = self.cells.cell_start, self.cells.cell_end
    self.nodes = cn
    self.material = PoreMaterial()
    self.chi = wp.zeros(nworld * fm.n, dtype=float, device=device)  # the nodes' kernel sum per particle
    self.lump_v = wp.zeros(nworld * nn, dtype=wp.vec3, device=device)
    self.lump_step = wp.zeros(nworld * nn, dtype=wp.vec3, device=device)
    self.drag_mass = wp.zeros(nworld * nn, dtype=float, device=device)
    self.nworld = nworld
    self.lanes = lanes_for(device, nworld * fm.n)  # threads per particle in the walks over nodes
    self.node_lanes = lanes_for(device, nworld * sm.nnode)  # threads per node in the nodes' walks over particles

  def set_material(self, fm: FluidModel, sm: SpongeModel, dt: float):
    """The per-world pore arrays from the sponges' and the water's values, at the sponges' solve
    dt (the substep over the solves per substep)."""
    nw = max([len(a) for v in sm.values for a in v.values()] + [len(a) for a in fm.values.values()])
    suction, porosity, rate = [], [], []
    for w in range(nw):
      nu = fm.values["viscosity"]
      nu = _f32(nu[w % len(nu)])  # as the water's kernels see it
      s, p, r = np.zeros(sm.nnode), np.zeros(sm.nnode), np.zeros(sm.nnode)
      for bi, b in enumerate(sm.blocks):
        val = {k: float(a[w % len(a)]) for k, a in sm.values[bi].items()}
        s[b.start : b.stop] = val["suction"]
        p[b.start : b.stop] = val["porosity"]
        r[b.start : b.stop] = nu * val["porosity"] / val["permeability"]
      suction.append(s), porosity.append(p), rate.append(r)
    f32 = lambda a: np.asarray(a, dtype=np.float32)
    rate = np.asarray(rate)
    pm = self.material
    pm.suction = wp.array(f32(suction), dtype=float, device=self.device)
    pm.porosity = wp.array(f32(porosity), dtype=float, device=self.device)
    pm.drag_rate = wp.array(f32(rate), dtype=float, device=self.device)
    pm.ratio = wp.array(f32(rate * dt / (1.0 + rate * dt)), dtype=float, device=self.device)
    self.nodes.solid = wp.array(f32(1.0 - np.asarray(porosity)), dtype=float, device=self.device)

  # -- the passes -------------------------------------------------------------------------------

  def begin(self, ss: SpongeState):
    """The nodes' positions at the start of the substep, sorted into the water's grid."""
    wp.copy(self.nodes.x, ss.x)
    self.nodes.force.zero_()
    self.cells.bin(self.nodes.x)

  def node_pressures(self, fm: FluidModel, fs: FluidState, ss: SpongeState):
    c = fs.cells
    wp.launch(
      fastmath.choose(node_pressure, fm.fast_math, self.device), dim=(self.nworld, self.nodes.nnode * self.node_lanes),
      inputs=[fm.params, fm.material, fm.grid, self.nodes, self.material, fs.x_sorted, self.chi, c.cell_start, c.cell_end,
              self.node_lanes],
      outputs=[ss.saturation], device=self.device,
    )

  def densities(self, fm: FluidModel, fs: FluidState, ss: SpongeState):
    wp.launch(
      fastmath.choose(pore_density, fm.fast_math, self.device), dim=(self.nworld, fm.n * self.lanes),
      inputs=[fm.params, fm.material, fm.grid, self.nodes, self.lanes, fs.x_sorted, fs.rho],
      outputs=[fs.p, self.chi], device=self.device,
    )
    self.node_pressures(fm, fs, ss)

  def forces(self, fm: FluidModel, fs: FluidState):
    wp.launch(
      fastmath.choose(pore_forces, fm.fast_math, self.device), dim=(self.nworld, fm.n * self.lanes),
      inputs=[fm.params, fm.material, fm.grid, self.nodes, self.lanes, fs.x_sorted, fs.rho, fs.p, self.chi],
      outputs=[fs.acc_ext, self.nodes.force],
      device=self.device,
    )

  def lump(self, fm: FluidModel, fs: FluidState, sm: SpongeModel, ss: SpongeState, cs: ColliderSet,
           poses: ColliderPoses, dt: float, ncycle: int, body_impulse):
    c = fs.cells
    wp.launch(
      fastmath.choose(node_lump, fm.fast_math, self.device), dim=(self.nworld, sm.nnode * self.node_lanes),
      inputs=[fm.params, fm.material, fm.grid, self.nodes, self.material, sm.nodes, cs.colliders, sm.gravity, dt, ncycle, dt / ncycle,
              poses, fs.x_sorted, fs.v_sorted, fs.v_star, self.chi, c.cell_start, c.cell_end, self.node_lanes],
      outputs=[ss.v, ss.inv_mass, self.lump_v, self.lump_step, self.drag_mass, body_impulse], device=self.device,
    )

  def drag(self, sm: SpongeModel, ss: SpongeState, cs: ColliderSet, poses: ColliderPoses, h: float, body_impulse,
           last: bool = False):
    """After a sponge solve of length h: the water's side of its drag; unless it was the last of
    the substep, the node's added mass for the next."""
    wp.launch(
      node_drag, dim=(self.nworld, sm.nnode),
      inputs=[self.nodes, self.material, sm.nodes, cs.colliders, sm.gravity, h, int(last), poses, ss.x, ss.x_prev,
              self.drag_mass, self.lump_step],
      outputs=[self.lump_v, ss.v, body_impulse], device=self.device,
    )

  def give_back(self, fm: FluidModel, fs: FluidState, sm: SpongeModel, ss: SpongeState, cs: ColliderSet,
                poses_next: ColliderPoses, h: float, body_impulse):
    self.drag(sm, ss, cs, poses_next, h, body_impulse, last=True)
    wp.launch(
      fastmath.choose(pore_give_back, fm.fast_math, self.device), dim=(self.nworld, fm.n * self.lanes),
      inputs=[fm.params, fm.grid, self.nodes, self.lanes, fs.x_sorted, self.chi, fs.v_star], device=self.device,
    )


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


@wp.func
def in_tet(p: wp.vec3, a: wp.vec3, b: wp.vec3, c: wp.vec3, d: wp.vec3):
  """Whether p lies in the tet abcd (either orientation; a degenerate tet holds nothing): its
  four barycentric coordinates, ratios of signed volumes, are all non-negative."""
  e1, e2, e3 = b - a, c - a, d - a
  v = wp.dot(e1, wp.cross(e2, e3))
  if wp.abs(v) < 1.0e-30:
    return False
  q = p - a
  l1 = wp.dot(q, wp.cross(e2, e3)) / v
  l2 = wp.dot(e1, wp.cross(q, e3)) / v
  l3 = wp.dot(e1, wp.cross(e2, q)) / v
  # a point on a face shared by two tets may round to just outside both; a hair of slack keeps it
  # (the caller counts a particle once, whichever tet takes it)
  eps = 1.0e-6
  return l1 >= -eps and l2 >= -eps and l3 >= -eps and l1 + l2 + l3 <= 1.0 + eps


@wp.kernel
def water_in_tets(
  # Model:
  grid: Grid,
  nodes: ControlNodes,  # its cell lists: the nodes sorted into the water's grid at the last substep
  n: int,  # particles per world
  start: int,  # the sponge's nodes [start, stop) of each world
  stop: int,
  reach: int,  # grid cells walked on each side
  near: float,  # a particle in a tet lies this close to one of its nodes at least, m
  node_tet_start: wp.array(dtype=int),  # (stop - start + 1,) the sponge's nodes' rows in node_tet
  node_tet: wp.array(dtype=wp.vec4i),  # each node's tets, node indices within a world
  particle_mass: wp.array(dtype=float),  # (nworld,) kg
  # State in:
  x_node: wp.array(dtype=wp.vec3),  # (nworld * nnode,) node positions now
  x_water: wp.array(dtype=wp.vec3),  # (nworld * n,) particles now, any order
  # Out:
  mass_out: wp.array(dtype=float),  # (nworld,) kg, added to
):
  """The water inside one sponge: each particle lying in a tet of it (at its nodes' positions now)
  adds its mass once. The tets fill the sponge's deformed shape, so this counts what lies inside its
  surface, as `AbsorbedMass` does by winding number, but on the device and without a mesh per
  world. A particle tests the tets of the nodes within `near` of it."""
  worldid, k = wp.tid()
  xp = x_water[worldid * n + k]
  base = worldid * nodes.nnode
  nb = neighbourhood(grid, worldid, xp, reach)
  found = int(0)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, nodes.cell_start, nodes.cell_end)
    for jj in range(run[0], run[1]):
      i = nodes.sorted[jj] - base
      if i >= start and i < stop:
        if wp.length(x_node[base + i] - xp) < near:
          for r in range(node_tet_start[i - start], node_tet_start[i - start + 1]):
            t = node_tet[r]
            if in_tet(xp, x_node[base + t[0]], x_node[base + t[1]], x_node[base + t[2]], x_node[base + t[3]]):
              found = 1
              break
      if found != 0:
        break
    if found != 0:
      break
  if found != 0:
    wp.atomic_add(mass_out, worldid, particle_mass[worldid])


class WaterInTets:
  """Per world, the water mass inside one sponge (`water_in_tets`), on the simulation's device and
  capturable in a CUDA graph: what lies in the sponge's deformed tets, at the positions of the
  moment it is called. The environments' absorbed-water observation."""

  def __init__(self, sim, block):
    fm, sm, dev = sim.water_model, sim.sponge_model, sim.device
    self.sim, self.block = sim, block
    tets = np.asarray(block.lattice.tets, np.int64) + block.start
    nn = block.stop - block.start
    # each node's tets, in tet order: the tet of every corner, sorted by its node
    corner = (tets - block.start).ravel()
    order = np.argsort(corner, kind="stable")
    counts = np.bincount(corner, minlength=nn)
    self.node_tet_start = wp.array(np.concatenate([[0], np.cumsum(counts)]).astype(np.int32), dtype=int, device=dev)
    self.node_tet = wp.array(tets[order // 4].astype(np.int32), dtype=wp.vec4i, device=dev)
    # a point in a tet lies within the tet's longest edge of each of its nodes; 1.5 times the
    # longest rest edge allows edges stretched by half (Wring-v0 stretches its sponge to 1.27 of
    # its volume)
    rest = sm.rest[block.start : block.stop]
    edges = np.concatenate([np.linalg.norm(rest[tets[:, a] - block.start] - rest[tets[:, b] - block.start], axis=1)
                            for a, b in itertools.combinations(range(4), 2)])
    self.near = float(1.5 * edges.max())
    self.reach = max(1, math.ceil(self.near * float(fm.grid.inv_cell)))

  def launch(self, out: wp.array, particle_mass: wp.array):
    """Adds each world's water inside the sponge to out (nworld,), kg; particle_mass (nworld,) kg."""
    sim, b = self.sim, self.block
    fm = sim.water_model
    wp.launch(
      water_in_tets, dim=(sim.nworld, fm.n),
      inputs=[fm.grid, sim.pores.nodes, fm.n, b.start, b.stop, self.reach, self.near, self.node_tet_start, self.node_tet,
              particle_mass, sim.sponge_state.x, sim.water_state.x_ordered],
      outputs=[out], device=sim.device,
    )


class AbsorbedMass:
  """Counts, per world and sponge, the water particles inside the sponge's deformed surface."""

  def __init__(self, fm: FluidModel, fs: FluidState, sm: SpongeModel, ss: SpongeState, device):
    self.fm, self.fs, self.device = fm, fs, device
    nn = sm.nnode
    self.nsponge = len(sm.blocks)
    self.meshes = []
    for w in range(ss.nworld):
      pts = ss.x[w * nn : (w + 1) * nn]  # a live view: refit picks up the current positions
      for b in sm.blocks:
        tris = (b.lattice.surface + b.start).astype(np.int32).ravel()
        self.meshes.append(wp.Mesh(points=pts, indices=wp.array(tris, dtype=int, device=device)))
    self.ids = wp.array(np.array([m.id for m in self.meshes], dtype=np.uint64), dtype=wp.uint64, device=device)
    self.count = wp.zeros(len(self.meshes), dtype=int, device=device)

  def __call__(self) -> np.ndarray:
    """(nworld, nsponge) kg."""
    for m in self.meshes:
      m.refit()
    fm, nw = self.fm, self.fs.nworld
    self.count.zero_()
    wp.launch(_inside_count, dim=(nw, fm.n), inputs=[self.ids, self.nsponge, fm.n, self.fs.x], outputs=[self.count], device=self.device)
    return self.count.numpy().reshape(nw, self.nsponge) * water_model.particle_mass(fm, nw)[:, None]

