"""Structs and specs shared by the loaders, the solvers and the couplings.

Nothing here imports a solver: the water, the sponge and the couplings all import this module,
so that neither solver needs the other's types.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
import warp as wp

INT_MAX = 2147483647  # "never" in the step counters of Health


@wp.struct
class Health:
  """First MuJoCo step at which a world went wrong (INT_MAX: never), arrays (nworld,)."""

  nan_step: wp.array(dtype=int)  # a NaN or infinite position or velocity
  escape_step: wp.array(dtype=int)  # a fluid particle left the domain
  speed_step: wp.array(dtype=int)  # a sponge deformed faster than the scene explains (`divergence`)
  step: wp.array(dtype=int)  # MuJoCo steps taken since load or reset


def make_health(nworld: int, device) -> Health:
  h = Health()
  h.nan_step = wp.full(nworld, INT_MAX, dtype=int, device=device)
  h.escape_step = wp.full(nworld, INT_MAX, dtype=int, device=device)
  h.speed_step = wp.full(nworld, INT_MAX, dtype=int, device=device)
  h.step = wp.zeros(nworld, dtype=int, device=device)
  return h


@dataclasses.dataclass
class BlockSpec:
  """One plugin instance as the builders take it: the carrying body's pose at load.

  body: name of the body carrying the instance (also the block's public name).
  body_id: MuJoCo body id, or -1 for blocks without a body (a wet sponge's pore water).
  config: the instance's typed config (every key of its plugin, defaults filled in).
  xpos: (3,) body position at load, m; xmat: (3, 3) body orientation at load.
  """

  body: str
  body_id: int
  config: dict
  xpos: np.ndarray
  xmat: np.ndarray


@dataclasses.dataclass
class WaterSpec(BlockSpec):
  """A fluid block: a box of `config["size"]` around the body, or explicit particles.

  points: (n, 3) world positions of the block's particles at load (pore water placed by the
  pore coupling), or None for a box block.
  """

  points: Optional[np.ndarray] = None


@dataclasses.dataclass
class SpongeSpec(BlockSpec):
  """A sponge: a lattice of `config["size"]` (or the geom or mesh `config["shape"]`) on the body."""
