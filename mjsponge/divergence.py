"""A sponge blown apart while its numbers stay finite: the speed bound and the kernels that test it.

A sponge's nodes move with its rigid motion (centre-of-mass velocity plus the spin that carries
its angular momentum) and deform relative to it. What can make them deform fast is bounded by
the scene: a fall over the scene's height (sqrt(2 g L): gravity, and the water, which gains its
speed from the same fall), the fastest collider's surface (|v| + |omega| rbound: a gripper, a
plate, a ball), and the sponge's own rigid motion (a sponge thrown at a wall). An impact turns
at most about twice the approach speed into deformation (a wave reflected at a free face
doubles it); a sponge whose free nodes deform faster than SPEED_FACTOR times the largest of these
has been driven by something else: an unstable coupling, a body teleported into it. The test
runs when `Simulation.check` or `Simulation.diverged` is called (every `check_every` steps).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

from .geometry import ColliderPoses, Colliders
from .sponge.model import NodeModel
from .types import Health

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

SPEED_FACTOR = 4.0  # deformation speed / the scene's bound that counts as a blow-up


@dataclasses.dataclass
class SpeedCheck:
  """The scene's speed bound and the check's scratch.

  fall: sqrt(2 |g| L), m/s, L the scene's extent along gravity (|g| = 9.81 when gravity is zero).
  nsponge; the (nworld, nsponge) arrays: mass (free nodes' mass, kg), first (sum m r), linear
  (sum m v), angular (sum m r x v), second (sum m r r^T), r relative to the sponge's first node;
  deform and rigid: the largest deformation and rigid-motion node speeds, m/s; collider:
  (nworld,) the fastest collider surface speed, m/s.
  """

  fall: float
  nsponge: int
  mass: wp.array
  first: wp.array
  linear: wp.array
  angular: wp.array
  second: wp.array
  deform: wp.array
  rigid: wp.array
  collider: wp.array


def fall_speed(gravity, height: float) -> float:
  g = float(np.linalg.norm(gravity)) or 9.81  # zero gravity: still scale with a 1 g fall
  return math.sqrt(2.0 * g * max(height, 0.0))


def make_speed_check(fall: float, nworld: int, nsponge: int, device) -> SpeedCheck:
  zf = lambda: wp.zeros((nworld, nsponge), dtype=float, device=device)
  z3 = lambda: wp.zeros((nworld, nsponge), dtype=wp.vec3, device=device)
  return SpeedCheck(
    fall=fall, nsponge=nsponge, mass=zf(), first=z3(), linear=z3(), angular=z3(),
    second=wp.zeros((nworld, nsponge), dtype=wp.mat33, device=device), deform=zf(), rigid=zf(),
    collider=wp.zeros(nworld, dtype=float, device=device),
  )


@wp.kernel
def _moments(
  # Model:
  nodes: NodeModel,
  nnode: int,
  sponge_first: wp.array(dtype=int),
  # State in:
  x: wp.array(dtype=wp.vec3),
  v: wp.array(dtype=wp.vec3),
  # Out:
  mass: wp.array2d(dtype=float),
  first: wp.array2d(dtype=wp.vec3),
  linear: wp.array2d(dtype=wp.vec3),
  angular: wp.array2d(dtype=wp.vec3),
  second: wp.array2d(dtype=wp.mat33),
):
  worldid, k = wp.tid()
  if nodes.pin_collider[k] >= 0:  # pinned nodes move with their geom, not with the sponge
    return
  i = worldid * nnode + k
  sp = nodes.sponge[k]
  m = nodes.mass[worldid % nodes.mass.shape[0], k]
  r = x[i] - x[worldid * nnode + sponge_first[sp]]
  wp.atomic_add(mass, worldid, sp, m)
  wp.atomic_add(first, worldid, sp, m * r)
  wp.atomic_add(linear, worldid, sp, m * v[i])
  wp.atomic_add(angular, worldid, sp, m * wp.cross(r, v[i]))
  wp.atomic_add(second, worldid, sp, m * wp.outer(r, r))


@wp.kernel
def _deformation_speed(
  # Model:
  nodes: NodeModel,
  nnode: int,
  sponge_first: wp.array(dtype=int),
  # State in:
  x: wp.array(dtype=wp.vec3),
  v: wp.array(dtype=wp.vec3),
  mass: wp.array2d(dtype=float),
  first: wp.array2d(dtype=wp.vec3),
  linear: wp.array2d(dtype=wp.vec3),
  angular: wp.array2d(dtype=wp.vec3),
  second: wp.array2d(dtype=wp.mat33),
  # Out:
  deform: wp.array2d(dtype=float),
  rigid: wp.array2d(dtype=float),
):
  worldid, k = wp.tid()
  if nodes.pin_collider[k] >= 0:
    return
  i = worldid * nnode + k
  sp = nodes.sponge[k]
  m = mass[worldid, sp]
  rc = first[worldid, sp] / m
  vc = linear[worldid, sp] / m
  # about the centre of mass (as the sponge's damping takes it)
  ang = angular[worldid, sp] - m * wp.cross(rc, vc)
  s2 = second[worldid, sp] - m * wp.outer(rc, rc)
  inertia = wp.trace(s2) * wp.identity(n=3, dtype=float) - s2
  omega = wp.vec3(0.0)
  if wp.abs(wp.determinant(inertia)) > 0.0:
    omega = wp.inverse(inertia) @ ang
  r = x[i] - x[worldid * nnode + sponge_first[sp]] - rc
  vr = vc + wp.cross(omega, r)
  wp.atomic_max(rigid, worldid, sp, wp.length(vr))
  wp.atomic_max(deform, worldid, sp, wp.length(v[i] - vr))


@wp.kernel
def _collider_speed(
  # Model:
  colliders: Colliders,
  # In:
  poses: ColliderPoses,
  # Out:
  speed: wp.array(dtype=float),
):
  worldid, c = wp.tid()
  s = wp.length(poses.vel[worldid, c]) + wp.length(poses.omega[worldid, c]) * colliders.rbound[c]
  wp.atomic_max(speed, worldid, s)


@wp.kernel
def _flag(
  fall: float,
  factor: float,
  nsponge: int,
  deform: wp.array2d(dtype=float),
  rigid: wp.array2d(dtype=float),
  collider: wp.array(dtype=float),
  health: Health,
):
  worldid = wp.tid()
  for sp in range(nsponge):
    bound = factor * wp.max(wp.max(fall, collider[worldid]), rigid[worldid, sp])
    if deform[worldid, sp] > bound:
      wp.atomic_min(health.speed_step, worldid, health.step[worldid])


def measure(check: SpeedCheck, sponge_model, sponge_state, colliders, poses: ColliderPoses, health: Health):
  """The largest deformation speed of each sponge and its bound; flags `health.speed_step` of
  the worlds where a sponge deforms faster than SPEED_FACTOR times the bound."""
  nw, nn, dev = sponge_state.nworld, sponge_model.nnode, sponge_state.x.device
  for a in (check.mass, check.first, check.linear, check.angular, check.second, check.deform, check.rigid, check.collider):
    a.zero_()
  sm, ss = sponge_model, sponge_state
  wp.launch(_moments, dim=(nw, nn), inputs=[sm.nodes, nn, sm.sponge_first, ss.x, ss.v],
            outputs=[check.mass, check.first, check.linear, check.angular, check.second], device=dev)
  wp.launch(_deformation_speed, dim=(nw, nn),
            inputs=[sm.nodes, nn, sm.sponge_first, ss.x, ss.v, check.mass, check.first, check.linear, check.angular, check.second],
            outputs=[check.deform, check.rigid], device=dev)
  if colliders.ncollider:
    wp.launch(_collider_speed, dim=(nw, colliders.ncollider), inputs=[colliders.colliders, poses], outputs=[check.collider], device=dev)
  wp.launch(_flag, dim=nw, inputs=[check.fall, SPEED_FACTOR, check.nsponge, check.deform, check.rigid, check.collider, health],
            device=dev)


def bound(check: SpeedCheck) -> np.ndarray:
  """(nworld, nsponge) the speed, m/s, above which the last `measure` called a sponge blown apart."""
  rigid, coll = check.rigid.numpy(), check.collider.numpy()
  return SPEED_FACTOR * np.maximum(np.maximum(check.fall, coll[:, None]), rigid)
