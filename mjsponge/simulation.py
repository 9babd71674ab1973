"""The simulation driver: MuJoCo Warp rigid bodies stepped together with SPH water."""

from __future__ import annotations

import math
from typing import Optional, Union

import mujoco
import mujoco_warp as mjw
import numpy as np
import warp as wp

from . import coupling, fluid, geometry, mjcf, porous, sponge
from .config import MAX_PER_WORLD, ConfigError


class SimulationDiverged(RuntimeError):
  """The simulation produced NaN or lost particles out of its domain."""


@wp.kernel
def _count_step(mask_in: wp.array(dtype=bool), step_out: wp.array(dtype=int)):
  w = wp.tid()
  if mask_in[w]:
    step_out[w] = step_out[w] + 1


@wp.kernel
def _reset_health(mask_in: wp.array(dtype=bool), health: fluid.Health):
  w = wp.tid()
  if mask_in[w]:
    health.nan_step[w] = fluid.INT_MAX
    health.escape_step[w] = fluid.INT_MAX
    health.step[w] = 0


class FluidView:
  """One fluid block (`mjsponge.fluid` on a body) across all worlds."""

  def __init__(self, solver: fluid.FluidSolver, block: fluid.FluidBlock):
    self._solver, self.block = solver, block
    self.name = block.name
    self.count = block.stop - block.start
    self.particle_mass = solver.model.params.mass

  def _slice(self, a):
    return a[:, self.block.start : self.block.stop]

  def positions(self) -> np.ndarray:
    """Particle positions, m, (nworld, count, 3)."""
    return self._slice(self._solver.positions())

  def velocities(self) -> np.ndarray:
    """Particle velocities, m/s, (nworld, count, 3)."""
    return self._slice(self._solver.velocities())

  def densities(self) -> np.ndarray:
    """SPH density at each particle from the last substep, kg/m^3, (nworld, count)."""
    return self._slice(self._solver.densities())

  def pressures(self) -> np.ndarray:
    """Pressure at each particle from the last substep, Pa, (nworld, count)."""
    return self._slice(self._solver.pressures())

  def set_velocities(self, v):
    """Sets this block's particle velocities; v broadcasts to (nworld, count, 3)."""
    full = self._solver.velocities()
    full[:, self.block.start : self.block.stop] = np.broadcast_to(v, (full.shape[0], self.count, 3))
    self._solver.set_velocities(full)

  def mass(self) -> float:
    """Total mass of the block's particles, kg (per world)."""
    return self.count * self.particle_mass


class SpongeView:
  """One sponge (`mjsponge.sponge` on a body) across all worlds."""

  def __init__(self, solver: "sponge.SpongeSolver", block: "sponge.SpongeBlock", absorbed=None):
    self._solver, self.block = solver, block
    self.name = block.name
    self.count = block.stop - block.start
    self._absorbed = absorbed  # porous.AbsorbedMass shared by the scene's sponges, or None
    self._index = solver.blocks.index(block)

  def _host(self, arr: wp.array, *shape) -> np.ndarray:
    # a copy: on the CPU device wp.array.numpy() aliases the live simulation state
    s = self._solver
    return arr.numpy().reshape(s.nworld, s.nnode, *shape)[:, self.block.start : self.block.stop].copy()

  def positions(self) -> np.ndarray:
    """Node positions, m, (nworld, nnode, 3)."""
    return self._host(self._solver.x, 3)

  def velocities(self) -> np.ndarray:
    """Node velocities, m/s, (nworld, nnode, 3)."""
    return self._host(self._solver.v, 3)

  def rest_positions(self) -> np.ndarray:
    """Node positions at load (world frame), m, (nworld, nnode, 3)."""
    r = self._solver.rest_world[self.block.start : self.block.stop]
    return np.broadcast_to(r, (self._solver.nworld,) + r.shape).copy()

  def surface_triangles(self) -> np.ndarray:
    """(ntri, 3) node indices of the closed outer surface, wound outwards (same in every world)."""
    return self.block.lattice.surface.copy()

  def tets(self) -> np.ndarray:
    """(ntet, 4) node indices of the lattice tetrahedra."""
    return self.block.lattice.tets.copy()

  def volume(self) -> np.ndarray:
    """Current enclosed volume, m^3, (nworld,)."""
    x = self.positions()
    tri = self.block.lattice.surface
    a, b, c = x[:, tri[:, 0]], x[:, tri[:, 1]], x[:, tri[:, 2]]
    return np.einsum("wij,wij->w", a, np.cross(b, c)) / 6.0

  def mass(self) -> np.ndarray:
    """Dry mass, kg, (nworld,)."""
    return np.full(self._solver.nworld, self.block.mass)

  def saturation(self) -> np.ndarray:
    """Pore saturation at each node from the last substep, in [0, 1], (nworld, nnode).

    The fluid density around the node over porosity x rest density (0 in a scene without fluid).
    """
    return self._host(self._solver.saturation)

  def absorbed_mass(self) -> np.ndarray:
    """Mass of the fluid particles inside the sponge's current (deformed) tetrahedra, kg, (nworld,)."""
    if self._absorbed is None:
      return np.zeros(self._solver.nworld)
    return self._absorbed()[:, self._index]


