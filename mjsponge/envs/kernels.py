"""The environments' device side: actions into controller targets, observations, rewards and
terminations, all batched over worlds (one thread per world) so that one env step is a fixed
sequence of launches (captured as one CUDA graph on a GPU).

Observation layout (float32, per world; the task adds `nextra` goal values at the end):
  q (narm)          controlled joint positions, m or rad
  qd (narm)         their velocities
  width (ngrip)     gripper pad gaps, m
  tcp (3)           the controlled site (or the first gripper site), m
  centroid (3)      sponge node centroid, m
  rel (3)           centroid - tcp, m
  extent (3)        sponge extent along its principal axes, m
  vel (3)           sponge mean node velocity, m/s
  water (2)         absorbed water, g (`couplings.pores.WaterInTets`); mean pore saturation
  goal (nextra)     task goal (e.g. the bowl's or the puddle's centre, m) and task readings
"""

from __future__ import annotations

import warp as wp

from ..types import INT_MAX

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

# task kinds (the reward branch of `_observe`)
LIFT = 0
SQUEEZE = 1
WIPE = 2
WRING = 3


@wp.kernel
def _cartesian_action(
  # In:
  action_in: wp.array2d(dtype=float),
  lo: wp.vec3,
  hi: wp.vec3,
  step: float,
  yaw_index: int,
  yaw_step: float,
  yaw_range: float,
  width_max: float,
  # State in/out:
  pos_target_out: wp.array(dtype=wp.vec3),
  q_target_out: wp.array2d(dtype=float),
  mode_out: wp.array(dtype=int),
  width_cmd_out: wp.array(dtype=float),
  grip_mode_out: wp.array(dtype=int),
):
  """[dx dy dz (dyaw) width] in [-1, 1] -> TCP target (moved by step * a, kept in the workspace
  box), yaw joint target, gripper width (a = -1 closed, +1 fully open)."""
  w = wp.tid()
  a0 = wp.clamp(action_in[w, 0], -1.0, 1.0)
  a1 = wp.clamp(action_in[w, 1], -1.0, 1.0)
  a2 = wp.clamp(action_in[w, 2], -1.0, 1.0)
  p = pos_target_out[w] + step * wp.vec3(a0, a1, a2)
  pos_target_out[w] = wp.min(wp.max(p, lo), hi)
  mode_out[w] = 1  # MODE_POSITION
  k = 3
  if yaw_index >= 0:
    y = q_target_out[w, yaw_index] + yaw_step * wp.clamp(action_in[w, 3], -1.0, 1.0)
    q_target_out[w, yaw_index] = wp.clamp(y, -yaw_range, yaw_range)
    k = 4
  width_cmd_out[w] = 0.5 * (wp.clamp(action_in[w, k], -1.0, 1.0) + 1.0) * width_max
  grip_mode_out[w] = 0  # GRIP_WIDTH


@wp.kernel
def _joint_action(
  # In:
  action_in: wp.array2d(dtype=float),
  step: wp.array(dtype=float),
  qrange: wp.array(dtype=wp.vec2),
  # State in/out:
  q_target_out: wp.array2d(dtype=float),
  mode_out: wp.array(dtype=int),
):
  """Joint target deltas: q_target += step * a, kept in the joint ranges."""
  w, i = wp.tid()
  q = q_target_out[w, i] + step[i] * wp.clamp(action_in[w, i], -1.0, 1.0)
  r = qrange[i]
  q_target_out[w, i] = wp.clamp(q, r[0], r[1])
  if i == 0:
    mode_out[w] = 0  # MODE_JOINT


@wp.kernel
def _hold_ctrl(
  # Model:
  actuator: wp.array(dtype=int),
  value: float,
  # Data out:
  ctrl_out: wp.array2d(dtype=float),
):
  """ctrl of the given actuators := value in every world (grippers held at one width)."""
  w, i = wp.tid()
  ctrl_out[w, actuator[i]] = value


