"""The four tasks: their scenes (composed in code from the robot models with `mjsponge.scene`),
controllers, action scaling, reward weights and randomisation ranges.

Every scene's MJCF values of the randomised keys are the range ends that bound the substep
(the stiffest, lightest sponge; for water, its load values): a value drawn per world then
never needs a shorter substep than the one chosen at load (`Simulation.set_param` refuses those).
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Callable, Optional

import mujoco
import numpy as np

from .. import scene
from ..loading import mjcf
from . import kernels

ROBOTS = pathlib.Path(__file__).resolve().parents[2] / "models" / "robots"
TABLE_TOP = 0.40  # m, the gantry scene's table
TCP_HOME = np.array([0.0, 0.0, 0.50])  # m, the gantry's TCP at qpos0


@dataclasses.dataclass
class Range:
  """A uniform range [lo, hi] of one material key of one body, drawn per world at its reset."""

  body: str
  key: str
  lo: float
  hi: float


@dataclasses.dataclass
class Task:
  """What makes a task; `build(**options)` returns the scene's MjSpec.

  kind: kernels.LIFT, SQUEEZE, WIPE or WRING. sponge: the sponge's body.
  control: "cartesian" (gantry: TCP deltas, optional yaw, gripper width) or "joint" (joint deltas).
  workspace: (lo, hi) box of the TCP target, m (cartesian). step: TCP (m) or joint (rad / m) move
  per control period at |a| = 1. goal: task goal values appended to the observation.
  keyframe: the reset keyframe (None: qpos0; a keyframe reset runs on the host).
  grip_width: joint control: the gap (m) the grip actuators are held at every step (None: their
  ctrl stays as the reset leaves it, 0 = closed).
  """

  name: str
  kind: int
  build: Callable
  sponge: str
  control: str
  decimation: int
  max_episode_steps: int
  ranges: list
  site: Optional[str] = "gripper/grip_site"
  gripper: Optional[str] = "gripper/grip"
  grip_actuators: tuple = ("gripper/grip",)
  obs_site: str = "gripper/grip_site"
  joints: Optional[tuple] = None
  joint_step: Optional[tuple] = None
  workspace: Optional[tuple] = None
  step: float = 0.01
  yaw_step: float = 0.1
  width_max: float = 0.08
  goal: tuple = ()
  bowl_site: Optional[str] = None
  keyframe: Optional[str] = None
  grip_width: Optional[float] = None
  floor_z: float = -1e9
  w_progress: float = 1.0
  w_reach: float = 0.0
  w_action: float = 0.0
  description: str = ""


# -- scenes -------------------------------------------------------------------------------------


def _robot_spec(name: str) -> mujoco.MjSpec:
  """A robot scene of models/robots, which holds mjsponge plugin elements."""
  mjcf.ensure_plugin_registered()  # MjSpec refuses plugins it does not know
  return mujoco.MjSpec.from_file(str(ROBOTS / name))


def _gantry(sponge_keys: dict, sponge_pos, pinned: bool) -> mujoco.MjSpec:
  """The gantry of gantry_gripper.xml with its sponge replaced by one of `sponge_keys`; a pinned
  sponge hangs from the hand between the open pads, its top layer held by a small non-colliding
  holder geom (pinned nodes follow it)."""
  spec = _robot_spec("gantry_gripper.xml")
  spec.delete(spec.body("sponge"))
  keys = dict(sponge_keys)
  if pinned:
    hand = spec.body("gripper/hand")
    # hand frame: +z points down in the world; the TCP is at z = 0.1034, 2 cm below it the holder
    hand.add_geom(name="holder", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0, 0, 0.1034 - 0.02], size=[0.021, 0.021, 0.003],
                  contype=0, conaffinity=0, rgba=[0.2, 0.2, 0.2, 0.0])
    keys["pin"] = "gripper/hand"
  scene.add_sponge(spec, "sponge", pos=sponge_pos, **keys)
  return spec


def build_lift(spacing: float = 0.01, iterations: int = 8) -> mujoco.MjSpec:
  """Dry 6 x 6 x 4 cm sponge on the table under the open gripper (as in gantry_gripper.xml)."""
  # a coarse lattice's nodes stand proud of its box: lift it so that no node starts in the table
  return _gantry(dict(size=(0.03, 0.03, 0.02), spacing=spacing, young=3e4, density=30.0, iterations=iterations),
                 (0.0, 0.0, TABLE_TOP + 0.02 + (0.0035 if spacing > 0.01 else 0.0)), pinned=False)


def build_squeeze(spacing: float = 0.01, water_spacing: float = 0.0075, iterations: int = 6) -> mujoco.MjSpec:
  """A saturated sponge held by the hand (pinned at its top) 7 cm above a bowl on the table."""
  spec = _gantry(dict(size=(0.03, 0.03, 0.02), spacing=spacing, young=3e4, density=30.0, saturation=1.0, suction=800.0,
                      iterations=iterations), tuple(TCP_HOME), pinned=True)
  scene.add_bowl(spec, "bowl", pos=(0.0, 0.0, TABLE_TOP), half=(0.07, 0.07), height=0.04)
  # the scene's first water block gives the material of the pore water: a few drops in the bowl
  scene.add_water(spec, "drops", pos=(0.05, 0.05, TABLE_TOP + 0.006), size=(0.005, 0.005, 0.004), spacing=water_spacing,
                  domain=(-0.13, -0.13, TABLE_TOP - 0.01, 0.13, 0.13, 0.62))
  return spec


def build_wipe(spacing: float = 0.01, water_spacing: float = 0.0075, iterations: int = 6) -> mujoco.MjSpec:
  """A dry sponge held by the hand 1.5 cm above a puddle in a shallow tray."""
  spec = _gantry(dict(size=(0.03, 0.03, 0.02), spacing=spacing, young=3e4, density=30.0, suction=800.0, iterations=iterations),
                 tuple(TCP_HOME), pinned=True)
  tray = TCP_HOME[2] - 0.02 - 0.025  # the tray floor's top, 2.5 cm under the sponge
  scene.add_bowl(spec, "tray", pos=(0.0, 0.0, tray), half=(0.06, 0.06), height=0.012, wall=0.004)
  scene.add_water(spec, "puddle", pos=(0.0, 0.0, tray + 0.004), size=(0.05, 0.05, 0.0035), spacing=water_spacing,
                  domain=(-0.12, -0.12, tray - 0.01, 0.12, 0.12, 0.62))
  return spec


PULL = 0.02  # m, Wring-v0: the largest pull (or push) of each hand
TWIST = 0.5 * np.pi  # rad, Wring-v0: the largest twist of each hand


def build_wring(spacing: float = 0.01, iterations: int = 6) -> mujoco.MjSpec:
  """wring_rig.xml from qpos0 (no keyframe): its saturated sponge re-made at `spacing` and pinned
  at each end to a small non-colliding holder on a hand, so the pads need not hold it (the
  rig's "home" keyframe, the grasped state, puts the pads 4 mm into the sponge within one step and
  the impact blows the wet sponge apart). The support under the sponge's middle is removed (the
  holders carry it). The env holds the grippers lightly closed (Task.grip_width). The basin's
  water (body "water") is the scene's fluid material: the pore water takes its spacing."""
  spec = _robot_spec("wring_rig.xml")
  spec.delete(spec.body("sponge"))
  spec.delete(spec.actuator("rest"))
  spec.delete(spec.body("rest"))
  for key in list(spec.keys):
    spec.delete(key)
  # the policy's reach: each hand turns up to a quarter turn (half a turn of wring) and pulls or
  # pushes 2 cm; the rig's own limits (+-pi, +-5 cm) stretch the sponge by 70% and wring it a full
  # turn, which flings pore water out of the fluid domain within 0.5 s
  for name, lim in (("west_pull", PULL), ("east_pull", PULL), ("west_twist", TWIST), ("east_twist", TWIST)):
    spec.joint(name).range = [-lim, lim]
    spec.actuator(name).ctrlrange = [-lim, lim]
  half = (0.06, 0.015, 0.015)
  for side in ("west", "east"):
    # hand frame: +z along the sponge's axis towards its middle, the TCP (the pads' centre) at
    # z = 0.1034, 4.5 cm from the middle; the holder spans the sponge's last 1.5 cm
    end = half[0] - 0.045 + 0.002  # from the TCP out to 2 mm past the sponge's end face
    spec.body(f"{side}/hand").add_geom(
      name=f"{side}/holder", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0, 0, 0.1034 - 0.5 * end],
      size=[half[2] + 0.002, half[1] + 0.002, 0.5 * end + 0.0005], contype=0, conaffinity=0, rgba=[0.2, 0.2, 0.2, 0.0])
  scene.add_sponge(spec, "sponge", pos=(0.0, 0.0, 0.3), size=half, spacing=spacing, young=3e4, density=30.0,
                   saturation=1.0, suction=800.0, iterations=iterations, pin="west/hand east/hand")
  return spec


