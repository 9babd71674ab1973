"""Batched robot controllers on the simulation's device: joint position targets, Cartesian
end-effector targets by damped least squares, and a parallel gripper (by width, or closing until
its pads squeeze a sponge with a given force).

Every control tick is a fixed sequence of Warp launches over (nworld, ...) with preallocated
arrays: no host copy, no allocation, no per-world Python loop, so `ArmController.update` can be
captured in a CUDA graph (`ArmController.step` does so on a CUDA device) and driven from RL code
that writes its targets into the controller's device arrays.

Units are SI: m, rad, N, N m, s. Quaternions are MuJoCo's (w, x, y, z).

Gravity. The arms' own weight is compensated in the models, not here: `panda_gripper.xml` sets
`gravcomp="1"` on its links and `actuatorgravcomp="true"` on its joints, so MuJoCo adds the links'
gravity to the joint actuators' force (it counts against their torque limits, as on the real arm);
the gantry's carriages have `gravcomp="1"` as a passive force. What the model leaves to the servos
(the hand and whatever it holds, Coriolis forces) would make a position servo sag by
`force / kp`; with `feedforward=True` each position command is offset by exactly that,
`(qfrc_bias - qfrc_gravcomp) / kp`, from the last step's dynamics. Loads MuJoCo's bias does not
know (a held object, contact and sponge forces) still bend the servos by load / kp: the Cartesian
loop removes that too with `predict=False` (see ArmController).
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import mujoco
import mujoco_warp as mjw
import numpy as np
import warp as wp

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

# per-world control modes of the arm
MODE_JOINT = 0  # hold the joint targets q_target
MODE_POSITION = 1  # Cartesian: site position
MODE_POSE = 2  # Cartesian: site position and orientation

# per-world modes of the gripper
GRIP_WIDTH = 0  # servo to width_cmd
GRIP_FORCE = 1  # close at `speed` until the pads squeeze with `force`, then hold that width

_BIG = 1.0e10
_ARM_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


# -- the arm ------------------------------------------------------------------------------------


@dataclasses.dataclass
class ArmModel:
  """What does not change while controlling an arm (device arrays unless noted).

  Attributes:
    narm: number of controlled joints (host int).
    jnt: (narm,) int, MuJoCo joint ids.
    qposadr, dofadr: (narm,) int, each joint's qpos and dof address.
    actuator: (narm,) int, the position actuator driving each joint.
    kp: (narm,) float, each actuator's position gain (N m/rad on hinges, N/m on slides).
    ctrlrange: (narm,) vec2, each actuator's ctrl range (+-1e10 where unlimited).
    qrange: (narm,) vec2, each joint's range (+-1e10 where unlimited); targets are clamped to it.
    site: the controlled site's id (host int; -1: none, joint control only).
    site_body: (nworld,) int, the site's body, repeated per world (what `mujoco_warp.jac` takes).
    actuator_gravcomp: (narm,) numpy bool: the joint has `actuatorgravcomp` (the model adds the
      gravity of its gravcomp bodies to the actuator force).
  """

  narm: int
  jnt: wp.array
  qposadr: wp.array
  dofadr: wp.array
  actuator: wp.array
  kp: wp.array
  ctrlrange: wp.array
  qrange: wp.array
  site: int
  site_body: wp.array
  actuator_gravcomp: np.ndarray


@dataclasses.dataclass
class ArmState:
  """Targets and diagnostics of an arm in every world (device arrays).

  Attributes:
    mode: (nworld,) int, MODE_JOINT, MODE_POSITION or MODE_POSE.
    q_target: (nworld, narm) float, joint targets (rad or m); written by the Cartesian loop.
    q_rest: (nworld, narm) float, the posture the redundant joints are drawn to (posture_gain).
    pos_target: (nworld,) vec3, site position target, m (world frame).
    quat_target: (nworld,) vec4, site orientation target, MuJoCo quaternion (w, x, y, z).
    speed: (nworld,) vec2, the site's commanded speed limits (m/s, rad/s): the task error is
      clamped to speed * dt_ctrl per tick.
    pos_error: (nworld,) float, distance from the site to its target at the last tick (or
      `set_target`), m.
    rot_error: (nworld,) float, angle from the site's orientation to its target, rad (MODE_POSE;
      0 otherwise).
    site_pos: (nworld,) vec3, the site's position at the last tick (scratch for the Jacobian).
    jacp, jacr: (nworld, 3, nv) float, the site's translational and rotational Jacobians.
  """

  mode: wp.array
  q_target: wp.array
  q_rest: wp.array
  pos_target: wp.array
  quat_target: wp.array
  speed: wp.array
  pos_error: wp.array
  rot_error: wp.array
  site_pos: wp.array
  jacp: wp.array
  jacr: wp.array


@wp.kernel
def _arm_sync(
  # Model:
  qposadr: wp.array(dtype=int),
  site: int,
  # Data in:
  qpos_in: wp.array2d(dtype=float),
  site_xpos_in: wp.array2d(dtype=wp.vec3),
  site_xmat_in: wp.array2d(dtype=wp.mat33),
  # In:
  mask_in: wp.array(dtype=bool),
  # State out:
  mode_out: wp.array(dtype=int),
  q_target_out: wp.array2d(dtype=float),
  q_rest_out: wp.array2d(dtype=float),
  pos_target_out: wp.array(dtype=wp.vec3),
  quat_target_out: wp.array(dtype=wp.vec4),
):
  """Targets := the current state (hold still), in masked worlds."""
  worldid, i = wp.tid()
  if not mask_in[worldid]:
    return
  q = qpos_in[worldid, qposadr[i]]
  q_target_out[worldid, i] = q
  q_rest_out[worldid, i] = q
  if i == 0:
    mode_out[worldid] = MODE_JOINT
    if site >= 0:
      pos_target_out[worldid] = site_xpos_in[worldid, site]
      r = wp.quat_from_matrix(site_xmat_in[worldid, site])  # warp: (x, y, z, w)
      quat_target_out[worldid] = wp.vec4(r[3], r[0], r[1], r[2])


@wp.kernel
def _site_point(
  site: int,
  # Data in:
  site_xpos_in: wp.array2d(dtype=wp.vec3),
  # Out:
  point_out: wp.array(dtype=wp.vec3),
):
  worldid = wp.tid()
  point_out[worldid] = site_xpos_in[worldid, site]


@wp.func
def _rotation_error(q_target: wp.vec4, xmat: wp.mat33) -> wp.vec3:
  """World-frame rotation vector taking the orientation xmat to q_target (MuJoCo order)."""
  c = wp.quat_from_matrix(xmat)
  t = wp.quat(q_target[1], q_target[2], q_target[3], q_target[0])
  n = wp.length(t)
  if n < 1.0e-9:
    return wp.vec3(0.0)
  t = t / n
  e = t * wp.quat_inverse(c)
  if e[3] < 0.0:
    e = -e
  v = wp.vec3(e[0], e[1], e[2])
  s = wp.length(v)
  if s < 1.0e-9:
    return 2.0 * v
  return (2.0 * wp.atan2(s, e[3]) / s) * v


@wp.kernel
def _target_error(
  site: int,
  # Data in:
  site_xpos_in: wp.array2d(dtype=wp.vec3),
  site_xmat_in: wp.array2d(dtype=wp.mat33),
  # In:
  mask_in: wp.array(dtype=bool),
  # State in:
  mode_in: wp.array(dtype=int),
  pos_target_in: wp.array(dtype=wp.vec3),
  quat_target_in: wp.array(dtype=wp.vec4),
  # State out:
  pos_error_out: wp.array(dtype=float),
  rot_error_out: wp.array(dtype=float),
):
  """The errors of new targets, so that they read right before the next tick."""
  worldid = wp.tid()
  if not mask_in[worldid]:
    return
  pos_error_out[worldid] = wp.length(pos_target_in[worldid] - site_xpos_in[worldid, site])
  er = float(0.0)
  if mode_in[worldid] == MODE_POSE:
    er = wp.length(_rotation_error(quat_target_in[worldid], site_xmat_in[worldid, site]))
  rot_error_out[worldid] = er


@wp.func
def _clamp_norm(v: wp.vec3, r: float) -> wp.vec3:
  n = wp.length(v)
  if n > r:
    return v * (r / n)
  return v


@wp.func
def _solve6(a: wp.spatial_matrix, b: wp.spatial_vector) -> wp.spatial_vector:
  """x = a^-1 b for a symmetric positive definite 6x6 matrix (Cholesky, in registers)."""
  l = wp.spatial_matrix()
  for j in range(6):
    s = a[j, j]
    for k in range(j):
      s -= l[j, k] * l[j, k]
    d = wp.sqrt(wp.max(s, 1.0e-12))
    l[j, j] = d
    for i in range(j + 1, 6):
      t = a[i, j]
      for k in range(j):
        t -= l[i, k] * l[j, k]
      l[i, j] = t / d
  y = wp.spatial_vector()
  for i in range(6):
    t = b[i]
    for k in range(i):
      t -= l[i, k] * y[k]
    y[i] = t / l[i, i]
  x = wp.spatial_vector()
  for ii in range(6):
    i = 5 - ii
    t = y[i]
    for k in range(i + 1, 6):
      t -= l[k, i] * x[k]
    x[i] = t / l[i, i]
  return x


@wp.kernel
def _arm_ik(
  # Model:
  narm: int,
  qposadr: wp.array(dtype=int),
  dofadr: wp.array(dtype=int),
  qrange: wp.array(dtype=wp.vec2),
  site: int,
  # Data in:
  qpos_in: wp.array2d(dtype=float),
  site_xpos_in: wp.array2d(dtype=wp.vec3),
  site_xmat_in: wp.array2d(dtype=wp.mat33),
  # In:
  jacp_in: wp.array3d(dtype=float),
  jacr_in: wp.array3d(dtype=float),
  damping: float,
  gain: float,
  dt_ctrl: float,
  max_dq: float,
  posture_gain: float,
  predict: int,
  # State in:
  mode_in: wp.array(dtype=int),
  pos_target_in: wp.array(dtype=wp.vec3),
  quat_target_in: wp.array(dtype=wp.vec4),
  speed_in: wp.array(dtype=wp.vec2),
  q_rest_in: wp.array2d(dtype=float),
  # State out:
  q_target_out: wp.array2d(dtype=float),
  pos_error_out: wp.array(dtype=float),
  rot_error_out: wp.array(dtype=float),
):
  """One differential IK tick per world: dq = J^T (J J^T + damping^2 I)^-1 e, added to q_target."""
  worldid = wp.tid()
  mode = mode_in[worldid]
  ep = pos_target_in[worldid] - site_xpos_in[worldid, site]
  pos_error_out[worldid] = wp.length(ep)
  er = wp.vec3(0.0)
  if mode == MODE_POSE:
    er = _rotation_error(quat_target_in[worldid], site_xmat_in[worldid, site])
  rot_error_out[worldid] = wp.length(er)
  if mode == MODE_JOINT:
    return
  rot = 0.0
  if mode == MODE_POSE:
    rot = 1.0
  if predict != 0:
    # the error from where the site goes once the servos reach their targets: J (q_target - q)
    for i in range(narm):
      dof = dofadr[i]
      lag = q_target_out[worldid, i] - qpos_in[worldid, qposadr[i]]
      ep -= lag * wp.vec3(jacp_in[worldid, 0, dof], jacp_in[worldid, 1, dof], jacp_in[worldid, 2, dof])
      er -= (rot * lag) * wp.vec3(jacr_in[worldid, 0, dof], jacr_in[worldid, 1, dof], jacr_in[worldid, 2, dof])
  speed = speed_in[worldid]
  ep = _clamp_norm(ep, speed[0] * dt_ctrl)
  er = _clamp_norm(er, speed[1] * dt_ctrl)
  e = wp.spatial_vector(ep, er)  # rows: x y z (m), then rotation (rad) when MODE_POSE

  # A = J J^T + damping^2 I over the arm's columns (rotation rows zero in MODE_POSITION)
  a = wp.spatial_matrix()
  for r in range(6):
    a[r, r] = damping * damping
  for i in range(narm):
    dof = dofadr[i]
    col = wp.spatial_vector(
      jacp_in[worldid, 0, dof], jacp_in[worldid, 1, dof], jacp_in[worldid, 2, dof],
      rot * jacr_in[worldid, 0, dof], rot * jacr_in[worldid, 1, dof], rot * jacr_in[worldid, 2, dof],
    )
    a += wp.outer(col, col)
  y = _solve6(a, e)

  # posture in the task's (damped) null space: z - J^T A^-1 J z, z = posture_gain (q_rest - q)
  jz = wp.spatial_vector()
  if posture_gain > 0.0:
    for i in range(narm):
      dof = dofadr[i]
      col = wp.spatial_vector(
        jacp_in[worldid, 0, dof], jacp_in[worldid, 1, dof], jacp_in[worldid, 2, dof],
        rot * jacr_in[worldid, 0, dof], rot * jacr_in[worldid, 1, dof], rot * jacr_in[worldid, 2, dof],
      )
      jz += col * (posture_gain * (q_rest_in[worldid, i] - q_target_out[worldid, i]))
  w = _solve6(a, jz)

  for i in range(narm):
    dof = dofadr[i]
    col = wp.spatial_vector(
      jacp_in[worldid, 0, dof], jacp_in[worldid, 1, dof], jacp_in[worldid, 2, dof],
      rot * jacr_in[worldid, 0, dof], rot * jacr_in[worldid, 1, dof], rot * jacr_in[worldid, 2, dof],
    )
    q = q_target_out[worldid, i]
    dq = gain * wp.dot(col, y)
    if posture_gain > 0.0:
      dq += posture_gain * (q_rest_in[worldid, i] - q) - wp.dot(col, w)
    dq = wp.clamp(dq, -max_dq, max_dq)
    lim = qrange[i]
    q_target_out[worldid, i] = wp.clamp(q + dq, lim[0], lim[1])


@wp.kernel
def _arm_ctrl(
  # Model:
  dofadr: wp.array(dtype=int),
  actuator: wp.array(dtype=int),
  kp: wp.array(dtype=float),
  ctrlrange: wp.array(dtype=wp.vec2),
  feedforward: int,
  # Data in:
  qfrc_bias_in: wp.array2d(dtype=float),
  qfrc_gravcomp_in: wp.array2d(dtype=float),
  # State in:
  q_target_in: wp.array2d(dtype=float),
  # Data out:
  ctrl_out: wp.array2d(dtype=float),
):
  """ctrl of each arm actuator: its joint target, plus the sag the model leaves to the servo."""
  worldid, i = wp.tid()
  u = q_target_in[worldid, i]
  if feedforward != 0:
    dof = dofadr[i]
    u += (qfrc_bias_in[worldid, dof] - qfrc_gravcomp_in[worldid, dof]) / kp[i]
  r = ctrlrange[i]
  ctrl_out[worldid, actuator[i]] = wp.clamp(u, r[0], r[1])


# -- the gripper --------------------------------------------------------------------------------


@dataclasses.dataclass
class GripperModel:
  """A parallel gripper's fixed data (device arrays unless noted).

  Attributes:
    actuator: the width actuator's id (host int); its ctrl is the commanded width, m.
    ctrlrange: (lo, hi) of that ctrl (host floats).
    kp: its position gain, N/m (host float).
    npad: number of pads (host int).
    pad_body: (npad,) int, the bodies whose sponge and water forces count as the squeeze.
    pad_jnt: (npad,) int, each pad's slide joint (its world axis gives the opening direction).
    pad_sign: (npad,) float, +1 where the joint's positive direction opens the gripper.
  """

  actuator: int
  ctrlrange: tuple
  kp: float
  npad: int
  pad_body: wp.array
  pad_jnt: wp.array
  pad_sign: wp.array


@dataclasses.dataclass
class GripperState:
  """Commands and readings of a gripper in every world (device arrays).

  Attributes:
    mode: (nworld,) int, GRIP_WIDTH or GRIP_FORCE.
    width_cmd: (nworld,) float, the commanded width (the actuator's ctrl), m.
    force_target: (nworld,) float, GRIP_FORCE's squeeze threshold, N.
    speed: (nworld,) float, GRIP_FORCE's closing speed of the commanded width, m/s.
    latched: (nworld,) int, 1 once GRIP_FORCE reached its force (the width is then held).
    squeeze: (nworld,) float, the pads' mean squeeze at the last tick, N: the sponge and water
      forces on the pad bodies (`sim.body_wrench()`) along each pad's opening direction.
  """

  mode: wp.array
  width_cmd: wp.array
  force_target: wp.array
  speed: wp.array
  latched: wp.array
  squeeze: wp.array


@wp.kernel
def _gripper_tick(
  # Model:
  actuator: int,
  lo: float,
  hi: float,
  npad: int,
  pad_body: wp.array(dtype=int),
  pad_jnt: wp.array(dtype=int),
  pad_sign: wp.array(dtype=float),
  kp: float,
  inv_timestep: float,
  dt_ctrl: float,
  # Data in:
  xaxis_in: wp.array2d(dtype=wp.vec3),
  actuator_length_in: wp.array2d(dtype=float),
  impulse_in: wp.array2d(dtype=wp.spatial_vector),
  # State in/out:
  mode_in: wp.array(dtype=int),
  force_target_in: wp.array(dtype=float),
  speed_in: wp.array(dtype=float),
  width_cmd_out: wp.array(dtype=float),
  latched_out: wp.array(dtype=int),
  squeeze_out: wp.array(dtype=float),
  # Data out:
  ctrl_out: wp.array2d(dtype=float),
):
  worldid = wp.tid()
  f = float(0.0)
  for p in range(npad):
    force = wp.spatial_top(impulse_in[worldid, pad_body[p]]) * inv_timestep
    f += pad_sign[p] * wp.dot(force, xaxis_in[worldid, pad_jnt[p]])
  if npad > 0:
    f = f / float(npad)
  squeeze_out[worldid] = f
  w = width_cmd_out[worldid]
  if mode_in[worldid] == GRIP_FORCE and latched_out[worldid] == 0:
    if f >= force_target_in[worldid]:
      # hold: the servo's force kp (width - ctrl) balances the squeeze reached
      latched_out[worldid] = 1
      w = actuator_length_in[worldid, actuator] - force_target_in[worldid] / kp
    else:
      w = wp.max(w - speed_in[worldid] * dt_ctrl, lo)
  w = wp.clamp(w, lo, hi)
  width_cmd_out[worldid] = w
  ctrl_out[worldid, actuator] = w


@wp.kernel
def _gripper_set(
  mask_in: wp.array(dtype=bool),
  mode: int,
  width_in: wp.array(dtype=float),
  force_in: wp.array(dtype=float),
  speed_in: wp.array(dtype=float),
  # State out:
  mode_out: wp.array(dtype=int),
  width_cmd_out: wp.array(dtype=float),
  force_target_out: wp.array(dtype=float),
  speed_out: wp.array(dtype=float),
  latched_out: wp.array(dtype=int),
):
  w = wp.tid()
  if not mask_in[w]:
    return
  mode_out[w] = mode
  latched_out[w] = 0
  if mode == GRIP_WIDTH:
    width_cmd_out[w] = width_in[w]
  else:
    force_target_out[w] = force_in[w]
    speed_out[w] = speed_in[w]


@wp.kernel
def _gripper_sync(
  actuator: int,
  mask_in: wp.array(dtype=bool),
  ctrl_in: wp.array2d(dtype=float),
  mode_out: wp.array(dtype=int),
  width_cmd_out: wp.array(dtype=float),
  latched_out: wp.array(dtype=int),
):
  w = wp.tid()
  if mask_in[w]:
    mode_out[w] = GRIP_WIDTH
    latched_out[w] = 0
    width_cmd_out[w] = ctrl_in[w, actuator]


@wp.kernel
def _set_mode(mask_in: wp.array(dtype=bool), mode: int, mode_out: wp.array(dtype=int)):
  w = wp.tid()
  if mask_in[w]:
    mode_out[w] = mode


@wp.kernel
def _masked_copy_vec2(mask_in: wp.array(dtype=bool), src: wp.array(dtype=wp.vec2), dst: wp.array(dtype=wp.vec2)):
  w = wp.tid()
  if mask_in[w]:
    dst[w] = src[w]


@wp.kernel
def _masked_copy_vec3(mask_in: wp.array(dtype=bool), src: wp.array(dtype=wp.vec3), dst: wp.array(dtype=wp.vec3)):
  w = wp.tid()
  if mask_in[w]:
    dst[w] = src[w]


@wp.kernel
def _masked_copy_vec4(mask_in: wp.array(dtype=bool), src: wp.array(dtype=wp.vec4), dst: wp.array(dtype=wp.vec4)):
  w = wp.tid()
  if mask_in[w]:
    dst[w] = src[w]


@wp.kernel
def _masked_copy_2d(mask_in: wp.array(dtype=bool), src: wp.array2d(dtype=float), dst: wp.array2d(dtype=float)):
  w, i = wp.tid()
  if mask_in[w]:
    dst[w, i] = src[w, i]


# -- host side ----------------------------------------------------------------------------------


def _name(mjm, obj, i) -> str:
  return mujoco.mj_id2name(mjm, obj, i) or f"#{i}"


def _id(mjm, obj, name: str, what: str) -> int:
  i = mujoco.mj_name2id(mjm, obj, name)
  if i < 0:
    raise ValueError(f"no {what} named '{name}'")
  return i


def _chain_bodies(mjm, body: int) -> list:
  out = []
  while body > 0:
    out.append(body)
    body = int(mjm.body_parentid[body])
  return out


def _position_actuator(mjm, jnt: int) -> int:
  """The position servo (gain kp, bias -kp q - kv qdot) on joint jnt, or -1."""
  for a in range(mjm.nu):
    if int(mjm.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT) or mjm.actuator_trnid[a, 0] != jnt:
      continue
    kp = mjm.actuator_gainprm[a, 0]
    if int(mjm.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED) and int(mjm.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE) \
        and kp > 0 and abs(mjm.actuator_biasprm[a, 1] + kp) <= 1e-9 * kp and mjm.actuator_gear[a, 0] == 1.0:
      return a
  return -1


def _ranges(limited, rng) -> np.ndarray:
  out = np.where(np.asarray(limited, bool)[:, None], rng, [[-_BIG, _BIG]])
  return out.astype(np.float32)


class GripperController:
  """Width control of a parallel gripper in every world, or closing until the pads squeeze.

  Args:
    sim: the `mjsponge.Simulation`.
    actuator: the width actuator (a position servo whose ctrl is the pad gap, m), e.g.
      "gripper/grip".
    pad_bodies: bodies whose sponge and water forces make the squeeze (default: the bodies of the
      slide joints the actuator drives, through its tendon or joint).
    dt_ctrl: seconds between two ticks (the arm controller's decimation times the timestep).

  The squeeze is read from the coupling impulses of the last step (`sim.body_wrench()`, on the
  device): sponges and water reach the pads only through them, since they are not MuJoCo geoms.
  Contacts with rigid MuJoCo bodies do not count: close on those by width. A `close_until` whose
  force is never reached closes the gripper fully.
  """

  def __init__(self, sim, actuator: str, pad_bodies: Optional[Sequence[str]] = None, dt_ctrl: Optional[float] = None):
    self.sim = sim
    mjm, nworld, device = sim.mj_model, sim.nworld, sim.device
    act = _id(mjm, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator, "actuator")
    joints, signs = [], []
    trn = int(mjm.actuator_trntype[act])
    if trn == int(mujoco.mjtTrn.mjTRN_TENDON):
      ten = int(mjm.actuator_trnid[act, 0])
      for k in range(mjm.tendon_adr[ten], mjm.tendon_adr[ten] + mjm.tendon_num[ten]):
        if int(mjm.wrap_type[k]) == int(mujoco.mjtWrap.mjWRAP_JOINT):
          joints.append(int(mjm.wrap_objid[k]))
          signs.append(float(np.sign(mjm.wrap_prm[k])) or 1.0)
    elif trn == int(mujoco.mjtTrn.mjTRN_JOINT):
      joints.append(int(mjm.actuator_trnid[act, 0]))
      signs.append(1.0)
    else:
      raise ValueError(f"gripper actuator '{actuator}' must drive a joint or a fixed tendon")
    if pad_bodies is None:
      bodies = [int(mjm.jnt_bodyid[j]) for j in joints]
    else:
      bodies = [_id(mjm, mujoco.mjtObj.mjOBJ_BODY, b, "body") for b in pad_bodies]
      if len(bodies) != len(joints):
        raise ValueError(f"give one pad body per finger joint ({len(joints)}), got {len(bodies)}")
    for j in joints:
      if int(mjm.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_SLIDE):
        raise ValueError(f"gripper joint '{_name(mjm, mujoco.mjtObj.mjOBJ_JOINT, j)}' is not a slide")
    lo, hi = (mjm.actuator_ctrlrange[act] if mjm.actuator_ctrllimited[act] else (-_BIG, _BIG))
    kp = float(mjm.actuator_gainprm[act, 0])
    if not (int(mjm.actuator_gaintype[act]) == int(mujoco.mjtGain.mjGAIN_FIXED) and kp > 0
            and abs(mjm.actuator_biasprm[act, 1] + kp) <= 1e-9 * kp):
      raise ValueError(f"gripper actuator '{actuator}' is not a position servo (gain kp, bias -kp length)")
    self.model = GripperModel(
      actuator=act, ctrlrange=(float(lo), float(hi)), kp=kp, npad=len(joints),
      pad_body=wp.array(bodies, dtype=int, device=device),
      pad_jnt=wp.array(joints, dtype=int, device=device),
      pad_sign=wp.array(signs, dtype=float, device=device),
    )
    z = lambda dtype: wp.zeros(nworld, dtype=dtype, device=device)
    self.state = GripperState(mode=z(int), width_cmd=z(float), force_target=z(float), speed=z(float), latched=z(int), squeeze=z(float))
    self.dt_ctrl = float(sim.timestep if dt_ctrl is None else dt_ctrl)
    self._scratch = [wp.zeros(nworld, dtype=float, device=device) for _ in range(3)]
    self.reset()

  def reset(self, mask=None):
    """Command := the actuator's current ctrl (after `sim.reset(keyframe=...)`: the keyframe's)."""
    with wp.ScopedDevice(self.sim.device):
      wp.launch(_gripper_sync, dim=self.sim.nworld, inputs=[self.model.actuator, _mask(self.sim, mask), self.sim.data.ctrl],
                outputs=[self.state.mode, self.state.width_cmd, self.state.latched])

  def set_width(self, width, mask=None):
    """Servo the pad gap to width, m: a scalar or (nworld,); 0 closed."""
    self._set(GRIP_WIDTH, mask, width=width)

  def close_until(self, force, speed: float = 0.05, mask=None):
    """Close at `speed` (m/s of commanded width) until the pads' mean squeeze reaches `force` (N,
    scalar or (nworld,)), then hold the commanded width reached (latched, per world)."""
    self._set(GRIP_FORCE, mask, force=force, speed=speed)

  def _set(self, mode, mask, width=0.0, force=0.0, speed=0.0):
    sim = self.sim
    w, f, s = self._scratch
    for arr, v in ((w, width), (f, force), (s, speed)):
      _write(arr, v, sim.nworld)
    with wp.ScopedDevice(sim.device):
      st = self.state
      wp.launch(_gripper_set, dim=sim.nworld, inputs=[_mask(sim, mask), mode, w, f, s],
                outputs=[st.mode, st.width_cmd, st.force_target, st.speed, st.latched])

  def update(self):
    """One control tick: the squeeze from the last step's impulses, the width command, ctrl."""
    sim, gm, st = self.sim, self.model, self.state
    wp.launch(
      _gripper_tick, dim=sim.nworld,
      inputs=[gm.actuator, gm.ctrlrange[0], gm.ctrlrange[1], gm.npad, gm.pad_body, gm.pad_jnt, gm.pad_sign, gm.kp,
              1.0 / sim.timestep, self.dt_ctrl, sim.data.xaxis, sim.data.actuator_length, sim.impulse,
              st.mode, st.force_target, st.speed],
      outputs=[st.width_cmd, st.latched, st.squeeze, sim.data.ctrl], device=sim.device,
    )

  def width(self) -> wp.array:
    """The pad gap (the actuator's length at the last step), m, (nworld,) device view."""
    return self.sim.data.actuator_length[:, self.model.actuator]