@wp.kernel
def _mean_saturation(
  nnode: int,
  start: int,
  stop: int,
  saturation_in: wp.array(dtype=float),  # (nworld * nnode,)
  mean_sat_out: wp.array(dtype=float),
):
  """The mean pore saturation of one sponge's nodes [start, stop)."""
  w = wp.tid()
  s = float(0.0)
  for i in range(start, stop):
    s += saturation_in[w * nnode + i]
  mean_sat_out[w] = s / float(stop - start)


@wp.kernel
def _water_in_box(
  # Model:
  n: int,
  site: int,
  half: wp.vec3,
  particle_mass: wp.array(dtype=float),
  # Data in:
  site_xpos_in: wp.array2d(dtype=wp.vec3),
  site_xmat_in: wp.array2d(dtype=wp.mat33),
  # In:
  x_in: wp.array(dtype=wp.vec3),
  # Out:
  mass_out: wp.array(dtype=float),
):
  """Mass of the water particles inside a box site (the device side of `Simulation.water_in_site`)."""
  w = wp.tid()
  c = site_xpos_in[w, site]
  r = site_xmat_in[w, site]
  count = int(0)
  for i in range(n):
    p = wp.transpose(r) * (x_in[w * n + i] - c)
    if wp.abs(p[0]) <= half[0] and wp.abs(p[1]) <= half[1] and wp.abs(p[2]) <= half[2]:
      count += 1
  mass_out[w] = float(count) * particle_mass[w]


@wp.kernel
def _clear_bias(mask_in: wp.array(dtype=bool), qfrc_bias_out: wp.array2d(dtype=float), qfrc_gravcomp_out: wp.array2d(dtype=float)):
  """The last step's bias forces of reset worlds, which `mjw.reset_data` keeps and the controller's
  feed-forward would read at the episode's first tick: zero (no feed-forward on that tick)."""
  w, i = wp.tid()
  if mask_in[w]:
    qfrc_bias_out[w, i] = 0.0
    qfrc_gravcomp_out[w, i] = 0.0


@wp.func
def _finite(v: float) -> bool:
  return wp.isfinite(v) and wp.abs(v) < 1.0e6


