"""The uniform cell grid that bins particles and sponge nodes for neighbour search.

One grid per fluid, cell size = the SPH kernel support, so the neighbours of a point lie in the
27 cells around its own. Points are sorted by a key (world, cell) with a radix sort and each
cell's range in the sorted order is found by `cell_ranges`; the fluid, the sponge's control
nodes and the renderer each keep their own sort over the same grid.
"""

from __future__ import annotations

import numpy as np
import warp as wp


@wp.struct
class Grid:
  """Uniform cell grid over the fluid domain, cell size = kernel support."""

  origin: wp.vec3
  inv_cell: float
  nx: int
  ny: int
  nz: int
  ncell: int  # cells per world


def make_grid(lo: np.ndarray, hi: np.ndarray, cell: float) -> Grid:
  """A grid covering the box [lo, hi] (m) with cubic cells of edge `cell` (m)."""
  g = Grid()
  dims = np.maximum(np.ceil((np.asarray(hi) - np.asarray(lo)) / cell).astype(int), 1)
  g.origin = wp.vec3(*lo)
  g.inv_cell = 1.0 / cell
  g.nx, g.ny, g.nz = (int(v) for v in dims)
  g.ncell = int(np.prod(dims))
  return g


@wp.func
def cell_coords(grid: Grid, x: wp.vec3):
  """The cell holding x; points outside the grid go to its border cells."""
  u = (x - grid.origin) * grid.inv_cell
  i = wp.clamp(int(wp.floor(u[0])), 0, grid.nx - 1)
  j = wp.clamp(int(wp.floor(u[1])), 0, grid.ny - 1)
  k = wp.clamp(int(wp.floor(u[2])), 0, grid.nz - 1)
  return wp.vec3i(i, j, k)


@wp.func
def cell_index(grid: Grid, worldid: int, a: int, b: int, c: int):
  return worldid * grid.ncell + (a * grid.ny + b) * grid.nz + c


@wp.kernel
def cell_keys(
  grid: Grid,
  n: int,
  x_in: wp.array(dtype=wp.vec3),  # (nworld * n,)
  keys_out: wp.array(dtype=int),
  values_out: wp.array(dtype=int),
):
  worldid, k = wp.tid()
  i = worldid * n + k
  c = cell_coords(grid, x_in[i])
  keys_out[i] = cell_index(grid, worldid, c[0], c[1], c[2])
  values_out[i] = i


@wp.kernel
def cell_ranges(
  count: int,
  keys_in: wp.array(dtype=int),  # sorted
  start_out: wp.array(dtype=int),  # (nworld * ncell,), zeroed before
  end_out: wp.array(dtype=int),
):
  i = wp.tid()
  key = keys_in[i]
  if i == 0 or keys_in[i - 1] != key:
    start_out[key] = i
  if i == count - 1 or keys_in[i + 1] != key:
    end_out[key] = i + 1