def _mask(sim, mask) -> wp.array:
  if mask is None:
    return sim.all_worlds
  if isinstance(mask, wp.array):
    return mask
  m = np.asarray(mask, dtype=bool)
  if m.shape != (sim.nworld,):
    raise ValueError(f"mask must have shape ({sim.nworld},), got {m.shape}")
  return wp.array(m, dtype=bool, device=sim.device)


def _write(dst: wp.array, values, nworld: int, width: int = 0):
  """Writes values into dst: a scalar or one world's vector (broadcast to every world), or a
  per-world array: numpy or list (host), or, without a host copy, a wp.array of dst's shape and
  dtype or a torch tensor of dst's full shape, e.g. (nworld, 3), on the simulation's device."""
  if type(values).__module__.split(".")[0] == "torch":
    values = wp.from_torch(values.detach().contiguous().float(), dtype=dst.dtype)
  if isinstance(values, wp.array):
    if values.shape != dst.shape or values.dtype != dst.dtype:
      raise ValueError(f"expected a wp.array of shape {dst.shape} and dtype {dst.dtype.__name__}, got {values.shape} {values.dtype.__name__}")
    wp.copy(dst, values)
    return
  shape = (nworld,) + ((width,) if width else ())
  if dst.ndim == 2:
    shape = dst.shape
  a = np.asarray(values, dtype=np.float32)
  try:
    a = np.broadcast_to(a, shape)
  except ValueError:
    raise ValueError(f"expected shape {shape[1:]} or {shape}, got {a.shape}") from None
  wp.copy(dst, wp.array(np.ascontiguousarray(a), dtype=dst.dtype, device=dst.device))