# -- the tasks ----------------------------------------------------------------------------------

_SPONGE_WET = [
  Range("sponge", "porosity", 0.8, 0.95),
  Range("sponge", "young", 1.5e4, 3e4),
  Range("sponge", "suction", 400.0, 800.0),
  Range("sponge", "permeability", 5e-10, 2e-9),
  Range("sponge", "density", 30.0, 45.0),
]

TASKS = {
  "Lift-v0": Task(
    name="Lift-v0", kind=kernels.LIFT, build=build_lift, sponge="sponge", control="cartesian", decimation=5,
    max_episode_steps=150, ranges=[Range("sponge", "young", 1.5e4, 3e4), Range("sponge", "density", 30.0, 45.0),
                                   Range("sponge", "friction", 0.7, 1.0)],
    workspace=((-0.1, -0.1, 0.43), (0.1, 0.1, 0.6)), step=0.005, goal=(0.0, 0.0, TABLE_TOP + 0.12),
    floor_z=TABLE_TOP - 0.05, w_progress=10.0, w_reach=0.1, w_action=0.01,
    description="grasp the dry sponge on the table and lift it 10 cm",
  ),
  "Squeeze-v0": Task(
    name="Squeeze-v0", kind=kernels.SQUEEZE, build=build_squeeze, sponge="sponge", control="cartesian", decimation=5,
    max_episode_steps=100, ranges=_SPONGE_WET + [Range("drops", "density", 950.0, 1050.0)],
    workspace=((-0.05, -0.05, 0.47), (0.05, 0.05, 0.55)), step=0.005, goal=(0.0, 0.0, TABLE_TOP, 0.0), bowl_site="bowl",
    w_progress=1.0, w_reach=0.05, w_action=0.01,
    description="press the water out of the held saturated sponge into the bowl",
  ),
  "Wipe-v0": Task(
    name="Wipe-v0", kind=kernels.WIPE, build=build_wipe, sponge="sponge", control="cartesian", decimation=5,
    max_episode_steps=100, ranges=_SPONGE_WET + [Range("puddle", "density", 950.0, 1050.0)],
    workspace=((-0.04, -0.04, 0.47), (0.04, 0.04, 0.52)), step=0.004, goal=(0.0, 0.0, TCP_HOME[2] - 0.045),
    w_progress=1.0, w_reach=0.05, w_action=0.01,
    description="absorb the puddle in the tray with the held sponge",
  ),
  "Wring-v0": Task(
    name="Wring-v0", kind=kernels.WRING, build=build_wring, sponge="sponge", control="joint", decimation=5,
    max_episode_steps=100, ranges=_SPONGE_WET + [Range("water", "density", 950.0, 1050.0)],
    site=None, gripper=None, grip_actuators=("west/grip", "east/grip"), obs_site="west/grip_site",
    joints=("west_pull", "west_twist", "east_pull", "east_twist"), joint_step=(0.002, 0.05, 0.002, 0.05),
    grip_width=0.036, w_progress=1.0, w_action=0.01,
    description="wring the water out of the sponge held at both ends by pulling and twisting",
  ),
}
