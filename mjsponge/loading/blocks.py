"""From a compiled scene to the block specs the solvers are built from."""

from __future__ import annotations

import mujoco
import numpy as np

from ..types import SpongeSpec, WaterSpec
from .config import MAX_PER_WORLD, ConfigError, require


GRID_SLACK = 0.01  # of a pitch: a box this much short of n pitches still holds n particles
MAX_STRETCH = 1.25  # the most a lateral pitch is widened to fill the box (at least 4 particles across)
GRAVITY_AXIS_COS = 0.99  # a block axis within ~8 degrees of gravity is its vertical


def _fit(length: float, pitch: float) -> int:
  return max(int(np.floor(length / pitch + GRID_SLACK)), 1)


def fluid_lattice(size, spacing: float, xmat: np.ndarray, up):
  """The particle lattice of a box fluid block of half extents `size` (block frame): (counts (3,),
  pitches (3,) m, shift (3,) m of the grid from the box's centre, block frame). Every particle has the volume
  spacing^3 of its mass, and none starts closer to the box's faces than half its pitch, the wall
  model's rest distance (docs/physics.md, "Initial state"):

  - each axis holds n = floor(2 size / pitch + GRID_SLACK) particles (at least one), centred;
  - with gravity along a block axis (`up`: the unit vector against gravity, or None), the water
    fills the box across it: each lateral pitch is widened to 2 size / n (when that is at most
    MAX_STRETCH spacings, else it stays the spacing), the vertical pitch is spacing^3 over the
    two lateral ones, and the lowest layer sits half a vertical pitch above the box's floor; what
    is left over (less than a pitch) stays at the top, under the free surface.

  Boxes that are a whole number of spacings get the plain grid of pitch `spacing`, centred.
  """
  size = np.asarray(size, dtype=float)
  pitch = np.full(3, float(spacing))
  a, along = None, None
  if up is not None:
    along = xmat.T @ np.asarray(up, dtype=float)  # up in the block's frame
    a = int(np.argmax(np.abs(along)))
    if abs(along[a]) < GRAVITY_AXIS_COS:
      a = None
  if a is not None:
    for i in range(3):
      if i == a:
        continue
      n = _fit(2 * size[i], spacing)
      if 2 * size[i] - n * spacing > GRID_SLACK * spacing and 2 * size[i] / n <= MAX_STRETCH * spacing:
        pitch[i] = 2 * size[i] / n
    if np.any(pitch != spacing):
      pitch[a] = spacing**3 / np.prod(np.delete(pitch, a))
  counts = np.array([_fit(2 * size[i], pitch[i]) for i in range(3)])
  shift = np.zeros(3)
  if a is not None:
    leftover = 2 * size[a] - counts[a] * pitch[a]
    if leftover > GRID_SLACK * pitch[a]:
      shift[a] = -np.sign(along[a]) * 0.5 * leftover
  return counts, pitch, shift


def _up(mjm) -> np.ndarray:
  g = np.asarray(mjm.opt.gravity, dtype=float)
  gmag = float(np.linalg.norm(g))
  return -g / gmag if gmag > 0 else None


def block_specs(instances: list, mjm: mujoco.MjModel, mjd: mujoco.MjData, source: str):
  """(sponge specs, water specs) of the plugin instances, with their bodies' poses at load."""
  sponges, water = [], []
  for inst in instances:
    bid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, inst.body)
    pose = (mjd.xpos[bid].copy(), mjd.xmat[bid].reshape(3, 3).copy())
    if inst.plugin == "mjsponge.sponge":
      require(inst.config, source, inst.body, "spacing")
      sponges.append(SpongeSpec(inst.body, bid, inst.config, *pose))
    elif inst.plugin == "mjsponge.fluid":
      require(inst.config, source, inst.body, "size", "spacing")
      total = int(np.prod(fluid_lattice(inst.config["size"], inst.config["spacing"], pose[1], _up(mjm))[0]))
      if total > MAX_PER_WORLD:
        raise ConfigError(
          source, inst.body, "spacing",
          f"the block needs {total} particles per world, more than the cap of {MAX_PER_WORLD}; raise the spacing",
        )
      water.append(WaterSpec(inst.body, bid, inst.config, *pose))
  for s in sponges:
    if s.config["saturation"] > 0 and not water:
      raise ConfigError(
        source, s.body, "saturation",
        "a wet sponge needs an mjsponge.fluid block in the scene: its keys give the water's material",
      )
  return sponges, water
