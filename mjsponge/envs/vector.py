"""The vector environment: the `nworld` worlds of one `Simulation` as a `gymnasium.vector.VectorEnv`.

One env step (the control period) is: the actions into the controller's targets (one launch),
one controller tick, `decimation` MuJoCo steps, the sponge's pose and water, and the observation,
reward and termination of every world (one launch). On a CUDA device the whole sequence is one
CUDA graph. Then the host reads which worlds are done and resets those (autoreset, SAME_STEP:
the observation returned for a finished world is the first one of its next episode, the last one
of the finished episode is in `info["final_obs"]`).
"""

from __future__ import annotations

import time
from typing import Optional, Sequence, Union

import gymnasium as gym
import mujoco
import mujoco_warp as mjw
import numpy as np
import warp as wp
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .. import divergence, stepper
from ..couplings.pores import WaterInTets
from ..robots import ArmController, SpongePoseEstimator
from ..simulation import Simulation
from ..water import model as water_model
from . import kernels
from .tasks import TASKS, Task

BACKENDS = ("numpy", "torch")
BURST = 3.0  # a sponge whose extent grows past this many times its largest rest extent diverged
RANDOMIZE = ("reset", "init", "off")


def _task(task: Union[str, Task]) -> Task:
  if isinstance(task, Task):
    return task
  name = task.split("/")[-1]
  if name not in TASKS:
    raise ValueError(f"unknown task '{task}'; tasks: {', '.join('mjsponge/' + t for t in TASKS)}")
  return TASKS[name]


