"""Handing the reaction of fluid and sponge back to MuJoCo bodies, and moving them within the step.

Within a MuJoCo step the water and the sponges take several substeps. A body they push moves
through those substeps with its own "substep velocity": the velocity it had at `step1`, plus the
change the rest of the scene (gravity, actuators, contacts) gives it over the step, plus the
impulses the water and the sponges have handed it so far, each through the body's mobility (its
inverse effective mass and inertia). The colliders' poses of the next substep follow that motion,
so a light body feels the water and the sponge within the step instead of once per step.

The impulses (N s) summed over the step are then applied as the average force over the step
through `xfrc_applied`, on top of the user's own values, which are restored after `step2`: MuJoCo
gets exactly the momentum the water and the sponges gave, and integrates the body itself.

Mobility. For body b, A_b = J_b (M + dt D)^-1 J_b^T (6 x 6), with J_b the Jacobian of the body's
centre of mass (linear and angular), M the joint-space inertia and D the damping MuJoCo's
integrator treats implicitly (joint damping; with `implicit`/`implicitfast` also the actuators'
velocity gains): the velocity change MuJoCo itself gives b for an impulse on b. It is computed
once, at load, in the configuration qpos0, and kept in the body's inertial frame (rotated with the
body at run time): exact for free bodies and bodies on their own slide or hinge, an approximation
for a body whose chain changes shape (an arm: the arm's inertia seen at the body changes with its
joint angles). Impulses on one body do not move another within the step (no cross mobility), and
what MuJoCo's constraints (contacts, joint limits) and position servos would do with the impulse
within the step is not in A: those act through the rest-of-scene change, taken from the previous
step (its velocity change less what its impulses gave), so they lag by one step.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import warp as wp

from ..geometry import ColliderPoses, ColliderSet, rotation_from_omega

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})


@dataclasses.dataclass
class BodyMotion:
  """The coupled bodies' mobility (model) and their motion within a step (state).

  Spatial vectors here are (linear, angular), like the impulses and `xfrc_applied`; velocities are
  those of the body's centre of mass (`xipos`) and its angular velocity, in the world frame.
  """

  mobility: wp.array2d(dtype=wp.mat33)  # (nbody, 4): dv/dF, dv/dtau, dw/dF, dw/dtau in the body's inertial frame
  v_start: wp.array2d(dtype=wp.spatial_vector)  # (nworld, nbody) velocity at this step's step1
  drift: wp.array2d(dtype=wp.spatial_vector)  # (nworld, nbody) the rest of the scene's velocity change over a step
  fresh: wp.array2d(dtype=wp.spatial_vector)  # (nworld, nbody) impulses of this substep's forces, not yet in the step's sum
  fresh_step: wp.array2d(dtype=wp.spatial_vector)  # (nworld, nbody) the step's fresh impulses so far
  late: wp.array2d(dtype=wp.spatial_vector)  # (nworld, nbody) the previous step's late impulses (the rest of its sum)
  vel: wp.array2d(dtype=wp.spatial_vector)  # (nworld, nbody) the colliders' velocity over the substep
  bleed: wp.array2d(dtype=wp.spatial_vector)  # (nworld, nbody) velocity that closes the path's offset from MuJoCo's pose
  path_com: wp.array2d(dtype=wp.vec3)  # (nworld, nbody) where the substeps have brought the centre of mass
  path_rot: wp.array2d(dtype=wp.mat33)  # (nworld, nbody) and the inertial frame
  dpos: wp.array2d(dtype=wp.vec3)  # (nworld, nbody) centre-of-mass displacement since step1, m
  drot: wp.array2d(dtype=wp.mat33)  # (nworld, nbody) rotation since step1


def mobility(mjm: mujoco.MjModel) -> np.ndarray:
  """(nbody, 4, 3, 3): each body's response to an impulse on it at its centre of mass, in its
  inertial frame at qpos0 (see the module's docstring); zero for the world and welded bodies."""
  out = np.zeros((mjm.nbody, 4, 3, 3))
  nv = mjm.nv
  if nv == 0:
    return out
  d = mujoco.MjData(mjm)
  mujoco.mj_forward(mjm, d)
  M = np.zeros((nv, nv))
  mujoco.mj_fullM(mjm, d, M)
  dt = mjm.opt.timestep
  off = mjm.opt.disableflags
  implicit = mjm.opt.integrator in (mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
  damped = not off & mujoco.mjtDisableBit.mjDSBL_DAMPER
  if damped and (implicit or not off & mujoco.mjtDisableBit.mjDSBL_EULERDAMP):
    M += dt * np.diag(mjm.dof_damping)
  if implicit and mjm.nu and not off & mujoco.mjtDisableBit.mjDSBL_ACTUATION:
    # the actuators' velocity gains, as MuJoCo's implicit integrators take them
    eps = 1e-6
    dfdv = np.zeros((nv, nv))
    for i in range(nv):
      f = []
      for s in (eps, -eps):
        d.qvel[:] = 0.0
        d.qvel[i] = s
        mujoco.mj_forward(mjm, d)
        f.append(d.qfrc_actuator.copy())
      dfdv[:, i] = (f[0] - f[1]) / (2 * eps)
    d.qvel[:] = 0.0
    mujoco.mj_forward(mjm, d)
    M -= dt * 0.5 * (dfdv + dfdv.T)
  jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
  for b in range(1, mjm.nbody):
    mujoco.mj_jacBodyCom(mjm, d, jacp, jacr, b)
    J = np.vstack([jacp, jacr])
    if not np.any(J):
      continue
    A = J @ np.linalg.solve(M, J.T)
    R = d.ximat[b].reshape(3, 3)
    out[b, 0] = R.T @ A[:3, :3] @ R
    out[b, 1] = R.T @ A[:3, 3:] @ R
    out[b, 2] = R.T @ A[3:, :3] @ R
    out[b, 3] = R.T @ A[3:, 3:] @ R
  return out


def make_motion(mjm: mujoco.MjModel, nworld: int, device) -> BodyMotion:
  nb = mjm.nbody
  shape = (nworld, nb)
  eye = np.tile(np.eye(3, dtype=np.float32), (nworld, nb, 1, 1))
  return BodyMotion(
    mobility=wp.array(mobility(mjm).astype(np.float32), dtype=wp.mat33, device=device),
    v_start=wp.zeros(shape, dtype=wp.spatial_vector, device=device),
    drift=wp.zeros(shape, dtype=wp.spatial_vector, device=device),
    fresh=wp.zeros(shape, dtype=wp.spatial_vector, device=device),
    fresh_step=wp.zeros(shape, dtype=wp.spatial_vector, device=device),
    late=wp.zeros(shape, dtype=wp.spatial_vector, device=device),
    vel=wp.zeros(shape, dtype=wp.spatial_vector, device=device),
    bleed=wp.zeros(shape, dtype=wp.spatial_vector, device=device),
    path_com=wp.zeros(shape, dtype=wp.vec3, device=device),
    path_rot=wp.array(eye, dtype=wp.mat33, device=device),
    dpos=wp.zeros(shape, dtype=wp.vec3, device=device),
    drot=wp.array(eye, dtype=wp.mat33, device=device),
  )


# Running mean of the rest of the scene's push, per step: a servo that swings the push from one
# step to the next (period 2) leaves a third of it in the mean at 0.5 (the 5 g holder of
# tests/test_sponge.py then settles), a seventh at 0.25 (chosen), all of it at 1 (the 5 g holder
# rings at +-0.18 N). Measured 2026-12-17, CPU.
DRIFT_RATE = wp.constant(0.25)


# Share of the gap between the substeps' path and MuJoCo's pose closed per step (the rest carries
# over, so the colliders never jump)
BLEED = wp.constant(0.25)


@wp.func
def _dynamic(mob: wp.array2d(dtype=wp.mat33), b: int):
  """Whether impulses move body b (a body without degrees of freedom, mocap included, does not)."""
  return wp.trace(mob[b, 0]) + wp.trace(mob[b, 3]) > 0.0


@wp.func
def _angle(r: wp.mat33):
  return wp.acos(wp.clamp(0.5 * (wp.trace(r) - 1.0), -1.0, 1.0))


@wp.func
def _rotvec(r: wp.mat33):
  """The rotation vector (axis times angle) of rotation r."""
  q = wp.quat_from_matrix(r)
  if q[3] < 0.0:
    q = -q
  v = wp.vec3(q[0], q[1], q[2])
  s = wp.length(v)
  if s < 1.0e-12:
    return v * 2.0
  return v * (2.0 * wp.atan2(s, q[3]) / s)


@wp.func
def _respond(mob: wp.array2d(dtype=wp.mat33), b: int, rot: wp.mat33, imp: wp.spatial_vector):
  """Velocity change (linear, angular) of body b, oriented `rot`, for the impulse imp on it."""
  rt = wp.transpose(rot)
  f = rt @ wp.spatial_top(imp)
  t = rt @ wp.spatial_bottom(imp)
  dv = mob[b, 0] @ f + mob[b, 1] @ t
  dw = mob[b, 2] @ f + mob[b, 3] @ t
  return wp.spatial_vector(rot @ dv, rot @ dw)


@wp.kernel
def begin_motion(
  # Model:
  body_rootid: wp.array(dtype=int),
  mobility: wp.array2d(dtype=wp.mat33),
  # Data in:
  xipos_in: wp.array2d(dtype=wp.vec3),
  ximat_in: wp.array2d(dtype=wp.mat33),
  subtree_com_in: wp.array2d(dtype=wp.vec3),
  cvel_in: wp.array2d(dtype=wp.spatial_vector),
  # In:
  step_in: wp.array(dtype=int),  # steps since load or reset: 0 means no previous step to learn from
  path_com: wp.array2d(dtype=wp.vec3),  # where the previous step's substeps ended
  path_rot: wp.array2d(dtype=wp.mat33),
  dt: float,
  # In/out:
  impulse: wp.array2d(dtype=wp.spatial_vector),  # the previous step's, zeroed for this one
  fresh_step: wp.array2d(dtype=wp.spatial_vector),  # the previous step's fresh part, zeroed
  v_start: wp.array2d(dtype=wp.spatial_vector),
  drift: wp.array2d(dtype=wp.spatial_vector),
  # Out:
  late_out: wp.array2d(dtype=wp.spatial_vector),
  bleed_out: wp.array2d(dtype=wp.spatial_vector),
  vel_out: wp.array2d(dtype=wp.spatial_vector),
  dpos_out: wp.array2d(dtype=wp.vec3),
  drot_out: wp.array2d(dtype=wp.mat33),
):
  """The step's start: each body's velocity at step1 and the velocity change the rest of the scene
  gives it over a step, learnt from the previous steps (what MuJoCo did less what their impulses
  gave), as a running mean: a servo much stiffer than the body can swing the rest of the scene's
  push from one step to the next, and the last step's alone is then the wrong way round."""
  worldid, b = wp.tid()
  cv = cvel_in[worldid, b]
  omega = wp.spatial_top(cv)
  com = xipos_in[worldid, b]
  vcom = wp.spatial_bottom(cv) + wp.cross(omega, com - subtree_com_in[worldid, body_rootid[b]])
  v0 = wp.spatial_vector(vcom, omega)
  imp = impulse[worldid, b]
  est = wp.spatial_vector()
  late = wp.spatial_vector()
  n = step_in[worldid]
  if n > 0:
    last = (v0 - v_start[worldid, b]) - _respond(mobility, b, ximat_in[worldid, b], imp)
    est = last
    if n > 1:
      est = drift[worldid, b] + DRIFT_RATE * (last - drift[worldid, b])
    late = imp - fresh_step[worldid, b]
  # MuJoCo's semi-implicit Euler ends the step at x0 + dt v1, the substeps' path elsewhere (by
  # about dt/2 of the step's velocity change): the colliders start where the path ended and close
  # the gap over the coming steps, so the water and the sponge never see a body jump
  e = wp.vec3(0.0)
  roff = wp.identity(3, dtype=float)
  rot0 = ximat_in[worldid, b]
  if n > 0 and _dynamic(mobility, b):
    e = path_com[worldid, b] - com
    roff = path_rot[worldid, b] @ wp.transpose(rot0)
    # a gap far beyond what a step's velocity change explains: the body was moved by hand (a qpos
    # write), and the path starts afresh from MuJoCo's pose
    dv = v0 - v_start[worldid, b]
    reach = dt * (wp.length(wp.spatial_top(dv)) + wp.length(vcom)) + 1.0e-4
    turn = dt * (wp.length(wp.spatial_bottom(dv)) + wp.length(omega)) + 1.0e-3
    if wp.length(e) > reach or _angle(roff) > turn:
      e = wp.vec3(0.0)
      roff = wp.identity(3, dtype=float)
  bleed_out[worldid, b] = wp.spatial_vector(e, _rotvec(roff)) * (-BLEED / dt)
  drift[worldid, b] = est
  late_out[worldid, b] = late
  v_start[worldid, b] = v0
  vel_out[worldid, b] = v0
  dpos_out[worldid, b] = e
  drot_out[worldid, b] = roff
  impulse[worldid, b] = wp.spatial_vector()
  fresh_step[worldid, b] = wp.spatial_vector()


@wp.kernel
def advance_motion(
  # Model:
  mobility: wp.array2d(dtype=wp.mat33),
  # Data in:
  xipos_in: wp.array2d(dtype=wp.vec3),
  ximat_in: wp.array2d(dtype=wp.mat33),
  # In:
  frac: float,  # the substep's end, as a fraction of the step
  h: float,  # substep, s
  share: float,  # 1 / substeps per step
  v_start_in: wp.array2d(dtype=wp.spatial_vector),
  drift_in: wp.array2d(dtype=wp.spatial_vector),
  late_in: wp.array2d(dtype=wp.spatial_vector),
  bleed_in: wp.array2d(dtype=wp.spatial_vector),
  # In/out:
  impulse: wp.array2d(dtype=wp.spatial_vector),  # the step's so far
  fresh: wp.array2d(dtype=wp.spatial_vector),  # this substep's forces, moved into `impulse`
  fresh_step: wp.array2d(dtype=wp.spatial_vector),
  dpos: wp.array2d(dtype=wp.vec3),
  drot: wp.array2d(dtype=wp.mat33),
  # Out:
  vel_out: wp.array2d(dtype=wp.spatial_vector),
  path_com_out: wp.array2d(dtype=wp.vec3),
  path_rot_out: wp.array2d(dtype=wp.mat33),
):
  """Each body's velocity over the coming substep and its pose at the substep's end.

  The substep's force impulses (`fresh`: the water's pressure on walls, the drag on pinned nodes)
  are in; those the substep has yet to give (sponge constraints and contacts, the water's wall
  projection) are taken as the previous step's mean per substep, so that a body at rest under
  them stays at rest within the step."""
  worldid, b = wp.tid()
  f = fresh[worldid, b]
  imp = impulse[worldid, b] + f
  impulse[worldid, b] = imp
  fresh_step[worldid, b] = fresh_step[worldid, b] + f
  fresh[worldid, b] = wp.spatial_vector()
  rot = drot[worldid, b]
  v = v_start_in[worldid, b] + drift_in[worldid, b] * frac
  v = v + _respond(mobility, b, rot @ ximat_in[worldid, b], imp + late_in[worldid, b] * share)
  v = v + bleed_in[worldid, b]
  vel_out[worldid, b] = v
  p = dpos[worldid, b] + wp.spatial_top(v) * h
  r = rotation_from_omega(wp.spatial_bottom(v), h) @ rot
  dpos[worldid, b] = p
  drot[worldid, b] = r
  path_com_out[worldid, b] = xipos_in[worldid, b] + p
  path_rot_out[worldid, b] = r @ ximat_in[worldid, b]


@wp.kernel
def collider_poses(
  # Model:
  geom: wp.array(dtype=int),
  geom_body: wp.array(dtype=int),
  # Data in:
  geom_xpos_in: wp.array2d(dtype=wp.vec3),
  geom_xmat_in: wp.array2d(dtype=wp.mat33),
  xipos_in: wp.array2d(dtype=wp.vec3),
  # In:
  vel_in: wp.array2d(dtype=wp.spatial_vector),
  dpos_in: wp.array2d(dtype=wp.vec3),
  drot_in: wp.array2d(dtype=wp.mat33),
  # Out:
  poses_out: ColliderPoses,
):
  """Geom poses moved rigidly with their body's motion within the step."""
  worldid, cid = wp.tid()
  g = geom[cid]
  b = geom_body[cid]
  rot = drot_in[worldid, b]
  com0 = xipos_in[worldid, b]
  com = com0 + dpos_in[worldid, b]
  pos = com + rot @ (geom_xpos_in[worldid, g] - com0)
  v = vel_in[worldid, b]
  omega = wp.spatial_bottom(v)
  poses_out.com[worldid, cid] = com
  poses_out.pos[worldid, cid] = pos
  poses_out.rot[worldid, cid] = rot @ geom_xmat_in[worldid, g]
  poses_out.vel[worldid, cid] = wp.spatial_top(v) + wp.cross(omega, pos - com)
  poses_out.omega[worldid, cid] = omega


def begin(bm: BodyMotion, m, d, step: wp.array, impulse: wp.array, timestep: float):
  """At the step's start (after step1): the bodies' motion reset to step1's, the rest of the
  scene's push learnt from the previous steps, the step's impulses zeroed."""
  wp.launch(
    begin_motion, dim=impulse.shape,
    inputs=[m.body_rootid, bm.mobility, d.xipos, d.ximat, d.subtree_com, d.cvel, step, bm.path_com, bm.path_rot, timestep],
    outputs=[impulse, bm.fresh_step, bm.v_start, bm.drift, bm.late, bm.bleed, bm.vel, bm.dpos, bm.drot], device=impulse.device,
  )


def advance(bm: BodyMotion, d, s: int, nsubstep: int, h: float, impulse: wp.array):
  """Moves the bodies over substep s, with the impulses handed to them so far (`bm.fresh` is
  added to `impulse`)."""
  wp.launch(
    advance_motion, dim=impulse.shape,
    inputs=[bm.mobility, d.xipos, d.ximat, (s + 1) / nsubstep, h, 1.0 / nsubstep, bm.v_start, bm.drift, bm.late, bm.bleed],
    outputs=[impulse, bm.fresh, bm.fresh_step, bm.dpos, bm.drot, bm.vel, bm.path_com, bm.path_rot], device=impulse.device,
  )


def poses(cs: ColliderSet, bm: BodyMotion, d, poses_out: ColliderPoses):
  """The colliders' poses where their bodies' motion within the step has brought them."""
  if cs.nposed:
    wp.launch(
      collider_poses, dim=(d.nworld, cs.nposed),
      inputs=[cs.colliders.geom, cs.colliders.body, d.geom_xpos, d.geom_xmat, d.xipos, bm.vel, bm.dpos, bm.drot],
      outputs=[poses_out], device=poses_out.pos.device,
    )


@wp.kernel
def apply_coupling(
  inv_dt: float,
  impulse_in: wp.array2d(dtype=wp.spatial_vector),
  xfrc_user_out: wp.array2d(dtype=wp.spatial_vector),
  xfrc_applied_out: wp.array2d(dtype=wp.spatial_vector),
):
  worldid, bodyid = wp.tid()
  user = xfrc_applied_out[worldid, bodyid]
  xfrc_user_out[worldid, bodyid] = user
  xfrc_applied_out[worldid, bodyid] = user + impulse_in[worldid, bodyid] * inv_dt


@wp.kernel
def restore_user_xfrc(
  xfrc_user_in: wp.array2d(dtype=wp.spatial_vector),
  xfrc_applied_out: wp.array2d(dtype=wp.spatial_vector),
):
  worldid, bodyid = wp.tid()
  xfrc_applied_out[worldid, bodyid] = xfrc_user_in[worldid, bodyid]


def apply(impulse: wp.array, xfrc_user: wp.array, d, timestep: float):
  """Adds the step's impulses, as the average force over the step, to `d.xfrc_applied`; the
  user's own values are kept in `xfrc_user`."""
  wp.launch(
    apply_coupling, dim=impulse.shape, inputs=[1.0 / timestep, impulse], outputs=[xfrc_user, d.xfrc_applied],
    device=impulse.device,
  )


def restore(xfrc_user: wp.array, d):
  wp.launch(restore_user_xfrc, dim=xfrc_user.shape, inputs=[xfrc_user], outputs=[d.xfrc_applied], device=xfrc_user.device)
