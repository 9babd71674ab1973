"""Views of one water block or one sponge across all worlds: what users read and write.

Every getter takes `backend`: "numpy" (a host copy, the default), "warp" (a `wp.array` view of
the live state on the simulation's device, no copy) or "torch" (the same memory as a torch
tensor, through `wp.to_torch`; needs torch). Shapes are (nworld, count[, 3]) in a fixed order:
the block's particles or the sponge's nodes in load order. Units are SI (m, m/s, kg, Pa).

Sponge arrays alias the solver's state. The water's particles are re-sorted by cell every
substep; its views alias the stable-order copy that the step writes at its end and reads back
at its start, so a write through a "warp" or "torch" view is what the next step starts from.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .geometry import enclosed_volume

BACKENDS = ("numpy", "warp", "torch")


def _out(arr: wp.array, backend: str):
  if backend == "warp":
    return arr
  if backend == "torch":
    try:
      return wp.to_torch(arr)
    except ImportError:
      raise ImportError("backend='torch' needs PyTorch: pip install torch") from None
  if backend == "numpy":
    # a copy: on the CPU device wp.array.numpy() aliases the live simulation state
    return arr.numpy().copy()
  raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")


def _block(flat: wp.array, nworld: int, n: int, start: int, stop: int) -> wp.array:
  """(nworld, stop - start) view of a flat (nworld * n,) array."""
  return flat.reshape((nworld, n))[:, start:stop]


def _assign(dst: wp.array, values, dtype=wp.vec3):
  """Writes values, broadcast to dst's shape, into the (possibly strided) view dst."""
  shape = dst.shape + ((3,) if dtype == wp.vec3 else ())
  a = np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=np.float32), shape))
  wp.copy(dst, wp.array(a, dtype=dtype, device=dst.device))


class FluidView:
  """One fluid block (`mjsponge.fluid` on a body, or a wet sponge's '<sponge>:pores')."""

  def __init__(self, sim, block):
    self._sim, self.block = sim, block
    self.name = block.name
    self.count = block.stop - block.start

  def _view(self, flat: wp.array) -> wp.array:
    s = self._sim
    return _block(flat, s.nworld, s.water_model.n, self.block.start, self.block.stop)

  @property
  def particle_mass(self) -> float:
    """Mass of one particle in world 0, kg (`particle_masses()` per world)."""
    return float(self.particle_masses()[0])

  def particle_masses(self) -> np.ndarray:
    """Mass of one particle, kg, (nworld,)."""
    from .water.model import particle_mass  # pylint: disable=import-outside-toplevel

    return particle_mass(self._sim.water_model, self._sim.nworld)

  def positions(self, backend: str = "numpy"):
    """Particle positions, m, (nworld, count, 3)."""
    return _out(self._view(self._sim.water_state.x_ordered), backend)

  def velocities(self, backend: str = "numpy"):
    """Particle velocities, m/s, (nworld, count, 3)."""
    return _out(self._view(self._sim.water_state.v_ordered), backend)

  def densities(self) -> np.ndarray:
    """SPH density at each particle from the last substep, kg/m^3, (nworld, count)."""
    return self._unsorted(self._sim.water_state.rho)

  def pressures(self) -> np.ndarray:
    """Pressure at each particle from the last substep, Pa, (nworld, count)."""
    return self._unsorted(self._sim.water_state.p)

  def _unsorted(self, arr: wp.array) -> np.ndarray:
    # per-substep values sit in the cell order of the last substep, whose slots pid names
    s = self._sim
    n = s.water_model.n
    a = arr.numpy().reshape(s.nworld, n)
    pid = s.water_state.pid.numpy().reshape(s.nworld, n)
    out = np.empty_like(a)
    np.put_along_axis(out, pid, a, axis=1)
    return out[:, self.block.start : self.block.stop].copy()

  def set_positions(self, x):
    """Sets the block's particle positions (m); x broadcasts to (nworld, count, 3)."""
    _assign(self._view(self._sim.water_state.x_ordered), x)

  def set_velocities(self, v):
    """Sets the block's particle velocities (m/s); v broadcasts to (nworld, count, 3)."""
    _assign(self._view(self._sim.water_state.v_ordered), v)

  def mass(self) -> np.ndarray:
    """Total mass of the block's particles, kg, (nworld,)."""
    return self.count * self.particle_masses()


class SpongeView:
  """One sponge (`mjsponge.sponge` on a body) across all worlds."""

  def __init__(self, sim, block, index: int):
    self._sim, self.block = sim, block
    self.name = block.name
    self.count = block.stop - block.start
    self._index = index
    self.rest_volume = float(enclosed_volume(self.rest_positions()[:1], block.lattice.surface)[0])  # m^3

  def _view(self, flat: wp.array) -> wp.array:
    s = self._sim
    return _block(flat, s.nworld, s.sponge_model.nnode, self.block.start, self.block.stop)

  def positions(self, backend: str = "numpy"):
    """Node positions, m, (nworld, count, 3)."""
    return _out(self._view(self._sim.sponge_state.x), backend)

  def velocities(self, backend: str = "numpy"):
    """Node velocities, m/s, (nworld, count, 3)."""
    return _out(self._view(self._sim.sponge_state.v), backend)

  def saturation(self, backend: str = "numpy"):
    """Pore saturation at each node from the last substep, in [0, 1], (nworld, count).

    The water's density around the node over what full pores give there: porosity x rest density
    x the share of the node's kernel its sponge fills at rest (about 1 inside, a half at a face),
    so a soaked sponge reads 1 at its faces too (0 in a scene without water).
    """
    return _out(self._view(self._sim.sponge_state.saturation), backend)

  def set_positions(self, x):
    """Sets the node positions (m); x broadcasts to (nworld, count, 3). Pinned nodes follow
    their geom again at the next substep."""
    _assign(self._view(self._sim.sponge_state.x), x)

  def set_velocities(self, v):
    """Sets the node velocities (m/s); v broadcasts to (nworld, count, 3)."""
    _assign(self._view(self._sim.sponge_state.v), v)

  def rest_positions(self) -> np.ndarray:
    """Node positions at load (world frame), m, (nworld, count, 3)."""
    r = self._sim.sponge_model.rest[self.block.start : self.block.stop]
    return np.broadcast_to(r, (self._sim.nworld,) + r.shape).copy()

  def surface_triangles(self) -> np.ndarray:
    """(ntri, 3) node indices of the closed outer surface, wound outwards (same in every world)."""
    return self.block.lattice.surface.copy()

  def tets(self) -> np.ndarray:
    """(ntet, 4) node indices of the lattice tetrahedra."""
    return self.block.lattice.tets.copy()

  def volume(self) -> np.ndarray:
    """Current enclosed volume, m^3, (nworld,)."""
    return enclosed_volume(self.positions(), self.block.lattice.surface)

  def mass(self) -> np.ndarray:
    """Dry mass, kg, (nworld,)."""
    m = self._sim.sponge_model.block_mass[:, self._index]
    return np.broadcast_to(m, (self._sim.nworld,)).copy()

  def absorbed_mass(self) -> np.ndarray:
    """Mass of the water particles inside the sponge's current (deformed) surface, kg, (nworld,)."""
    if self._sim.absorbed is None:
      return np.zeros(self._sim.nworld)
    return self._sim.absorbed()[:, self._index]