def _default_domain(mjm, mjd, fluid_boxes, h):
  """Union of the fluid blocks (sponges included) and every finite collider at load, padded."""
  lo = np.min([b[0] for b in fluid_boxes], axis=0)
  hi = np.max([b[1] for b in fluid_boxes], axis=0)
  for g in range(mjm.ngeom):
    if mjm.geom_type[g] == geometry.GEOM_PLANE:
      continue
    if not geometry.collides_with_default(int(mjm.geom_contype[g]), int(mjm.geom_conaffinity[g])):
      continue
    c, r = mjd.geom_xpos[g], mjm.geom_rbound[g]
    lo, hi = np.minimum(lo, c - r), np.maximum(hi, c + r)
  pad = np.maximum(0.25 * (hi - lo), 4 * h)
  return np.concatenate([lo - pad, hi + pad])


class Simulation:
  """A MuJoCo scene with mjsponge water, batched over `nworld` worlds.

  Attributes:
    mj_model: the compiled host `mujoco.MjModel` (mjsponge plugins removed).
    model, data: MuJoCo Warp Model and Data.
    fluids: {body name: FluidView}.
    nsubstep: fluid substeps per MuJoCo step; substep_dt in s.
  """

  check_every = 50  # MuJoCo steps between reads of the divergence flags

  def __init__(self, path_or_xml: str, nworld: int = 1, device=None, nconmax=None, njmax=None):
    if nworld < 1:
      raise ValueError(f"nworld must be >= 1, got {nworld}")
    if device is None:
      device = "cuda" if wp.is_cuda_available() else "cpu"
    self.device = wp.get_device(device)
    self.nworld = nworld
    spec, self.source, _ = mjcf.load_spec(str(path_or_xml))
    mjcf.check_options(spec, self.source)
    instances = mjcf.extract_instances(spec, self.source)
    try:
      mjm = spec.compile()
    except ValueError as e:
      raise ValueError(f"{self.source}: {str(e).strip()}") from None
    self.mj_model = mjm
    mjd = mujoco.MjData(mjm)
    mujoco.mj_kinematics(mjm, mjd)
    sponge_cfg = []
    for inst in instances:
      if inst.plugin != "mjsponge.sponge":
        continue
      if inst.config["spacing"] is None:
        raise ConfigError(self.source, inst.body, "spacing", "is required")
      bid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, inst.body)
      sponge_cfg.append((inst.body, bid, inst.config, mjd.xpos[bid].copy(), mjd.xmat[bid].reshape(3, 3).copy()))
    fluid_cfg = []
    for inst in instances:
      if inst.plugin != "mjsponge.fluid":
        continue
      for key in ("size", "spacing"):
        if inst.config[key] is None:
          raise ConfigError(self.source, inst.body, key, "is required")
      bid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, inst.body)
      counts = np.maximum(np.round(2 * np.asarray(inst.config["size"]) / inst.config["spacing"]), 1)
      total = int(np.prod(counts))
      if total > MAX_PER_WORLD:
        raise ConfigError(
          self.source, inst.body, "spacing",
          f"the block needs {total} particles per world, more than the cap of {MAX_PER_WORLD}; raise the spacing",
        )
      fluid_cfg.append((inst.body, bid, inst.config, mjd.xpos[bid].copy(), mjd.xmat[bid].reshape(3, 3).copy()))

    with wp.ScopedDevice(self.device):
      self.model = mjw.put_model(mjm)
      self.data = mjw.make_data(mjm, nworld=nworld, nconmax=nconmax, njmax=njmax)
    self.timestep = float(mjm.opt.timestep)
    shape_geoms = {
      mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, c["shape"]) for _, _, c, _, _ in sponge_cfg if c["shape"]
    }
    self.colliders = geometry.build_colliders(mjm, self.device, exclude_geoms=shape_geoms - {-1})
    nc = max(self.colliders.ncollider, 1)
    self._poses = [geometry.make_poses(nworld, nc, self.device) for _ in range(2)]
    self._impulse = wp.zeros((nworld, mjm.nbody), dtype=wp.spatial_vector, device=self.device)
    self._xfrc_user = wp.zeros((nworld, mjm.nbody), dtype=wp.spatial_vector, device=self.device)
    self._all = wp.ones(nworld, dtype=bool, device=self.device)
    h = wp.zeros(nworld, dtype=int, device=self.device)
    self.health = fluid.Health()
    self.health.nan_step = wp.full(nworld, fluid.INT_MAX, dtype=int, device=self.device)
    self.health.escape_step = wp.full(nworld, fluid.INT_MAX, dtype=int, device=self.device)
    self.health.step = h

    self.sponge: Optional[sponge.SpongeSolver] = None
    self.sponges = {}
    if sponge_cfg:
      self.sponge = sponge.SpongeSolver(sponge_cfg, mjm, mjd, self.colliders, nworld, self.device, self.source)
    self.fluid: Optional[fluid.FluidSolver] = None
    self.fluids = {}
    self.nsubstep, self.substep_dt = 1, self.timestep
    absorbed = None
    if self.sponge is not None:
      for b in self.sponge.blocks:
        if b.config["saturation"] > 0 and not fluid_cfg:
          raise ConfigError(
            self.source, b.name, "saturation",
            "a wet sponge needs an mjsponge.fluid block in the scene: its keys give the water's material",
          )
      fluid_cfg += self._pore_water(fluid_cfg)
    if fluid_cfg:
      self._build_fluid(mjm, mjd, fluid_cfg, nworld)
    if self.sponge is not None:
      if self.fluid is not None:
        # the sponge shares the fluid's clock; XPBD is stable at any substep
        self.fluid.pores = porous.PoreCoupling(self.sponge, self.fluid.model, self.device)
        self.fluid.pores.set_substep(self.substep_dt)
        absorbed = porous.AbsorbedMass(self.sponge, self.fluid, self.device)
        self.fluid.prime_saturation()
      else:
        self.nsubstep = max(1, math.ceil(self.timestep / self.sponge.dt_max - 1e-9))
        self.substep_dt = self.timestep / self.nsubstep
      self.sponges = {b.name: SpongeView(self.sponge, b, absorbed) for b in self.sponge.blocks}
    self._graph = None
    self._steps_since_check = 0

  def _pore_water(self, fluid_cfg) -> list:
    """Fluid blocks '<sponge>:pores' of the particles that start a wet sponge's pores full."""
    out = []
    for b in self.sponge.blocks:
      sat = b.config["saturation"]
      if sat <= 0:
        continue
      cfg = dict(fluid_cfg[0][2])
      verts = self.sponge.rest_world[b.start : b.stop]
      cfg["points"] = porous.pore_water(verts, b.lattice.surface, b.config["porosity"], sat, cfg["spacing"], self.device)
      out.append((f"{b.name}:pores", -1, cfg, None, None))
    return out

  def _build_fluid(self, mjm, mjd, fluid_cfg, nworld):
    # water blocks (the wet sponges' pore water is placed by _pore_water) and sponges, world boxes
    water = []
    for name, bid, cfg, xpos, xmat in fluid_cfg:
      if cfg.get("points") is None:
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * cfg["size"]
        w = corners @ xmat.T + xpos
        water.append((name, w.min(0), w.max(0)))
    sponges, keep_out = [], []
    for b in self.sponge.blocks if self.sponge is not None else ():
      r = self.sponge.rest_world[b.start : b.stop]
      sponges.append((b.name, r.min(0), r.max(0)))
      keep_out.append((r, b.lattice.surface))
    first = fluid_cfg[0][2]
    h = first["smoothing"] * first["spacing"]
    domains = [c[2]["domain"] for c in fluid_cfg if c[2]["domain"]]
    if domains:
      domain = np.concatenate([np.min([d[:3] for d in domains], 0), np.max([d[3:] for d in domains], 0)])
      outside = lambda lo, hi: np.any(lo < domain[:3]) or np.any(hi > domain[3:])
      for name, lo, hi in water:
        if outside(lo, hi):
          raise ConfigError(self.source, name, "domain", "the initial water block lies outside the domain box")
      for name, lo, hi in sponges:
        if outside(lo, hi):
          raise ConfigError(
            self.source, fluid_cfg[0][0], "domain", f"sponge '{name}' lies outside the domain box; water it holds could not follow it"
          )
    else:
      # sponges soak up water and carry it: the domain must hold them too
      domain = _default_domain(mjm, mjd, [(lo, hi) for _, lo, hi in water + sponges], h)
    fm = fluid.build_model(fluid_cfg, mjm, mjd, self.colliders, nworld, domain, self.device, self.source, keep_out)
    need = fm.n * nworld * 200 + fm.grid.ncell * nworld * 8  # bytes, all fluid buffers
    if self.device.is_cuda and need > self.device.free_memory:
      raise ConfigError(
        self.source, fluid_cfg[0][0], "spacing",
        f"the fluid needs about {need / 2**30:.1f} GiB on {self.device}, more than is free",
      )
    self.fluid = fluid.FluidSolver(fm, self.colliders, self.device)
    dt_max = min(fm.substep_bounds.values())
    self.nsubstep = max(1, math.ceil(self.timestep / dt_max - 1e-9))
    self.substep_dt = self.timestep / self.nsubstep
    self.fluids = {b.name: FluidView(self.fluid, b) for b in fm.blocks}

  # -- stepping -------------------------------------------------------------------------------

  def _step_kernels(self):
    m, d = self.model, self.data
    mjw.step1(m, d)
    self._impulse.zero_()
    if self.fluid is not None or self.sponge is not None:
      nc = self.colliders.ncollider

      def extrapolate(t, poses):
        if nc:
          wp.launch(
            geometry.extrapolate_poses,
            dim=(self.nworld, nc),
            inputs=[self.colliders.colliders, d.geom_xpos, d.geom_xmat, d.xipos, d.subtree_com, d.cvel, t],
            outputs=[poses],
            device=self.device,
          )

      # the poses at the end of one substep are those at the start of the next: two buffers swap
      now, nxt = self._poses
      extrapolate(0.0, now)
      for s in range(self.nsubstep):
        extrapolate((s + 1) * self.substep_dt, nxt)
        run_sponge = None
        if self.sponge is not None:
          run_sponge = lambda p=nxt: self.sponge.substep(p, self.substep_dt, self.health, self._impulse)
        if self.fluid is not None:
          self.fluid.substep(now, nxt, self.substep_dt, self.health, self._impulse, run_sponge)
        elif run_sponge is not None:
          run_sponge()
        now, nxt = nxt, now
    wp.launch(
      coupling.apply_coupling,
      dim=(self.nworld, self.mj_model.nbody),
      inputs=[1.0 / self.timestep, self._impulse],
      outputs=[self._xfrc_user, d.xfrc_applied],
      device=self.device,
    )
    mjw.step2(m, d)
    wp.launch(
      coupling.restore_user_xfrc,
      dim=(self.nworld, self.mj_model.nbody),
      inputs=[self._xfrc_user],
      outputs=[d.xfrc_applied],
      device=self.device,
    )
    wp.launch(_count_step, dim=self.nworld, inputs=[self._all], outputs=[self.health.step], device=self.device)

  def step(self, n: int = 1):
    """Advances every world by n MuJoCo steps."""
    for _ in range(n):
      if self.device.is_cuda:
        if self._graph is None:
          with wp.ScopedCapture(device=self.device) as cap:
            self._step_kernels()
          self._graph = cap.graph
        wp.capture_launch(self._graph)
      else:
        self._step_kernels()
      self._steps_since_check += 1
      if self._steps_since_check >= self.check_every:
        self.check()

  def check(self):
    """Raises SimulationDiverged if any world produced NaN or lost particles (syncs the device)."""
    self._steps_since_check = 0
    if self.fluid is None and self.sponge is None:
      return
    nan = self.health.nan_step.numpy()
    esc = self.health.escape_step.numpy()
    for w in range(self.nworld):
      for steps, what in ((nan, "a NaN or infinite position or velocity"), (esc, "fluid particles left the domain")):
        if steps[w] != fluid.INT_MAX:
          hint = "Lower the timestep or raise the sponge's 'iterations'."
          if self.fluid is not None:
            p = self.fluid.model.params
            hint = (
              f"The fluid domain is {tuple(round(v, 4) for v in (*p.lo, *p.hi))} m. Lower the timestep, raise the "
              "fluid's 'sound_speed' or 'artificial_viscosity', or give a larger 'domain'."
            )
          raise SimulationDiverged(
            f"{self.source}: world {w}: {what} at MuJoCo step {steps[w]} (t = {steps[w] * self.timestep:.4f} s). {hint}"
          )

  @property
  def time(self) -> float:
    """Simulated time of world 0, s."""
    return float(self.data.time.numpy()[0])

  def reset(self, mask=None):
    """Resets all worlds, or those where mask (nworld,) is True, to the initial state."""
    if mask is None:
      wmask = self._all
    else:
      mask = np.asarray(mask, dtype=bool)
      if mask.shape != (self.nworld,):
        raise ValueError(f"mask must have shape ({self.nworld},), got {mask.shape}")
      wmask = wp.array(mask, dtype=bool, device=self.device)
    mjw.reset_data(self.model, self.data, reset=wmask)
    if self.fluid is not None:
      self.fluid.reset(wmask)
    if self.sponge is not None:
      self.sponge.reset(wmask)
      if self.fluid is not None:
        self.fluid.prime_saturation()
    wp.launch(_reset_health, dim=self.nworld, inputs=[wmask, self.health], device=self.device)

  def body_wrench(self) -> np.ndarray:
    """Coupling wrench applied in the last step, (nworld, nbody, 6) [force N, torque N m] at body com."""
    return self._impulse.numpy() / self.timestep

  def render(self, camera=None, width: int = 640, height: int = 480, **kwargs) -> np.ndarray:
    """Images of every world, numpy (nworld, height, width, 3) uint8: see `mjsponge.render.render`."""
    from .render import render  # pylint: disable=import-outside-toplevel

    return render(self, camera, width, height, **kwargs)


def load(path_or_xml: Union[str, "os.PathLike"], nworld: int = 1, device=None, **kwargs) -> Simulation:
  """Loads an MJCF file (or XML string) with mjsponge plugin instances.

  Args:
    path_or_xml: path to an MJCF file, or the XML text itself.
    nworld: number of worlds simulated in parallel.
    device: Warp device ("cpu", "cuda", "cuda:1"); None picks CUDA if present, else CPU.
    **kwargs: nconmax, njmax passed to mujoco_warp.make_data.
  """
  return Simulation(path_or_xml, nworld=nworld, device=device, **kwargs)
