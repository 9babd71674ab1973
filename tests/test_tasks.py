"""Robots at work on sponges (CPU): grasp + lift, reach with the sponge in hand, what the wrist
sensor sees, squeeze over a bowl, wipe a puddle, wring with two grippers.

The scripted tasks are mjsponge.robots.scripts (the demos run the same scripts with video). Wet
scenes are small (a few hundred particles, about 1 s simulated) and marked slow.
"""

import pathlib

import numpy as np
import pytest

import mjsponge
from mjsponge.robots.scripts import WringScript, grasp_and_lift, squeeze_over_bowl, wipe_puddle

ROBOTS = pathlib.Path(__file__).resolve().parents[1] / "models" / "robots"
GRIP_LIMIT = 70.0  # N, the gripper actuator's force range


def _subtree(m, root: int) -> np.ndarray:
  ids = [root]
  for b in range(root + 1, m.nbody):
    if m.body_parentid[b] in ids:
      ids.append(b)
  return np.array(ids)


def _world_sensor(sim, sensor: str, site: str) -> np.ndarray:
  """A 3-axis sensor's reading rotated from its site's frame into the world's, (nworld, 3)."""
  m = sim.mj_model
  adr = m.sensor(sensor).adr[0]
  r = sim.data.site_xmat.numpy()[:, m.site(site).id].reshape(-1, 3, 3)
  return np.einsum("wij,wj->wi", r, sim.data.sensordata.numpy()[:, adr : adr + 3])


@pytest.fixture(scope="module")
def lifted():
  """Two worlds of gantry_gripper.xml: the dry sponge grasped by friction and lifted 10 cm; with
  the wrist force before the grasp (hand in the air, averaged over 20 steps)."""
  sim = mjsponge.load(ROBOTS / "gantry_gripper.xml", nworld=2, device="cpu")
  sim.reset(keyframe="home")  # the servos hold the hand still over the sponge, after its sag settles
  sim.step(150)
  before = []
  for _ in range(20):
    sim.step(1)
    before.append(_world_sensor(sim, "gripper/wrist_force", "gripper/wrist"))
  before = np.mean(before, axis=0)
  task = grasp_and_lift(sim)
  task.run()
  assert task.finished and not task.timed_out(), task.log
  return sim, task, before


def test_lift_holds_the_sponge_by_friction(lifted):
  sim, task, _ = lifted
  tcp0, c0 = task.marks["lifted_from"]
  task.arm.step(25)
  assert sim.sponge_model.blocks[0].config["pin"] == ""
  rise = task.arm.site_pos().numpy()[:, 2] - tcp0
  slip = rise - (sim.sponges["sponge"].positions()[:, :, 2].mean(1) - c0)
  assert np.all(rise > 0.099), rise
  assert np.all(np.abs(slip) < 0.01), f"slip {slip * 1e3} mm"
  force = -sim.data.actuator_force.numpy()[:, task.arm.gripper.model.actuator]
  assert np.all((force > 0) & (force <= GRIP_LIMIT)), force
  assert np.all(sim.mj_model.geom_friction[[sim.mj_model.geom("gripper/left_pad").id], 0] <= 1.0)


def test_wrist_sensor_change_is_the_coupling_wrench_on_the_hand(lifted):
  sim, task, before = lifted
  m = sim.mj_model
  # before the grasp the sensor reads the hand's weight: the force its carrier holds it up with
  hand = _subtree(m, m.body("gripper/hand").id)
  weight = m.body_mass[hand].sum() * 9.81
  np.testing.assert_allclose(before[:, 2], weight, rtol=0.01)
  np.testing.assert_allclose(before[:, :2], 0, atol=1e-3 * weight)
  # holding still with the sponge (the servos settled: 1 cm/s^2 on the 0.73 kg hand would be a
  # quarter of the sponge's weight): average both over the same 25 steps
  task.arm.step(150)
  wrist, coupling = [], []
  for _ in range(25):
    task.arm.step(1)
    wrist.append(_world_sensor(sim, "gripper/wrist_force", "gripper/wrist"))
    coupling.append(sim.body_wrench()[:, hand, :3].sum(1))
  change, fc = np.mean(wrist, 0) - before, np.mean(coupling, 0)
  # ... and now also against what the sponge puts on the hand's subtree: held still, its weight
  sponge_weight = sim.sponges["sponge"].mass() * 9.81
  np.testing.assert_allclose(-fc[:, 2], sponge_weight, rtol=0.05)
  err = np.linalg.norm(change + fc, axis=1)
  assert np.all(err < 0.05 * np.linalg.norm(fc, axis=1)), f"wrist change {change}, coupling {fc}"