@wp.kernel
def _observe(
  # Model:
  kind: int,
  narm: int,
  qposadr: wp.array(dtype=int),
  dofadr: wp.array(dtype=int),
  ngrip: int,
  grip_actuator: wp.array(dtype=int),
  tcp_site: int,
  goal: wp.array(dtype=float),
  nextra: int,
  max_steps: int,
  burst_extent: float,
  floor_z: float,
  w_progress: float,
  w_reach: float,
  w_action: float,
  # Data in:
  qpos_in: wp.array2d(dtype=float),
  qvel_in: wp.array2d(dtype=float),
  actuator_length_in: wp.array2d(dtype=float),
  site_xpos_in: wp.array2d(dtype=wp.vec3),
  nan_step_in: wp.array(dtype=int),
  escape_step_in: wp.array(dtype=int),
  speed_step_in: wp.array(dtype=int),
  # In:
  centroid_in: wp.array(dtype=wp.vec3),
  velocity_in: wp.array(dtype=wp.vec3),
  extent_in: wp.array(dtype=wp.vec3),
  absorbed_in: wp.array(dtype=float),
  mean_sat_in: wp.array(dtype=float),
  bowl_in: wp.array(dtype=float),
  action_in: wp.array2d(dtype=float),
  nact: int,
  reset_in: wp.array(dtype=bool),
  reset_only: int,
  # State in/out:
  start_z_out: wp.array(dtype=float),
  progress_out: wp.array(dtype=float),
  ep_step_out: wp.array(dtype=int),
  ep_return_out: wp.array(dtype=float),
  # Out:
  obs_out: wp.array2d(dtype=float),
  reward_out: wp.array(dtype=float),
  terminated_out: wp.array(dtype=bool),
  truncated_out: wp.array(dtype=bool),
  diverged_out: wp.array(dtype=bool),
):
  """Observation, reward, termination and truncation of every world after a control period.

  With reset_only, only the observation of the worlds in reset_in is written, as the first of an
  episode (progress, step and return counters restart).
  """
  w = wp.tid()
  if reset_only != 0 and not reset_in[w]:
    return
  fresh = reset_only != 0
  k = int(0)
  ok = bool(True)
  for i in range(narm):
    v = qpos_in[w, qposadr[i]]
    obs_out[w, k] = v
    ok = ok and _finite(v)
    k += 1
  for i in range(narm):
    v = qvel_in[w, dofadr[i]]
    obs_out[w, k] = v
    ok = ok and _finite(v)
    k += 1
  for g in range(ngrip):
    obs_out[w, k] = actuator_length_in[w, grip_actuator[g]]
    k += 1
  tcp = site_xpos_in[w, tcp_site]
  c = centroid_in[w]
  rel = c - tcp
  e = extent_in[w]
  vel = velocity_in[w]
  for j in range(3):
    obs_out[w, k + j] = tcp[j]
    obs_out[w, k + 3 + j] = c[j]
    obs_out[w, k + 6 + j] = rel[j]
    obs_out[w, k + 9 + j] = e[j]
    obs_out[w, k + 12 + j] = vel[j]
    ok = ok and _finite(c[j]) and _finite(vel[j]) and _finite(e[j])
  k += 15
  absorbed = absorbed_in[w]
  obs_out[w, k] = 1.0e3 * absorbed  # g
  obs_out[w, k + 1] = mean_sat_in[w]
  k += 2
  for j in range(nextra):
    obs_out[w, k + j] = goal[j]
  if kind == SQUEEZE:
    obs_out[w, k + nextra - 1] = 1.0e3 * bowl_in[w]  # the goal's last slot: water in the bowl, g

  # a world that produced NaN, lost water out of the domain or blew its sponge apart (its nodes
  # deform faster than the scene explains, or it grew too large) diverged
  bad = (not ok) or nan_step_in[w] != INT_MAX or escape_step_in[w] != INT_MAX or speed_step_in[w] != INT_MAX
  bad = bad or wp.max(e[0], wp.max(e[1], e[2])) > burst_extent

  # progress: what the task's main reward term pays the increase of (per step)
  p = float(0.0)
  if kind == LIFT:
    p = wp.clamp(c[2] - start_z_out[w], 0.0, 0.1) * 10.0  # 0..1 over 10 cm of lift
  elif kind == SQUEEZE:
    p = 1.0e3 * bowl_in[w]  # g in the bowl
  elif kind == WIPE:
    p = 1.0e3 * absorbed  # g absorbed
  elif kind == WRING:
    p = -1.0e3 * absorbed  # g wrung out
  if fresh:
    if kind == LIFT:
      start_z_out[w] = c[2]
      p = 0.0
    progress_out[w] = p
    ep_step_out[w] = 0
    ep_return_out[w] = 0.0
    return  # the finished step's reward and flags stay readable until the next step

  # shaping: bring the TCP to the sponge (Lift), or the sponge over the goal (Squeeze, Wipe)
  d = float(0.0)
  if kind == LIFT:
    d = wp.length(rel)
  elif kind == SQUEEZE or kind == WIPE:
    d = wp.length(wp.vec3(c[0] - goal[0], c[1] - goal[1], 0.0))
  a2 = float(0.0)
  for j in range(nact):
    a2 += action_in[w, j] * action_in[w, j]
  r = w_progress * (p - progress_out[w]) + w_reach * (1.0 - wp.tanh(10.0 * d)) - w_action * a2
  progress_out[w] = p
  term = bad
  if kind == LIFT and c[2] < floor_z:
    term = True  # the sponge fell off the table
  if bad:
    r = 0.0
  n = ep_step_out[w] + 1
  ep_step_out[w] = n
  ep_return_out[w] = ep_return_out[w] + r
  reward_out[w] = r
  terminated_out[w] = term
  truncated_out[w] = (not term) and n >= max_steps
  diverged_out[w] = bad