class ArmController:
  """Joint and Cartesian control of a robot arm (and its gripper) in every world of a simulation.

  Args:
    sim: the `mjsponge.Simulation`.
    site: the controlled site (the TCP), e.g. "gripper/grip_site"; None: joint control only.
    arm_joints: the joints to control (default: every hinge and slide joint on the site's
      kinematic chain that a position servo drives). Each needs a position actuator.
    gripper_actuator: the gripper's width actuator, e.g. "gripper/grip" (optional; see
      `GripperController`).
    decimation: MuJoCo steps per control tick in `step` (the control rate is
      1 / (decimation * timestep)).
    damping: the damped least squares lambda (m; the same number in rad for rotation rows).
    gain: share of the (clamped) task error corrected per tick (1: all of it).
    predict: the task error from the servos' targets rather than from the measured pose (below).
    max_speed, max_angular_speed: the site's commanded speed limits at start, m/s and rad/s (the
      task error is clamped to speed * dt_ctrl per tick; `set_target(..., speed=)` changes them).
    max_joint_speed: the joint targets' speed limit, rad/s or m/s.
    posture_gain: per tick share by which the joint targets move to `q_rest` (the pose at reset)
      in the task's damped null space (redundant arms); 0 disables.
    feedforward: offset each servo command by the force the model leaves it (see the module).

  Each tick adds `gain * dq` to the current joint targets (then clamped to the joint ranges),
  dq = J^T (J J^T + damping^2 I)^-1 e over the arm's columns of the site Jacobian (rows x, y, z,
  plus the world-frame rotation vector in MODE_POSE; `mujoco_warp.jac` at the current qpos,
  kinematics refreshed every tick). With `predict=True` (default), e is the error from where the
  site will be once the servos reach their targets, `target - (x + J (q_target - q))`: the servo
  lag is not integrated, so gain 1 is stable and converges in a few ticks; a load the model does
  not know leaves the steady joint error load / kp (the servos' stiffness) in the pose.
  With `predict=False`, e is the measured error: the loop integrates it (no steady error) but
  needs gain <= about 0.2 at 100 Hz, and converges more slowly.

  Attributes:
    model: ArmModel; state: ArmState; gripper: GripperController or None.
  """

  def __init__(
    self,
    sim,
    site: Optional[str] = "gripper/grip_site",
    arm_joints: Optional[Sequence[str]] = None,
    gripper_actuator: Optional[str] = None,
    decimation: int = 5,
    damping: float = 0.02,
    gain: float = 1.0,
    max_speed: float = 0.5,
    max_angular_speed: float = 2.0,
    max_joint_speed: float = 5.0,
    posture_gain: float = 0.0,
    feedforward: bool = True,
    predict: bool = True,
  ):
    if int(decimation) < 1:
      raise ValueError(f"decimation must be >= 1, got {decimation}")
    self.sim = sim
    mjm, nworld, device = sim.mj_model, sim.nworld, sim.device
    self.decimation = int(decimation)
    self.dt_ctrl = self.decimation * sim.timestep
    self.damping, self.gain = float(damping), float(gain)
    self.max_joint_speed, self.posture_gain, self.feedforward = float(max_joint_speed), float(posture_gain), bool(feedforward)
    self.predict = bool(predict)
    site_id = -1 if site is None else _id(mjm, mujoco.mjtObj.mjOBJ_SITE, site, "site")
    if arm_joints is None:
      if site_id < 0:
        raise ValueError("give arm_joints, or a site whose kinematic chain they are")
      chain = set(_chain_bodies(mjm, int(mjm.site_bodyid[site_id])))
      jnts = [j for j in range(mjm.njnt) if mjm.jnt_bodyid[j] in chain
              and int(mjm.jnt_type[j]) in _ARM_JOINTS
              and _position_actuator(mjm, j) >= 0]
      if not jnts:
        raise ValueError(f"no servo-driven hinge or slide joint moves site '{site}'")
    else:
      jnts = [_id(mjm, mujoco.mjtObj.mjOBJ_JOINT, n, "joint") for n in arm_joints]
    acts = []
    for j in jnts:
      if int(mjm.jnt_type[j]) not in _ARM_JOINTS:
        raise ValueError(f"joint '{_name(mjm, mujoco.mjtObj.mjOBJ_JOINT, j)}' is not a hinge or slide")
      a = _position_actuator(mjm, j)
      if a < 0:
        raise ValueError(f"joint '{_name(mjm, mujoco.mjtObj.mjOBJ_JOINT, j)}' has no position actuator (gain kp, bias -kp q)")
      acts.append(a)
    self.joint_names = [_name(mjm, mujoco.mjtObj.mjOBJ_JOINT, j) for j in jnts]
    arr = lambda v, dtype: wp.array(np.asarray(v), dtype=dtype, device=device)
    self.model = ArmModel(
      narm=len(jnts),
      jnt=arr(jnts, int),
      qposadr=arr(mjm.jnt_qposadr[jnts], int),
      dofadr=arr(mjm.jnt_dofadr[jnts], int),
      actuator=arr(acts, int),
      kp=arr(mjm.actuator_gainprm[acts, 0].astype(np.float32), float),
      ctrlrange=arr(_ranges(mjm.actuator_ctrllimited[acts], mjm.actuator_ctrlrange[acts]), wp.vec2),
      qrange=arr(_ranges(mjm.jnt_limited[jnts], mjm.jnt_range[jnts]), wp.vec2),
      site=site_id,
      site_body=arr(np.full(nworld, mjm.site_bodyid[site_id] if site_id >= 0 else 0), int),
      actuator_gravcomp=np.asarray(mjm.jnt_actgravcomp[jnts], bool),
    )
    n = self.model.narm
    self.state = ArmState(
      mode=wp.zeros(nworld, dtype=int, device=device),
      q_target=wp.zeros((nworld, n), dtype=float, device=device),
      q_rest=wp.zeros((nworld, n), dtype=float, device=device),
      pos_target=wp.zeros(nworld, dtype=wp.vec3, device=device),
      quat_target=wp.zeros(nworld, dtype=wp.vec4, device=device),
      speed=wp.array(np.tile([max_speed, max_angular_speed], (nworld, 1)).astype(np.float32), dtype=wp.vec2, device=device),
      pos_error=wp.zeros(nworld, dtype=float, device=device),
      rot_error=wp.zeros(nworld, dtype=float, device=device),
      site_pos=wp.zeros(nworld, dtype=wp.vec3, device=device),
      jacp=wp.zeros((nworld, 3, mjm.nv), dtype=float, device=device),
      jacr=wp.zeros((nworld, 3, mjm.nv), dtype=float, device=device),
    )
    self._in = {  # staging for set_* (same shapes as the state arrays)
      "pos": wp.zeros(nworld, dtype=wp.vec3, device=device),
      "quat": wp.zeros(nworld, dtype=wp.vec4, device=device),
      "speed": wp.zeros(nworld, dtype=wp.vec2, device=device),
      "q": wp.zeros((nworld, n), dtype=float, device=device),
    }
    self.gripper = None
    if gripper_actuator is not None:
      self.gripper = GripperController(sim, gripper_actuator, dt_ctrl=self.dt_ctrl)
    self._tick = 0
    self._graph = None
    self.reset()

  # -- commands (host calls; they copy into the device arrays) ---------------------------------

  def reset(self, mask=None):
    """Hold the current pose: joint targets := qpos, Cartesian targets := the site's pose, joint
    mode, gripper command := its ctrl. Call after `sim.reset(...)` (same mask)."""
    sim, am, st = self.sim, self.model, self.state
    with wp.ScopedDevice(sim.device):
      mjw.kinematics(sim.model, sim.data)
      wp.launch(_arm_sync, dim=(sim.nworld, am.narm),
                inputs=[am.qposadr, am.site, sim.data.qpos, sim.data.site_xpos, sim.data.site_xmat, _mask(sim, mask)],
                outputs=[st.mode, st.q_target, st.q_rest, st.pos_target, st.quat_target])
    if self.gripper is not None:
      self.gripper.reset(mask)
    if mask is None:
      self._tick = 0

  def set_joint_targets(self, q, mask=None):
    """Joint position control: q (narm,) or (nworld, narm), rad or m, in `joint_names` order."""
    sim = self.sim
    _write(self._in["q"], q, sim.nworld)
    m = _mask(sim, mask)
    with wp.ScopedDevice(sim.device):
      wp.launch(_masked_copy_2d, dim=(sim.nworld, self.model.narm), inputs=[m, self._in["q"], self.state.q_target])
      wp.launch(_set_mode, dim=sim.nworld, inputs=[m, MODE_JOINT, self.state.mode])

  def set_target(self, pos, quat=None, speed=None, angular_speed=None, mask=None):
    """Cartesian control of the site: pos (3,) or (nworld, 3), m, world frame; quat (4,) or
    (nworld, 4), MuJoCo (w, x, y, z), or None to control the position only. speed (m/s) and
    angular_speed (rad/s), scalars or (nworld,): new speed limits of the site (None: kept)."""
    sim = self.sim
    if self.model.site < 0:
      raise ValueError("this controller has no site: give site= for Cartesian targets")
    m = _mask(sim, mask)
    _write(self._in["pos"], pos, sim.nworld, 3)
    if speed is not None or angular_speed is not None:
      old = self.state.speed.numpy()
      lin = old[:, 0] if speed is None else np.broadcast_to(np.asarray(speed, np.float32), (sim.nworld,))
      ang = old[:, 1] if angular_speed is None else np.broadcast_to(np.asarray(angular_speed, np.float32), (sim.nworld,))
      _write(self._in["speed"], np.stack([lin, ang], 1), sim.nworld, 2)
      with wp.ScopedDevice(sim.device):
        wp.launch(_masked_copy_vec2, dim=sim.nworld, inputs=[m, self._in["speed"], self.state.speed])
    with wp.ScopedDevice(sim.device):
      wp.launch(_masked_copy_vec3, dim=sim.nworld, inputs=[m, self._in["pos"], self.state.pos_target])
      if quat is not None:
        _write(self._in["quat"], quat, sim.nworld, 4)
        wp.launch(_masked_copy_vec4, dim=sim.nworld, inputs=[m, self._in["quat"], self.state.quat_target])
      wp.launch(_set_mode, dim=sim.nworld, inputs=[m, MODE_POSITION if quat is None else MODE_POSE, self.state.mode])
      st = self.state
      wp.launch(_target_error, dim=sim.nworld,
                inputs=[self.model.site, sim.data.site_xpos, sim.data.site_xmat, m, st.mode, st.pos_target, st.quat_target],
                outputs=[st.pos_error, st.rot_error])

  def set_gripper(self, width, mask=None):
    """Gripper width, m (scalar or (nworld,)); 0 closed."""
    self._need_gripper().set_width(width, mask)

  def close_until(self, force, speed: float = 0.05, mask=None):
    """Close the gripper until its pads squeeze with `force`, N (see GripperController)."""
    self._need_gripper().close_until(force, speed, mask)

  def _need_gripper(self) -> GripperController:
    if self.gripper is None:
      raise ValueError("this controller has no gripper: give gripper_actuator=")
    return self.gripper

  # -- the control tick (device only) ---------------------------------------------------------

  def update(self):
    """One control tick in every world: differential IK (worlds in a Cartesian mode), servo
    commands into `sim.data.ctrl`, the gripper. Only device launches: graph-capturable."""
    sim, am, st = self.sim, self.model, self.state
    m, d = sim.model, sim.data
    with wp.ScopedDevice(sim.device):
      if am.site >= 0:
        mjw.kinematics(m, d)  # the state's qpos, not the last step1's
        mjw.com_pos(m, d)  # cdof and subtree_com for the Jacobian
        wp.launch(_site_point, dim=sim.nworld, inputs=[am.site, d.site_xpos], outputs=[st.site_pos])
        mjw.jac(m, d, st.jacp, st.jacr, st.site_pos, am.site_body)
        wp.launch(
          _arm_ik, dim=sim.nworld,
          inputs=[am.narm, am.qposadr, am.dofadr, am.qrange, am.site, d.qpos, d.site_xpos, d.site_xmat, st.jacp, st.jacr,
                  self.damping, self.gain, self.dt_ctrl, self.max_joint_speed * self.dt_ctrl, self.posture_gain, int(self.predict),
                  st.mode, st.pos_target, st.quat_target, st.speed, st.q_rest],
          outputs=[st.q_target, st.pos_error, st.rot_error],
        )
      wp.launch(_arm_ctrl, dim=(sim.nworld, am.narm),
                inputs=[am.dofadr, am.actuator, am.kp, am.ctrlrange, int(self.feedforward), d.qfrc_bias, d.qfrc_gravcomp, st.q_target],
                outputs=[d.ctrl])
      if self.gripper is not None:
        self.gripper.update()

  @property
  def tick_due(self) -> bool:
    """Whether the next `tick()` runs a control update (host-side decisions go there)."""
    return self._tick % self.decimation == 0

  def tick(self):
    """Call before every MuJoCo step of a loop of your own (e.g. as `write_video`'s control): runs
    `update()` before every `decimation`-th step, counted from the last full `reset()`. On CUDA
    the tick is replayed as a CUDA graph."""
    if self._tick % self.decimation == 0:
      if self.sim.device.is_cuda:
        if self._graph is None:
          with wp.ScopedCapture(device=self.sim.device) as cap:
            self.update()
          self._graph = cap.graph
        wp.capture_launch(self._graph)
      else:
        self.update()
    self._tick += 1

  def step(self, n: int = 1):
    """Advances the simulation n MuJoCo steps, control ticks included (see `tick`)."""
    for _ in range(n):
      self.tick()
      self.sim.step(1)

  # -- readings ------------------------------------------------------------------------------

  def site_pos(self) -> wp.array:
    """The site's position, m, (nworld,) vec3: a device view of `sim.data.site_xpos`."""
    return self.sim.data.site_xpos[:, self.model.site]

  def joint_positions(self) -> np.ndarray:
    """The arm's joint positions, (nworld, narm) numpy (a host copy)."""
    return self.sim.data.qpos.numpy()[:, self.model.qposadr.numpy()]