def test_each_pad_reads_its_own_squeeze(lifted):
  sim, task, _ = lifted
  m = sim.mj_model
  task.arm.step(5)
  geom, body = sim.geom_wrench(), sim.body_wrench()
  left, right = m.geom("gripper/left_pad").id, m.geom("gripper/right_pad").id
  # a finger's body feels the sponge through its pad only (the finger geom clears the sponge)
  for pad in (left, right):
    b = m.geom_bodyid[pad]
    own = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b]
    np.testing.assert_allclose(geom[:, own].sum(1), body[:, b], rtol=1e-4, atol=1e-6)
  # the pads squeeze the sponge from either side (fingers along world y): the sponge pushes them
  # apart with about the force the gripper closes with
  fy = geom[:, [left, right], 1]
  assert np.all(fy[:, 0] * fy[:, 1] < 0), fy
  squeeze = task.arm.gripper.state.squeeze.numpy()
  np.testing.assert_allclose(np.abs(fy), np.stack([squeeze, squeeze], 1), rtol=0.25)


def test_the_gantry_reaches_targets_with_the_sponge_in_hand(lifted):
  sim, task, _ = lifted
  arm = task.arm
  start = arm.site_pos().numpy().copy()
  target = start + np.array([[0.06, -0.04, 0.02], [-0.05, 0.05, -0.03]])
  arm.set_target(target, speed=0.3)
  arm.step(200)
  err = np.linalg.norm(arm.site_pos().numpy() - target, axis=1)
  assert np.all(err < 5e-3), f"distance to the targets, mm: {err * 1e3}"
  # the sponge came along in both worlds, centred between the pads
  centroid = sim.sponges["sponge"].positions().mean(1)
  np.testing.assert_allclose(centroid[:, :2], target[:, :2], atol=0.01)
  np.testing.assert_allclose(centroid[:, 2], target[:, 2], atol=0.01)  # the TCP is the pads' centre


@pytest.fixture(scope="module")
def squeezed():
  """squeeze.xml's task run once (grasp, lift, carry, squeeze over the bowl, hold), then 0.2 s more
  with the gripper's force-closed hold: the water the squeeze presses out falls 0.4-0.5 m at
  ~1 m/s, and its last drops were still falling when the task ended (measured 2026-12-18, sixth
  session: 1 g of the 8 g out in the bowl at the end)."""
  sim = mjsponge.load(ROBOTS / "squeeze.xml", nworld=1, device="cpu")
  task = squeeze_over_bowl(sim, hold=0.5)  # 0.5 s: what the squeeze presses out also reaches the bowl
  sponge, m = sim.sponges["sponge"], sim.mj_model
  fingers = [m.body("gripper/left_finger").id, m.body("gripper/right_finger").id]
  hand = m.body("gripper/hand").id
  speeds = []
  bowl0 = volume0 = None
  while not task.finished:
    task(sim)
    sim.step(1)
    if task.phase == "carry" and sim.time - task.since > 0.1:  # holding the wet sponge, moving steadily
      v = sim.data.cvel.numpy()[0]  # finger speeds relative to the hand: the pads' buzz
      speeds.append(np.linalg.norm(v[fingers, 3:] - v[hand, 3:], axis=1))
    if task.phase == "squeeze" and bowl0 is None:
      bowl0, volume0 = sim.water_in_site("bowl"), sponge.volume()
  assert not task.timed_out(), task.log
  end = sim.time + 0.2
  while sim.time < end - 1e-9:
    task(sim)
    sim.step(1)
  rho = float(sim.water_model.values["density"][0])
  return dict(before=task.marks["absorbed_before"], after=sponge.absorbed_mass(), volume0=volume0, volume=sponge.volume(),
              bowl0=bowl0, bowl=sim.water_in_site("bowl"), speeds=speeds, pores=sponge.block.config["porosity"] * rho)


@pytest.mark.slow
def test_squeeze_over_the_bowl(squeezed):
  """The squeeze takes pore space, water leaves the sponge, a quarter of what left (at least) is in
  the bowl, and the fingers held the wet sponge without buzzing while carrying it. How much must
  leave is the next test's."""
  r = squeezed
  removed = r["pores"] * (r["volume0"] - r["volume"])
  out = r["before"] - r["after"]
  assert np.all(removed > 0.1 * r["before"]), f"the squeeze took {removed * 1e3} g of pore space"
  assert np.all(out > 0), f"absorbed {r['before'] * 1e3} -> {r['after'] * 1e3} g"
  assert np.all(r["bowl"] > r["bowl0"] + 0.25 * out), (r["bowl0"], r["bowl"], out)
  rms = np.sqrt(np.mean(np.square(r["speeds"])))
  assert rms < 1e-3, f"finger RMS speed while holding the wet sponge: {rms * 1e3:.2f} mm/s"


