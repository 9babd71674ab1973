"""One MuJoCo step of a scene with water and sponges, in order.

    mjw.step1                       rigid kinematics and velocities
    water.adopt                     the water as the views left it (original particle order)
    bodies.begin                    the bodies' velocities at step1; the rest of the scene's push, from past steps
    per substep s (the water's clock, or the sponges' in a dry scene):
      water.bin, pores.begin        particles and nodes sorted into the water's grid
      water.densities               density, pressure
      pores.densities               + the nodes' solid share; node saturation and pressure
      pores.forces                  each water-node pair's force: acc_ext, opposite on the node
      water.forces                  pressure, viscosity, surface tension, walls, acc_ext -> v*
      pores.lump                    water lumped at nodes, implicit drag as added mass
      bodies.advance, poses         bodies moved by the impulses so far; collider poses at the substep's end
      per sponge cycle (one, or more where the sponges' stress wave needs a shorter step):
        poses_between               the colliders where they are at the cycle's end
        pores.drag                  (from the second) the water's side of the last solve's drag, the added mass again
        sponge.predict, solve, finish XPBD: 24 colour passes, contacts, sponge surfaces per iteration
      pores.give_back               the water's side of the last solve's drag, to the particles
      water.integrate               positions, walls, health
    water.publish                   the water in original particle order, for the views
    bodies.apply                    the step's impulses as forces in xfrc_applied
    mjw.step2                       rigid dynamics
    bodies.restore                  the user's own xfrc_applied back

`Simulation.step` runs all of it (one CUDA graph on a GPU); users with their own loop call
`Simulation.couple` after their `mjw.step1` and `Simulation.uncouple` after `mjw.step2`.
"""

from __future__ import annotations

import mujoco_warp as mjw
import warp as wp

from . import geometry
from .couplings import bodies
from .sponge import solver as sponge
from .water import solver as water

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})


@wp.kernel
def count_step(mask_in: wp.array(dtype=bool), step_out: wp.array(dtype=int)):
  w = wp.tid()
  if mask_in[w]:
    step_out[w] = step_out[w] + 1


def substep(sim, s: int, poses_now, poses_next, dt: float):
  """Substep s of the water and the sponges: forces at the colliders' poses now, then the bodies
  moved by them (`poses_next`), then the sponge's solve and the water's positions."""
  cs, imp, bm = sim.colliders, sim.impulse, sim.body_motion
  wm, ws, sm, ss, pores = sim.water_model, sim.water_state, sim.sponge_model, sim.sponge_state, sim.pores
  if wm is not None:
    water.bin(wm, ws)
    if pores is not None:
      pores.begin(ss)
    water.densities(wm, ws, cs, poses_now)
    if pores is not None:
      pores.densities(wm, ws, ss)
    if pores is not None:
      pores.forces(wm, ws)
    # this substep's forces on bodies go to `bm.fresh`: the bodies feel them before they move
    water.forces(wm, ws, cs, poses_now, dt, bm.fresh)
    if pores is not None:
      pores.lump(wm, ws, sm, ss, cs, poses_now, dt, sim.sponge_cycles, bm.fresh)
  bodies.advance(bm, sim.data, s, sim.nsubstep, dt, imp)
  bodies.poses(cs, bm, sim.data, poses_next)
  if sm is not None:
    ncycle = sim.sponge_cycles
    h = dt / ncycle
    poses = poses_next
    for c in range(ncycle):
      if c > 0 and pores is not None:
        pores.drag(sm, ss, cs, poses, h, imp)
      poses = poses_next
      if c + 1 < ncycle and cs.nposed:
        poses = sim.cycle_poses
        wp.launch(
          geometry.poses_between, dim=(sim.nworld, cs.nposed), inputs=[poses_now, poses_next, (c + 1) / ncycle, dt],
          outputs=[poses], device=sim.device,
        )
      sponge.predict_positions(sm, ss, cs, poses, h, imp)
      sponge.solve(sm, ss, cs, poses, h, imp)
      sponge.finish(sm, ss, h, sim.health)
  if wm is not None:
    if pores is not None:
      pores.give_back(wm, ws, sm, ss, cs, poses_next, dt / sim.sponge_cycles, imp)
    water.integrate(wm, ws, cs, poses_next, dt, sim.health, imp)


def couple(sim):
  """After `mjw.step1`: the step's substeps, their reaction added to `xfrc_applied`."""
  d, bm = sim.data, sim.body_motion
  sim.colliders.colliders.impulse.zero_()  # the per-geom readout counts this step only
  if sim.water_model is not None:
    water.adopt(sim.water_model, sim.water_state)
  if sim.water_model is not None or sim.sponge_model is not None:
    # the bodies move through the substeps with the impulses handed to them so far (bodies.py);
    # the poses at the end of one substep are those at the start of the next: two buffers swap
    bodies.begin(bm, sim.model, d, sim.health.step, sim.impulse, sim.timestep)
    now, nxt = sim.poses
    bodies.poses(sim.colliders, bm, d, now)
    for s in range(sim.nsubstep):
      substep(sim, s, now, nxt, sim.substep_dt)
      now, nxt = nxt, now
  else:
    sim.impulse.zero_()
  if sim.water_model is not None:
    water.publish(sim.water_model, sim.water_state)
  bodies.apply(sim.impulse, sim.xfrc_user, d, sim.timestep)


def uncouple(sim):
  """After `mjw.step2`: the user's own `xfrc_applied` back, the step counted."""
  bodies.restore(sim.xfrc_user, sim.data)
  wp.launch(count_step, dim=sim.nworld, inputs=[sim.all_worlds], outputs=[sim.health.step], device=sim.device)


def step(sim):
  """One whole MuJoCo step."""
  mjw.step1(sim.model, sim.data)
  couple(sim)
  mjw.step2(sim.model, sim.data)
  uncouple(sim)
