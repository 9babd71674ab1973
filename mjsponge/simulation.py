"""The simulation: load a scene, step it, reset it, change its materials per world, view it."""

from __future__ import annotations

import math
import os
from typing import Optional, Union

import mujoco
import mujoco_warp as mjw
import numpy as np
import warp as wp

from . import divergence, geometry, stepper
from .couplings import bodies as bodies_mod
from .couplings import pores as pores_mod
from .loading import blocks, mjcf
from .loading.config import PLUGIN_SPECS, ConfigError, parse_config
from .sponge import model as sponge_model
from .sponge import solver as sponge_solver
from .types import INT_MAX, Health, make_health
from .views import FluidView, SpongeView
from .water import model as water_model
from .water import solver as water_solver

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})


class SimulationDiverged(RuntimeError):
  """The simulation produced NaN, lost particles out of its domain, or blew a sponge apart."""


NCON_BYTES = 4 * sponge_model.NCON  # a tet's XPBD multipliers
BURST_VOLUME = 3.0  # a sponge whose enclosed volume exceeds its rest volume this many times is blown apart
CRUSHED_VOLUME = 0.05  # ... or crushed, below this fraction (squeezed to 40% thickness keeps ~0.6)


@wp.kernel
def _reset_health(mask_in: wp.array(dtype=bool), health: Health):
  w = wp.tid()
  if mask_in[w]:
    health.nan_step[w] = INT_MAX
    health.escape_step[w] = INT_MAX
    health.speed_step[w] = INT_MAX
    health.step[w] = 0