@pytest.mark.slow
def test_squeezed_sponge_holds_no_more_than_its_pores(squeezed):
  """The squeeze presses out what the squeezed pores cannot hold: after it the sponge holds no more
  than its pore space, and at least half the pore space it took has left. 36 particles of 1 g
  start in 36.6 cm^3 (33 g of pores; 11% over); it drips while carried (no retention at
  saturation 1), so it is not quite full when the squeeze starts (measured 2026-12-18, before the
  saturation change: gripped at 32.9 cm^3, 29.6 g of pores, holding 28-29 g). Asked before 2026-12-18 (fourth session): out >= the pore space taken, which holds only
  for a full sponge. (A third of the water, asked earlier, was the trimmed lattice's figure:
  softer at its faces, it was squeezed 31% against 23% by the same grip.) Measured 2026-12-22
  with the saturation over the kernel's rest share and the over-full push (docs/physics.md): 27 g
  held as the squeeze starts in 30.5 g of pores, 21 g after it in 23.4 g; it took 7.1 g of pore
  space and 6 g left. Before, the sponge read its full faces as half empty and held 25 g in 23.3 g."""
  r = squeezed
  removed = r["pores"] * (r["volume0"] - r["volume"])
  assert np.all(r["after"] <= r["pores"] * r["volume"]), (
    f"absorbed {r['before'] * 1e3} -> {r['after'] * 1e3} g, pore space {r['pores'] * r['volume0'] * 1e3} -> {r['pores'] * r['volume'] * 1e3} g")
  assert np.all(r["before"] - r["after"] > 0.5 * removed), f"absorbed {r['before'] * 1e3} -> {r['after'] * 1e3} g; the squeeze took {removed * 1e3} g"


@pytest.mark.slow
def test_wipe_takes_up_half_the_puddle():
  sim = mjsponge.load(ROBOTS / "wipe.xml", nworld=1, device="cpu")
  sponge = sim.sponges["sponge"]
  puddle = sim.fluids["puddle"]
  x = puddle.positions()[0]
  # the puddle's footprint (its particles' cells, 5 mm) against the sponge's (its rest nodes' box)
  area = (np.ptp(x[:, 0]) + 0.005) * (np.ptp(x[:, 1]) + 0.005)
  r = sponge.rest_positions()[0]
  footprint = np.ptp(r[:, 0]) * np.ptp(r[:, 1])
  assert area >= 2 * footprint
  gap = r[:, 0].max() - x[:, 0].min()
  assert gap < 0  # the sponge starts away from the puddle
  water = sim.water_in_site("tray")
  task = wipe_puddle(sim)
  task.run()
  assert not task.timed_out(), task.log
  assert np.all(sponge.absorbed_mass() >= 0.5 * water), f"{sponge.absorbed_mass() * 1e3} g of {water * 1e3} g"


@pytest.mark.slow
def test_wring_twists_half_a_turn_and_holds_no_more_water_than_its_pores():
  sim = mjsponge.load(ROBOTS / "wring_rig.xml", nworld=1, device="cpu")
  task = WringScript(sim)
  sponge = sim.sponges["sponge"]
  peak = np.zeros(sim.nworld)
  start = None  # (water held, volume) when the turn begins
  while not task.finished:  # measured every 20 ms (the unwrapping needs under half a turn per call)
    for _ in range(10):
      task(sim)
      sim.step(1)
    peak = np.maximum(peak, np.abs(task.measure()))
    if start is None and sim.time - task.t0 >= task.close + task.lower:
      start = sponge.absorbed_mass().copy(), sponge.volume().copy()
  # the sponge's own twist (its ends' rigid fits) reaches half a turn; the grippers turned 252 degrees.
  # With the old J - 1 volume term the gripped ends inverted and burst out near 155 degrees.
  assert np.all(peak >= np.pi), np.degrees(peak)
  # the twist takes pore space (a few percent of the volume: an isotropic foam twisted about its
  # axis barely shrinks) and what it takes leaves: the wrung sponge holds no more than its pores.
  # The full sponge also drips, so the loss here is drip and wring together; telling them apart
  # needs a world held still (tests/test_porous.py::test_wringing_releases_water does that).
  # (Asked before 2026-12-18, sixth session: 20% of the water out, which the over-filled pores met
  # by draining their surplus: 108 particles for 97 g of pores, NOTES.md)
  rho = float(sim.water_model.values["density"][0])
  phi = sponge.block.config["porosity"]
  held0, volume0 = start
  after = sponge.absorbed_mass()
  taken = phi * rho * (volume0 - sponge.volume())
  assert np.all(taken > 0), f"the twist took {taken * 1e3} g of pore space"
  assert np.all(after <= phi * rho * sponge.volume()), (
    f"held {held0 * 1e3} -> {after * 1e3} g, pore space {phi * rho * volume0 * 1e3} -> {phi * rho * sponge.volume() * 1e3} g")
  assert np.all(held0 - after >= taken), f"held {held0 * 1e3} -> {after * 1e3} g; the twist took {taken * 1e3} g of pore space"