class SpongeVectorEnv(VectorEnv):
  """A task over `num_envs` worlds of one Simulation.

  Args:
    task: "Lift-v0", "Squeeze-v0", "Wipe-v0", "Wring-v0" (or with the "mjsponge/" prefix), or a Task.
    num_envs: worlds (the Simulation's nworld).
    device: Warp device ("cpu", "cuda", ...; None: CUDA if present).
    array_backend: "numpy" (host copies) or "torch" (tensors on the simulation's device that alias
      the env's device buffers: zero copy, overwritten by the next step or reset; clone to keep).
    randomize: "reset" draws each world's material (the task's ranges) at every reset of that world,
      "init" only at explicit `reset()` calls (autoresets keep it: no graph recapture), "off" keeps
      the scene's values.
    max_episode_steps, decimation: override the task's episode length (env steps) and its control
      period (MuJoCo steps per env step).
    yaw: the gantry tasks' action gets a yaw rate (5 values instead of 4).
    scene: keyword options of the task's scene builder (e.g. spacing=0.02 for a coarse sponge).
    autoreset: reset finished worlds inside `step` (SAME_STEP); False leaves them as they are
      (the metadata's mode is then DISABLED: reset them with `reset(options={"reset_mask": ...})`).
    render_mode: None or "rgb_array" (`render()` gives (num_envs, height, width, 3) uint8).
    camera, width, height: what `render()` shows.
  """

  metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP}

  def __init__(
    self,
    task: Union[str, Task] = "Lift-v0",
    num_envs: int = 1,
    device=None,
    array_backend: str = "numpy",
    randomize: str = "reset",
    max_episode_steps: Optional[int] = None,
    decimation: Optional[int] = None,
    yaw: bool = False,
    scene: Optional[dict] = None,
    autoreset: bool = True,
    render_mode: Optional[str] = None,
    camera="task",
    width: int = 320,
    height: int = 240,
  ):
    if array_backend not in BACKENDS:
      raise ValueError(f"array_backend must be one of {BACKENDS}, got {array_backend!r}")
    if randomize not in RANDOMIZE:
      raise ValueError(f"randomize must be one of {RANDOMIZE}, got {randomize!r}")
    if render_mode not in (None, "rgb_array"):
      raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    self.task = t = _task(task)
    self.num_envs = int(num_envs)
    self.array_backend, self.randomize, self.render_mode = array_backend, randomize, render_mode
    self.camera, self.width, self.height = camera, int(width), int(height)
    self.decimation = int(decimation or t.decimation)
    self.max_episode_steps = int(max_episode_steps or t.max_episode_steps)
    self.sim = sim = Simulation(t.build(**(scene or {})), nworld=self.num_envs, device=device)
    self.device = sim.device
    self.autoreset = bool(autoreset)
    self.metadata = dict(self.metadata, render_fps=1.0 / (self.decimation * sim.timestep),
                         autoreset_mode=AutoresetMode.SAME_STEP if self.autoreset else AutoresetMode.DISABLED)
    mjm = sim.mj_model
    if t.control == "cartesian":
      self.arm = ArmController(sim, site=t.site, gripper_actuator=t.gripper, decimation=self.decimation)
      self.yaw_index = self.arm.joint_names.index("gantry_yaw") if yaw else -1
      nact = 5 if yaw else 4
    else:
      self.arm = ArmController(sim, site=None, arm_joints=list(t.joints), decimation=self.decimation)
      self.yaw_index = -1
      nact = len(t.joints)
    self.nact = nact
    view = sim.sponges[t.sponge]
    self._pose = SpongePoseEstimator(sim, t.sponge)
    rest = view.rest_positions()[0]
    self._burst = float(BURST * np.ptp(rest, axis=0).max())
    grip = [mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in t.grip_actuators]
    tcp = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_SITE, t.obs_site)
    narm = self.arm.model.narm
    self.nobs = 2 * narm + len(grip) + 17 + len(t.goal)
    dev, nw = self.device, self.num_envs
    arr = lambda v, dtype: wp.array(np.asarray(v), dtype=dtype, device=dev)
    self._grip, self._tcp = arr(grip, int), tcp
    self._goal = arr(np.asarray(t.goal or (0.0,), np.float32), float)
    block = view.block
    self._sponge_block = (block.start, block.stop)
    self._inside = None if sim.water_model is None else WaterInTets(sim, block)
    self._pmass = wp.zeros(nw, dtype=float, device=dev)
    self._bowl_site = -1
    if t.bowl_site is not None:
      self._bowl_site = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_SITE, t.bowl_site)
      self._bowl_half = wp.vec3(*mjm.site_size[self._bowl_site])
    self._joint_step = arr(np.asarray(t.joint_step or (0.0,), np.float32), float)
    lo, hi = t.workspace or ((0.0,) * 3, (0.0,) * 3)
    self._lo, self._hi = wp.vec3(*lo), wp.vec3(*hi)
    z = lambda dtype, shape=nw: wp.zeros(shape, dtype=dtype, device=dev)
    self._action = z(float, (nw, nact))
    self._obs = z(float, (nw, self.nobs))
    self._reward, self._terminated, self._truncated, self._diverged = z(float), z(bool), z(bool), z(bool)
    self._progress, self._start_z, self._ep_step, self._ep_return = z(float), z(float), z(int), z(float)
    self._absorbed, self._mean_sat, self._bowl = z(float), z(float), z(float)
    self._mask = z(bool)
    self._graph = None
    self.use_graph = True  # on CUDA, replay the env step as one CUDA graph (False: launch eagerly)

    self.single_action_space = gym.spaces.Box(-1.0, 1.0, (nact,), np.float32)
    self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (self.nobs,), np.float32)
    self.action_space = batch_space(self.single_action_space, nw)
    self.observation_space = batch_space(self.single_observation_space, nw)
    self._rngs = [np.random.default_rng() for _ in range(nw)]
    self.params = {(r.body, r.key): self._scene_value(r) for r in t.ranges}
    self._t0 = np.zeros(nw)
    self._materials()

  # -- materials ------------------------------------------------------------------------------

  def _scene_value(self, r) -> np.ndarray:
    sim = self.sim
    if r.body in sim.sponges:
      v = sim.sponge_model.values[list(sim.sponges).index(r.body)][r.key]
    else:
      v = sim.water_model.values[r.key]
    return np.broadcast_to(np.asarray(v, np.float64), (self.num_envs,)).copy()

  def _draw(self, mask: np.ndarray):
    """New materials for the worlds in mask, each from its own generator, then into the simulation."""
    if self.randomize == "off" or not mask.any():
      return
    for r in self.task.ranges:
      v = self.params[(r.body, r.key)]
      for w in np.flatnonzero(mask):
        v[w] = self._rngs[w].uniform(r.lo, r.hi)
      self.sim.set_param(r.body, r.key, v)
    self._materials()
    self._graph = None  # set_param replaced the material arrays

  def _materials(self):
    """The per-world particle mass that the absorbed and bowl water kernels read."""
    sim, nw = self.sim, self.num_envs
    pm = np.zeros(nw) if sim.water_model is None else water_model.particle_mass(sim.water_model, nw)
    self._pmass.assign(np.asarray(pm, np.float32))

  # -- the device step ------------------------------------------------------------------------

  def _apply_actions(self):
    arm, st = self.arm, self.arm.state
    if self.task.control == "cartesian":
      g = arm.gripper.state
      wp.launch(kernels._cartesian_action, dim=self.num_envs,
                inputs=[self._action, self._lo, self._hi, self.task.step, self.yaw_index, self.task.yaw_step, np.pi,
                        self.task.width_max],
                outputs=[st.pos_target, st.q_target, st.mode, g.width_cmd, g.mode], device=self.device)
    else:
      wp.launch(kernels._joint_action, dim=(self.num_envs, arm.model.narm),
                inputs=[self._action, self._joint_step, arm.model.qrange], outputs=[st.q_target, st.mode], device=self.device)
      if self.task.grip_width is not None:
        wp.launch(kernels._hold_ctrl, dim=(self.num_envs, self._grip.shape[0]), inputs=[self._grip, float(self.task.grip_width)],
                  outputs=[self.sim.data.ctrl], device=self.device)

  def _observe(self, reset_only: int):
    sim, t, dev, nw = self.sim, self.task, self.device, self.num_envs
    # poses and actuator lengths of the state reached, not of the last step1 (pure functions of
    # qpos: the next step1 computes the same values)
    mjw.kinematics(sim.model, sim.data)
    mjw.com_pos(sim.model, sim.data)
    mjw.tendon(sim.model, sim.data)
    mjw.transmission(sim.model, sim.data)
    p = self._pose.update()
    if sim.water_model is not None:
      start, stop = self._sponge_block
      self._absorbed.zero_()
      self._inside.launch(self._absorbed, self._pmass)
      wp.launch(kernels._mean_saturation, dim=nw, inputs=[sim.sponge_model.nnode, start, stop, sim.pores.nodes.inside],
                outputs=[self._mean_sat], device=dev)
      if self._bowl_site >= 0:
        wp.launch(kernels._water_in_box, dim=nw,
                  inputs=[sim.water_model.n, self._bowl_site, self._bowl_half, self._pmass, sim.data.site_xpos, sim.data.site_xmat,
                          sim.water_state.x_ordered],
                  outputs=[self._bowl], device=dev)
    am, h = self.arm.model, sim.health
    wp.launch(
      kernels._observe, dim=nw,
      inputs=[t.kind, am.narm, am.qposadr, am.dofadr, len(t.grip_actuators), self._grip, self._tcp, self._goal, len(t.goal),
              self.max_episode_steps, self._burst, t.floor_z, t.w_progress, t.w_reach, t.w_action,
              sim.data.qpos, sim.data.qvel, sim.data.actuator_length, sim.data.site_xpos, h.nan_step, h.escape_step, h.speed_step,
              p.centroid, p.velocity, p.extent, self._absorbed, self._mean_sat, self._bowl, self._action, self.nact,
              self._mask, reset_only],
      outputs=[self._start_z, self._progress, self._ep_step, self._ep_return,
               self._obs, self._reward, self._terminated, self._truncated, self._diverged],
      device=dev,
    )

  def _device_step(self):
    self._apply_actions()
    self.arm.update()
    for _ in range(self.decimation):
      stepper.step(self.sim)
    sim = self.sim
    if sim.speed_check is not None:
      # the device half of `sim.diverged()` (its deformation-speed test), once per env step; the
      # host half (each sponge's enclosed volume) would sync every step: the extent test stands in
      divergence.measure(sim.speed_check, sim.sponge_model, sim.sponge_state, sim.colliders, sim.poses[0], sim.health)
    self._observe(0)

  def _run_step(self):
    with wp.ScopedDevice(self.device):
      if not (self.device.is_cuda and self.use_graph):
        self._device_step()
        return
      if self._graph is None:
        self._device_step()  # the first run loads the modules; the next one is captured
        with wp.ScopedCapture(device=self.device) as cap:
          self._device_step()
        self._graph = cap.graph
        return
      wp.capture_launch(self._graph)

  # -- gymnasium API ---------------------------------------------------------------------------

  def _out(self, arr: wp.array):
    if self.array_backend == "torch":
      return wp.to_torch(arr)
    return arr.numpy().copy()

  def reset(self, *, seed: Optional[Union[int, Sequence[Optional[int]]]] = None, options: Optional[dict] = None):
    """Resets every world (or those of `options["reset_mask"]`, (num_envs,) bool).

    seed: an int (world w gets seed + w), a list of one seed (or None) per world, or None.
    Each world's generator draws its materials; a seed restarts it. Returns (obs, info).
    """
    nw = self.num_envs
    if seed is not None:
      seeds = [seed + w for w in range(nw)] if isinstance(seed, (int, np.integer)) else list(seed)
      if len(seeds) != nw:
        raise ValueError(f"give one seed per world ({nw}), got {len(seeds)}")
      for w, s in enumerate(seeds):
        if s is not None:
          self._rngs[w] = np.random.default_rng(int(s))
      first = seeds[0] if seeds[0] is not None else None
      self._np_random, self._np_random_seed = gym.utils.seeding.np_random(first)
      self.action_space.seed(first)
    mask = np.ones(nw, dtype=bool)
    if options and options.get("reset_mask") is not None:
      mask = np.asarray(options["reset_mask"], dtype=bool)
      if mask.shape != (nw,):
        raise ValueError(f"reset_mask must have shape ({nw},), got {mask.shape}")
    self._reset_worlds(mask, draw=self.randomize != "off")
    return self._out(self._obs), {}

  def _reset_worlds(self, mask: np.ndarray, draw: bool):
    if draw:
      self._draw(mask)
    sim = self.sim
    self._mask.assign(mask)
    sim.reset(mask, keyframe=self.task.keyframe)
    self.arm.reset(self._mask)
    with wp.ScopedDevice(self.device):
      d = sim.data
      wp.launch(kernels._clear_bias, dim=d.qfrc_bias.shape, inputs=[self._mask], outputs=[d.qfrc_bias, d.qfrc_gravcomp])
      self._observe(1)
    self._t0[mask] = time.perf_counter()

  def step(self, actions):
    """Steps every world one control period; finished worlds are reset (SAME_STEP autoreset).

    Returns (obs, reward, terminated, truncated, info). info has, for the worlds that finished
    (each with its boolean mask "_<key>"): "final_obs" (num_envs, nobs), "episode" {"r": return,
    "l": length in env steps, "t": wall time, s} as gymnasium's RecordEpisodeStatistics gives,
    and "diverged" (num_envs,) bool, True where the world diverged (it is terminated and reset).
    """
    if type(actions).__module__.split(".")[0] == "torch":
      src = wp.from_torch(actions.detach().to(dtype=__import__("torch").float32).contiguous())
      wp.copy(self._action, src)
    else:
      a = np.asarray(actions, dtype=np.float32)
      if a.shape != (self.num_envs, self.nact):
        raise ValueError(f"actions must have shape ({self.num_envs}, {self.nact}), got {a.shape}")
      self._action.assign(a)
    self._run_step()
    term, trunc = self._terminated.numpy().copy(), self._truncated.numpy().copy()
    reward = self._reward
    done = term | trunc
    info = {}
    if self.array_backend == "torch":
      reward, terminated, truncated = (wp.to_torch(a).clone() for a in (self._reward, self._terminated, self._truncated))
    else:
      reward, terminated, truncated = self._reward.numpy().copy(), term, trunc
    if done.any() and self.autoreset:
      final = self._obs.numpy().copy()
      diverged = self._diverged.numpy().copy()
      final[~np.isfinite(final)] = 0.0
      now = time.perf_counter()
      info["final_obs"] = final if self.array_backend == "numpy" else wp.to_torch(wp.array(final, device=self.device))
      info["_final_obs"] = done.copy()
      info["episode"] = {"r": np.where(done, self._ep_return.numpy(), 0.0).astype(np.float32),
                         "l": np.where(done, self._ep_step.numpy(), 0).astype(np.int32),
                         "t": np.where(done, np.round(now - self._t0, 6), 0.0)}
      info["_episode"] = done.copy()
      info["diverged"] = diverged & done
      info["_diverged"] = done.copy()
      self._reset_worlds(done, draw=self.randomize == "reset")
    return self._out(self._obs), reward, terminated, truncated, info

  def render(self):
    """Images of every world, (num_envs, height, width, 3) uint8 (render_mode "rgb_array")."""
    if self.render_mode is None:
      gym.logger.warn("render() without render_mode: make the env with render_mode='rgb_array'")
      return None
    return self.sim.render(self.camera, self.width, self.height)

  def close(self, **kwargs):
    self._graph = None
    super().close(**kwargs)

  # -- readings for tests and tools -----------------------------------------------------------

  def water_state(self) -> dict:
    """Host copies of the sponge's water readings: absorbed (kg), mean saturation, bowl water (kg)."""
    return {"absorbed": self._absorbed.numpy().copy(), "mean_saturation": self._mean_sat.numpy().copy(),
            "bowl": self._bowl.numpy().copy()}