def _default_domain(mjm, mjd, boxes, h):
  """Union of the water blocks (sponges included) and every finite collider at load, padded."""
  lo = np.min([b[0] for b in boxes], axis=0)
  hi = np.max([b[1] for b in boxes], axis=0)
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
  """A MuJoCo scene with mjsponge water and sponges, batched over `nworld` worlds.

  Attributes:
    mj_model: the compiled host `mujoco.MjModel` (mjsponge plugins removed).
    model, data: MuJoCo Warp Model and Data.
    fluids: {block name: FluidView}; sponges: {body name: SpongeView}.
    water_model, water_state: the water's Model and State (None without water);
    sponge_model, sponge_state: the sponges' (None without sponges); pores: the coupling of the
    two (None unless both are present).
    nsubstep: substeps per MuJoCo step; substep_dt, timestep in s.
    sponge_cycles: the sponges' solves per substep (more than one where water sets the substep
    and the sponges' stress wave needs a shorter one); sponge_dt = substep_dt / sponge_cycles, s.
  """

  check_every = 50  # MuJoCo steps between reads of the divergence flags

  def __init__(self, scene: Union[str, "os.PathLike", mujoco.MjSpec], nworld: int = 1, device=None, nconmax=None, njmax=None):
    if nworld < 1:
      raise ValueError(f"nworld must be >= 1, got {nworld}")
    if device is None:
      device = "cuda" if wp.is_cuda_available() else "cpu"
    self.device = wp.get_device(device)
    self.nworld = nworld
    spec, self.source, _ = mjcf.load_spec(scene)
    mjcf.check_options(spec, self.source)
    instances = mjcf.extract_instances(spec, self.source)
    try:
      mjm = spec.compile()
    except ValueError as e:
      raise ValueError(f"{self.source}: {str(e).strip()}") from None
    self.mj_model = mjm
    mjd = mujoco.MjData(mjm)
    mujoco.mj_kinematics(mjm, mjd)
    sponge_specs, water_specs = blocks.block_specs(instances, mjm, mjd, self.source)
    with wp.ScopedDevice(self.device):
      self._build(mjm, mjd, sponge_specs, water_specs, nconmax, njmax)

  def _build(self, mjm, mjd, sponge_specs, water_specs, nconmax, njmax):
    nworld, device = self.nworld, self.device
    self.model = mjw.put_model(mjm)
    self.data = mjw.make_data(mjm, nworld=nworld, nconmax=nconmax, njmax=njmax)
    # body, geom and site poses (and the com frames Jacobians use) are read before the first step
    mjw.kinematics(self.model, self.data)
    mjw.com_pos(self.model, self.data)
    self.timestep = float(mjm.opt.timestep)
    shape_geoms = {mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, s.config["shape"]) for s in sponge_specs if s.config["shape"]}
    pin_bodies = {mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, n) for s in sponge_specs for n in s.config["pin"].split()}
    pin_geoms = [g for g in range(mjm.ngeom) if mjm.geom_bodyid[g] in pin_bodies - {-1}]
    self.colliders = geometry.build_colliders(mjm, device, exclude_geoms=shape_geoms - {-1}, pin_only_geoms=pin_geoms)
    nc = max(self.colliders.nposed, 1)
    self.colliders.colliders.impulse = wp.zeros((nworld, nc), dtype=wp.spatial_vector, device=device)
    self.poses = [geometry.make_poses(nworld, nc, device) for _ in range(2)]
    self.cycle_poses = geometry.make_poses(nworld, nc, device)  # within a substep, for the sponges' cycles
    self.impulse = wp.zeros((nworld, mjm.nbody), dtype=wp.spatial_vector, device=device)
    self.body_motion = bodies_mod.make_motion(mjm, nworld, device)  # the bodies within the step
    self.xfrc_user = wp.zeros((nworld, mjm.nbody), dtype=wp.spatial_vector, device=device)
    self.all_worlds = wp.ones(nworld, dtype=bool, device=device)
    self.health = make_health(nworld, device)

    self.sponge_model = self.sponge_state = None
    self.water_model = self.water_state = None
    self.pores = self.absorbed = None
    self.pore_clearance = None  # the solids' clearance at load, for the pore fill (`couplings.pores.pore_water`)
    self.nsubstep, self.substep_dt = 1, self.timestep
    self.sponge_cycles, self.sponge_dt = 1, self.timestep
    self._carried = None  # kg/m^3 of pore water each sponge drags through a solve, at load (`_carried_at`)
    if sponge_specs:
      self.sponge_model = sponge_model.build_model(sponge_specs, mjm, mjd, self.colliders, device, self.source)
      self._check_sponge_memory(sponge_specs[0].body)
      self.sponge_state = sponge_model.SpongeState(self.sponge_model, nworld, device)
      if water_specs:
        if self.colliders.ncollider:
          self.pore_clearance = lambda p, reach: geometry.points_clearance(self.colliders, mjd, p, reach, device)  # noqa: E731
        water_specs = water_specs + pores_mod.pore_water_specs(self.sponge_model, water_specs[0], device, self.pore_clearance,
                                                               self.source)
    if water_specs:
      self._build_water(mjm, mjd, water_specs)
    if self.sponge_model is not None:
      if self.water_model is not None:
        # the sponges solve on the water's clock, several times a substep where their stress wave
        # needs it (docs/physics.md, "The sponge's substep")
        self.sponge_cycles = max(self._sponge_cycles().values())
        self.sponge_dt = self.substep_dt / self.sponge_cycles
        self.pores = pores_mod.PoreCoupling(self.water_model, self.sponge_model, nworld, device)
        self.pores.set_material(self.water_model, self.sponge_model, self.sponge_dt)
        self.absorbed = pores_mod.AbsorbedMass(self.water_model, self.water_state, self.sponge_model, self.sponge_state, device)
        self._prime_saturation()
      else:
        for b in self.sponge_model.blocks:
          if b.config["solves"]:
            raise ConfigError(
              self.source, b.name, "solves",
              "applies to scenes with water (sponges solve several times per fluid substep); without water the substep is the sponges' own",
            )
        self.nsubstep = max(1, math.ceil(self.timestep / self.sponge_model.dt_max() - 1e-9))
        self.substep_dt = self.sponge_dt = self.timestep / self.nsubstep
    self.fluids = {}
    if self.water_model is not None:
      self.fluids = {b.name: FluidView(self, b) for b in self.water_model.blocks}
    self.sponges = {}
    if self.sponge_model is not None:
      self.sponges = {b.name: SpongeView(self, b, i) for i, b in enumerate(self.sponge_model.blocks)}
    self.speed_check = None
    if self.sponge_model is not None:
      self.speed_check = divergence.make_speed_check(
        divergence.fall_speed(mjm.opt.gravity, self._scene_height(mjm, mjd)), nworld, len(self.sponge_model.blocks), device
      )
    self._graph = None
    self._steps_since_check = 0

  def _check_sponge_memory(self, body: str):
    """Every sponge of every world in one flat node array: its indices must fit int32, and on a
    GPU the state (positions, velocities, saturation, inverse masses: 44 bytes a node; the XPBD
    multipliers: 28 a tet) must fit the free memory."""
    sm, nw = self.sponge_model, self.nworld
    need = nw * (sm.nnode * 44 + sm.ntet * NCON_BYTES)
    if nw * max(sm.nnode, sm.ntet * sponge_model.NCON) >= 2**31 - 1 or (self.device.is_cuda and need > self.device.free_memory):
      raise ConfigError(
        self.source, body, "spacing",
        f"the sponges need {sm.nnode} lattice nodes ({sm.ntet} tets) per world, {sm.nnode * nw} in {nw} worlds, about "
        f"{need / 2**30:.1f} GiB on {self.device}: more than it can hold; raise the spacing or use fewer worlds",
      )

  def _scene_height(self, mjm, mjd) -> float:
    """The scene's extent along gravity, m: the fluid's domain, or (dry) the box that the default
    domain would give the sponges and the finite colliders."""
    g = np.asarray(mjm.opt.gravity, dtype=float)
    up = -g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, 0.0, 1.0])
    if self.water_model is not None:
      p = self.water_model.params
      lo, hi = np.array(p.lo), np.array(p.hi)
    else:
      r = self.sponge_model.rest
      box = _default_domain(mjm, mjd, [(r.min(0), r.max(0))], min(b.lattice.spacing for b in self.sponge_model.blocks))
      lo, hi = box[:3], box[3:]
    return float(np.abs(up) @ (hi - lo))

  def _build_water(self, mjm, mjd, specs):
    water, sponges, keep_out = [], [], []
    for s in specs:
      if s.points is None:
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * s.config["size"]
        w = corners @ s.xmat.T + s.xpos
        water.append((s.body, w.min(0), w.max(0)))
    sm = self.sponge_model
    for b in sm.blocks if sm is not None else ():
      r = sm.rest[b.start : b.stop]
      sponges.append((b.name, r.min(0), r.max(0)))
      keep_out.append((r, b.lattice.surface))
    first = specs[0]
    h = first.config["smoothing"] * first.config["spacing"]
    domains = [s.config["domain"] for s in specs if s.config["domain"]]
    if domains:
      domain = np.concatenate([np.min([d[:3] for d in domains], 0), np.max([d[3:] for d in domains], 0)])
      outside = lambda lo, hi: np.any(lo < domain[:3]) or np.any(hi > domain[3:])
      for name, lo, hi in water:
        if outside(lo, hi):
          raise ConfigError(self.source, name, "domain", "the initial water block lies outside the domain box")
      for name, lo, hi in sponges:
        if outside(lo, hi):
          raise ConfigError(
            self.source, first.body, "domain", f"sponge '{name}' lies outside the domain box; water it holds could not follow it"
          )
    else:
      # sponges soak up water and carry it: the domain must hold them too
      domain = _default_domain(mjm, mjd, [(lo, hi) for _, lo, hi in water + sponges], h)
    fm = water_model.build_model(specs, mjm, mjd, self.colliders, domain, self.device, self.source, keep_out)
    if fm.grid.ncell * self.nworld >= 2**31 - 1:
      raise ConfigError(
        self.source, first.body, "domain", f"the fluid domain needs {fm.grid.ncell} grid cells per world; give a smaller 'domain' box"
      )
    need = fm.n * self.nworld * 200 + fm.grid.ncell * self.nworld * 8  # bytes, all fluid buffers
    if self.device.is_cuda and need > self.device.free_memory:
      raise ConfigError(
        self.source, first.body, "spacing", f"the fluid needs about {need / 2**30:.1f} GiB on {self.device}, more than is free"
      )
    self.water_model = fm
    self.water_state = water_model.FluidState(fm, self.nworld, self.device)
    dt_max = min(self._water_bounds().values())
    self.nsubstep = max(1, math.ceil(self.timestep / dt_max - 1e-9))
    self.substep_dt = self.timestep / self.nsubstep

  def _water_bounds(self) -> dict:
    """The water's substep bounds by name, s. Sponges share its clock without bounding it
    (docs/physics.md, "The sponge's substep")."""
    return water_model.substep_bounds(self.water_model, float(np.linalg.norm(self.mj_model.opt.gravity)))

  def _sponge_cycles(self) -> dict:
    """Each sponge's solves per water substep: its `solves` key, or (0) as many as its stress
    wave needs. The water a node drags grows with the solve's length (`_carried_at`), so the
    count is the fixed point of k = ceil(substep / bound(substep / k)), reached from k = 1 (the
    bound only falls as k grows, and never below the dry one). The scene runs the most of them
    for every sponge, and `_carried` keeps the dragged water at that solve."""
    h = self.substep_dt
    cycles = {}
    for b in self.sponge_model.blocks:
      k = b.config["solves"]
      if not k:
        k = 1
        while True:  # need(k) never falls and never exceeds the dry count: it ends
          carried = self._carried_at(h / k)
          need = max(1, math.ceil(h / self.sponge_model.dt_max(lambda b, v: carried[b.name], b.name) - 1e-9))
          if need <= k:
            break
          k = need
      cycles[b.name] = k
    self._carried = self._carried_at(h / max(cycles.values()))
    return cycles

  def _carried_at(self, h: float) -> dict:
    """The pore water each sponge drags through a solve of length h, kg/m^3: within it each node
    carries the water around it as an added mass M h / (tau + h) (`pores.node_lump`), which slows
    the stress wave. It is counted as the sponges start (their `saturation` and the load's
    porosity, permeability and viscosity), so a sponge that dries as it runs is solved a little
    softer, one that soaks up water a little stiffer, and per-world pore values (`set_param`)
    do not move the bound."""
    nu = float(np.min(self.water_model.values["viscosity"]))
    rho_w = float(np.min(self.water_model.values["density"]))
    carried = {}
    for b, v in zip(self.sponge_model.blocks, self.sponge_model.values):
      phi = float(np.min(v["porosity"]))
      rate = h * nu * phi / float(np.max(v["permeability"]))
      carried[b.name] = rho_w * phi * b.config["saturation"] * rate / (1.0 + rate)
    return carried

  def _sponge_bound_wet(self, only: str = None) -> float:
    """The sponges' solve bound in a wet scene, s, with the pore water they drag at the solve
    chosen at load (`_carried`)."""
    return self.sponge_model.dt_max(lambda b, v: self._carried[b.name], only)

  def _prime_saturation(self):
    """The sponges' saturation for the state as it stands (after load or reset), so that it does
    not read 0 until the first step. Only the sorted copies, the particles' node sums (chi, which
    the inside reading weighs by) and pressures, and the node arrays are written; the first
    substep recomputes the pressures before any force reads them. With the exact kernels, so
    that a simulation whose `FluidModel.fast_math` is turned off after load starts exact too."""
    fast, self.water_model.fast_math = self.water_model.fast_math, False
    try:
      with wp.ScopedDevice(self.device):
        water_solver.bin(self.water_model, self.water_state)
        self.pores.begin(self.sponge_state)
        self.pores.densities(self.water_model, self.water_state, self.sponge_state)
    finally:
      self.water_model.fast_math = fast

  # -- stepping -------------------------------------------------------------------------------

  def step(self, n: int = 1):
    """Advances every world by n MuJoCo steps."""
    with wp.ScopedDevice(self.device):
      for _ in range(n):
        if self.device.is_cuda:
          if self._graph is None:
            with wp.ScopedCapture(device=self.device) as cap:
              stepper.step(self)
            self._graph = cap.graph
          wp.capture_launch(self._graph)
        else:
          stepper.step(self)
        self._count_step()

  def couple(self):
    """For users' own loops, after their `mujoco_warp.step1(sim.model, sim.data)`: steps the
    water and the sponges over the MuJoCo step and adds their reaction to `data.xfrc_applied`
    (the user's own values are kept). Then call `mujoco_warp.step2` and `uncouple()`."""
    with wp.ScopedDevice(self.device):
      stepper.couple(self)

  def uncouple(self):
    """After `mujoco_warp.step2`: restores the user's `xfrc_applied` and counts the step."""
    with wp.ScopedDevice(self.device):
      stepper.uncouple(self)
    self._count_step()

  def _count_step(self):
    self._steps_since_check += 1
    if self._steps_since_check >= self.check_every:
      self.check()

  def _diagnose(self) -> dict:
    """{world: what went wrong there} for the worlds that diverged (syncs the device)."""
    out = {}
    if self.water_model is None and self.sponge_model is None:
      return out
    sc = self.speed_check
    if sc is not None:
      with wp.ScopedDevice(self.device):
        divergence.measure(sc, self.sponge_model, self.sponge_state, self.colliders, self.poses[0], self.health)
    nan = self.health.nan_step.numpy()
    esc = self.health.escape_step.numpy()
    fast = self.health.speed_step.numpy()
    hint = "Lower the timestep or raise the sponge's 'iterations'."
    if self.water_model is not None:
      p = self.water_model.params
      hint = (
        f"The fluid domain is {tuple(round(v, 4) for v in (*p.lo, *p.hi))} m. Lower the timestep, raise the "
        "fluid's 'sound_speed' or 'artificial_viscosity', or give a larger 'domain'."
      )
    at = lambda w, steps: f"at MuJoCo step {steps[w]} (t = {steps[w] * self.timestep:.4f} s)"
    for w in range(self.nworld):
      for steps, what in ((nan, "a NaN or infinite position or velocity"), (esc, "fluid particles left the domain")):
        if steps[w] != INT_MAX and w not in out:
          out[w] = f"{self.source}: world {w}: {what} {at(w, steps)}. {hint}"
    if sc is not None:
      deform, limit = sc.deform.numpy(), divergence.bound(sc)
      for w in np.flatnonzero(fast != INT_MAX):
        if w in out:
          continue
        s = int(np.argmax(deform[w] / limit[w]))
        out[w] = (
          f"{self.source}: world {w}: sponge '{self.sponge_model.blocks[s].name}' was blown apart: its nodes deform at "
          f"{deform[w, s]:.3g} m/s, more than {divergence.SPEED_FACTOR:g} times the fastest the scene explains (a fall over "
          f"its height, {sc.fall:.3g} m/s, the fastest collider, the sponge's own rigid motion), found {at(w, fast)}. Lower "
          "the timestep, make light bodies holding it heavier, or move bodies (mocap ones too) into it gradually."
        )
    for name, view in self.sponges.items():
      # a sponge blown apart (or crushed flat) keeps finite numbers: judge it by its volume
      ratio = view.volume() / view.rest_volume
      for w in np.flatnonzero((ratio > BURST_VOLUME) | (ratio < CRUSHED_VOLUME)):
        if w not in out:
          out[w] = (
            f"{self.source}: world {w}: sponge '{name}' was blown apart or crushed: its volume is {ratio[w]:.2f} times its "
            f"rest volume at t = {self.times()[w]:.4f} s. Lower the timestep, make light bodies holding it heavier, or check "
            "that it does not start inside a geom."
          )
    return out

  def diverged(self) -> np.ndarray:
    """(nworld,) bool: the worlds that produced NaN, lost fluid out of the domain, or blew a sponge
    apart (too fast or too large a deformation), without raising, so that a batch can reset only
    those (`reset(mask)` clears them). Syncs the device; `check` raises on the first."""
    self._steps_since_check = 0
    mask = np.zeros(self.nworld, dtype=bool)
    mask[list(self._diagnose())] = True
    return mask

  def check(self):
    """Raises SimulationDiverged naming the first world that produced NaN, lost particles, or blew
    a sponge apart (see `diverged`; syncs the device)."""
    self._steps_since_check = 0
    out = self._diagnose()
    if out:
      raise SimulationDiverged(out[min(out)])

  @property
  def time(self) -> float:
    """Simulated time of world 0, s (`times()` for every world)."""
    return float(self.data.time.numpy()[0])

  def times(self) -> np.ndarray:
    """Simulated time of each world, s, (nworld,): worlds reset at different moments differ."""
    return self.data.time.numpy().astype(np.float64)

  def reset(self, mask=None, keyframe: Optional[Union[int, str]] = None):
    """Resets all worlds, or those where mask (nworld,) is True, to the initial state.

    keyframe: an MJCF keyframe (name or index) to start from instead of qpos0: bodies take its
    qpos, qvel, act, ctrl and mocap poses; each sponge is moved rigidly with its body (with the
    first body it is pinned to, if pinned), its pore water with it. Water blocks stay where they
    were loaded. With a keyframe the reset reads and writes host arrays (no CUDA graph).
    """
    if mask is None:
      mask = np.ones(self.nworld, dtype=bool)
      wmask = self.all_worlds
    else:
      mask = np.asarray(mask, dtype=bool)
      if mask.shape != (self.nworld,):
        raise ValueError(f"mask must have shape ({self.nworld},), got {mask.shape}")
      wmask = wp.array(mask, dtype=bool, device=self.device)
    key = None if keyframe is None else self._keyframe_id(keyframe)
    with wp.ScopedDevice(self.device):
      mjw.reset_data(self.model, self.data, reset=wmask)
      if self.water_model is not None:
        water_solver.reset(self.water_model, self.water_state, wmask)
        water_solver.publish(self.water_model, self.water_state)
      if self.sponge_model is not None:
        sponge_solver.reset(self.sponge_model, self.sponge_state, wmask)
      if key is not None:
        self._apply_keyframe(key, mask)
      mjw.kinematics(self.model, self.data)
      mjw.com_pos(self.model, self.data)
      if self.pores is not None:
        self._prime_saturation()
      wp.launch(_reset_health, dim=self.nworld, inputs=[wmask, self.health])

  def _keyframe_id(self, keyframe) -> int:
    mjm = self.mj_model
    if isinstance(keyframe, str):
      k = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_KEY, keyframe)
      if k < 0:
        names = [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_KEY, i) for i in range(mjm.nkey)]
        raise ValueError(f"{self.source}: no keyframe named '{keyframe}'; keyframes: {', '.join(n or '?' for n in names) or 'none'}")
      return k
    if not 0 <= int(keyframe) < mjm.nkey:
      raise ValueError(f"{self.source}: keyframe {keyframe} out of range (the model has {mjm.nkey})")
    return int(keyframe)

  def _apply_keyframe(self, key: int, mask: np.ndarray):
    mjm, d = self.mj_model, self.data
    ref, kd = mujoco.MjData(mjm), mujoco.MjData(mjm)
    mujoco.mj_kinematics(mjm, ref)
    mujoco.mj_resetDataKeyframe(mjm, kd, key)
    mujoco.mj_kinematics(mjm, kd)
    for field, value in (("qpos", kd.qpos), ("qvel", kd.qvel), ("act", kd.act), ("ctrl", kd.ctrl),
                         ("mocap_pos", kd.mocap_pos), ("mocap_quat", kd.mocap_quat)):
      arr = getattr(d, field)
      if arr.size == 0:
        continue
      a = arr.numpy().copy()
      a[mask] = np.asarray(value, dtype=a.dtype).reshape(a.shape[1:])
      arr.assign(a)
    if self.sponge_model is None:
      return
    for b in self.sponge_model.blocks:
      pins = b.config["pin"].split()
      bid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, pins[0] if pins else b.name)
      r0, rk = ref.xmat[bid].reshape(3, 3), kd.xmat[bid].reshape(3, 3)
      move = lambda x: (x - ref.xpos[bid]) @ r0 @ rk.T + kd.xpos[bid]
      view = self.sponges[b.name]
      x = view.positions()
      x[mask] = move(view.rest_positions()[0])
      view.set_positions(x)
      pores = self.fluids.get(f"{b.name}:pores")
      if pores is not None:
        start, stop = pores.block.start, pores.block.stop
        xw = pores.positions()
        xw[mask] = move(self.water_model.x0[start:stop])
        pores.set_positions(xw)
    if self.water_model is not None:
      water_solver.adopt(self.water_model, self.water_state)  # the sorted state, as the views now say

  # -- per-world materials --------------------------------------------------------------------

  def set_param(self, body: str, key: str, values):
    """Sets a material key of one sponge, or of the water, to one value or one per world.

    body: a sponge's body, or any fluid block's body (the water's material is shared by its
    blocks). key: one of `mjsponge.PER_WORLD_KEYS[plugin]`. values: a scalar (every world) or
    an array of shape (nworld,). Validated like the MJCF key; a value that the substep chosen at
    load cannot carry stably is refused. Keys that change counts or topology are refused too.
    The state is kept: call `reset` for a fresh start with the new values.
    """
    plugin, target = self._param_target(body)
    allowed = PER_WORLD_KEYS[plugin]
    spec = {k.name: k for k in PLUGIN_SPECS[plugin]}
    if key not in spec:
      raise ConfigError(self.source, body, key, f"unknown key for {plugin}; known keys: {', '.join(spec)}")
    if key not in allowed:
      raise ConfigError(
        self.source, body, key,
        f"cannot change after load (it sets particle or node counts, the grid or the initial state); "
        f"per-world keys of {plugin}: {', '.join(allowed)}",
      )
    vals = np.asarray(values, dtype=np.float64)
    if vals.ndim == 0:
      vals = vals.reshape(1)
    if vals.shape not in ((1,), (self.nworld,)):
      raise ValueError(f"{self.source}: body '{body}', key '{key}': give one value or {self.nworld} (one per world), got shape {vals.shape}")
    for v in vals:
      parse_config(plugin, {key: repr(float(v))}, self.source, body)  # the MJCF key's checks
    old = target[key]
    target[key] = vals.copy()
    try:
      self._check_substep(body, key)
    except ConfigError:
      target[key] = old
      raise
    with wp.ScopedDevice(self.device):
      self._apply_materials(plugin)
    self._graph = None  # the material arrays were replaced

  def _param_target(self, body: str):
    if self.sponge_model is not None:
      for i, b in enumerate(self.sponge_model.blocks):
        if b.name == body:
          return "mjsponge.sponge", self.sponge_model.values[i]
    if self.water_model is not None and any(b.name == body for b in self.water_model.blocks):
      return "mjsponge.fluid", self.water_model.values
    names = list(self.sponges) + [n for n in self.fluids if ":" not in n]
    raise ConfigError(self.source, body, None, f"no sponge or fluid block on this body; known: {', '.join(names) or 'none'}")

  def _check_substep(self, body: str, key: str):
    if self.water_model is not None:
      for name, bound in self._water_bounds().items():
        if bound < self.substep_dt * (1 - 1e-9):
          raise ConfigError(
            self.source, body, key,
            f"the {name} bound of the substep becomes {bound * 1e3:.4g} ms, below the {self.substep_dt * 1e3:.4g} ms "
            f"chosen at load; set this value in the MJCF instead (or lower the timestep)",
          )
    if self.sponge_model is not None:
      if self.water_model is None:
        bound = self.sponge_model.dt_max()
      else:  # sponges whose `solves` the scene fixes run softer by choice
        auto = [b.name for b in self.sponge_model.blocks if not b.config["solves"]]
        bound = min([self._sponge_bound_wet(n) for n in auto] or [math.inf])
      if bound < self.sponge_dt * (1 - 1e-9):
        raise ConfigError(
          self.source, body, key,
          f"a stress wave would cross a lattice spacing in fewer than {sponge_model.SWEEPS_PER_WAVE} sweeps ({bound * 1e3:.4g} ms < "
          f"the sponges' {self.sponge_dt * 1e3:.4g} ms solve chosen at load); set this value in the MJCF instead (or lower the timestep)",
        )

  def _apply_materials(self, plugin: str):
    wm, sm = self.water_model, self.sponge_model
    if plugin == "mjsponge.fluid":
      wm.material = water_model.material_array(wm.values, wm.spacing, wm.sound_speed, self.device)
    else:
      sponge_model.material_arrays(sm, self.device)
      if self.pores is None:
        sponge_model.set_inv_mass(sm, self.sponge_state)
    if self.pores is not None:
      self.pores.set_material(wm, sm, self.sponge_dt)

  # -- outputs --------------------------------------------------------------------------------

  def water_in_site(self, site: str) -> np.ndarray:
    """Mass of water (kg, (nworld,)) whose particles lie inside a box site's current box, for
    example the one `mjsponge.scene.add_bowl` puts inside a bowl."""
    mjm = self.mj_model
    sid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
      raise ValueError(f"{self.source}: no site named '{site}'")
    if mjm.site_type[sid] != mujoco.mjtGeom.mjGEOM_BOX:
      raise ValueError(f"{self.source}: site '{site}' is not a box")
    if self.water_model is None:
      return np.zeros(self.nworld)
    pos, rot = self.data.site_xpos.numpy()[:, sid], self.data.site_xmat.numpy()[:, sid].reshape(-1, 3, 3)
    half = mjm.site_size[sid]
    out = np.zeros(self.nworld)
    for view in self.fluids.values():
      local = np.einsum("wni,wij->wnj", view.positions() - pos[:, None], rot)
      out += np.all(np.abs(local) <= half, axis=2).sum(1) * view.particle_masses()
    return out

  def geom_wrench(self) -> np.ndarray:
    """The water's and the sponges' wrench on each geom in the last step, (nworld, ngeom, 6):
    force (N) and torque (N m) about the geom's body's centre of mass, averaged over the step;
    zero for geoms they do not touch (a finger pad's share of what its body feels). Summed over a
    body's geoms it is `body_wrench` (for bodies other than the world)."""
    out = np.zeros((self.nworld, self.mj_model.ngeom, 6))
    cs = self.colliders
    if cs.nposed:
      out[:, cs.geom_ids] = cs.colliders.impulse.numpy()[:, : cs.nposed] / self.timestep
    return out

  def body_wrench(self) -> np.ndarray:
    """Coupling wrench applied in the last step, (nworld, nbody, 6) [force N, torque N m] at body com."""
    return self.impulse.numpy() / self.timestep

  def render(self, camera=None, width: int = 640, height: int = 480, **kwargs) -> np.ndarray:
    """Images of every world, numpy (nworld, height, width, 3) uint8: see `mjsponge.render.render`."""
    from .render.renderer import render  # pylint: disable=import-outside-toplevel

    return render(self, camera, width, height, **kwargs)


# keys that `Simulation.set_param` changes per world, by plugin
PER_WORLD_KEYS = {"mjsponge.sponge": sponge_model.MATERIAL_KEYS, "mjsponge.fluid": water_model.MATERIAL_KEYS}


def load(scene: Union[str, "os.PathLike", mujoco.MjSpec], nworld: int = 1, device=None, **kwargs) -> Simulation:
  """Loads a scene with mjsponge plugin instances.

  Args:
    scene: path to an MJCF file, the XML text itself, or a `mujoco.MjSpec` (left untouched).
    nworld: number of worlds simulated in parallel.
    device: Warp device ("cpu", "cuda", "cuda:1"); None picks CUDA if present, else CPU.
    **kwargs: nconmax, njmax passed to mujoco_warp.make_data.
  """
  return Simulation(scene, nworld=nworld, device=device, **kwargs)
