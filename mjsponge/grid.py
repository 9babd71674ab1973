"""The uniform cell grid that bins particles and sponge nodes for neighbour search.

One grid per fluid, cell size = the SPH kernel support, so the neighbours of a point lie in the
27 cells around its own. Points are sorted by a key (world, cell) with a radix sort and each
cell's range in the sorted order is found by `cell_ranges` (`bin_points` runs the sequence); the
fluid, the sponges' control nodes and the renderer each keep their own sort over the same grid.

The neighbour loops of the step walk the cells around a point as runs along z (`neighbour_run`):

    nb = neighbourhood(grid, worldid, x, reach)
    for q in range(nb.runs):
      r = neighbour_run(grid, nb, q, cell_start, cell_end)
      for j in range(r[0], r[1]):
        ...

or cell by cell (`neighbour_cell`, over `nb.count`). Either way the entries come in x-major,
z-minor order, the same in every kernel (results are reproducible bit for bit on the CPU).
"""

from __future__ import annotations

import numpy as np
import warp as wp

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})


@wp.struct
class Grid:
  """Uniform cell grid over the fluid domain, cell size = kernel support."""

  origin: wp.vec3
  inv_cell: float
  nx: int
  ny: int
  nz: int
  ncell: int  # cells per world


@wp.struct
class Neighbourhood:
  """The block of cells within `reach` cells of a point's own, clipped to the grid."""

  lo: wp.vec3i  # first cell of the block
  span: wp.vec3i  # cells along each axis
  count: int  # cells in the block
  runs: int  # runs of cells along z in the block (`neighbour_run`)
  base: int  # first cell index of the point's world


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


@wp.func
def neighbourhood(grid: Grid, worldid: int, x: wp.vec3, reach: int):
  """The cells within `reach` cells (per axis) of the one holding x, in world `worldid`."""
  c = cell_coords(grid, x)
  lo = wp.vec3i(wp.max(c[0] - reach, 0), wp.max(c[1] - reach, 0), wp.max(c[2] - reach, 0))
  hi = wp.vec3i(wp.min(c[0] + reach + 1, grid.nx), wp.min(c[1] + reach + 1, grid.ny), wp.min(c[2] + reach + 1, grid.nz))
  nb = Neighbourhood()
  nb.lo = lo
  nb.span = hi - lo
  nb.count = nb.span[0] * nb.span[1] * nb.span[2]
  nb.runs = nb.span[0] * nb.span[1]
  nb.base = worldid * grid.ncell
  return nb


@wp.func
def neighbour_cell(grid: Grid, nb: Neighbourhood, q: int):
  """Global index of the q-th cell (0 <= q < nb.count) of the neighbourhood."""
  cz = q % nb.span[2]
  t = q // nb.span[2]
  b = t % nb.span[1]
  a = t // nb.span[1]
  return nb.base + ((nb.lo[0] + a) * grid.ny + nb.lo[1] + b) * grid.nz + nb.lo[2] + cz


@wp.func
def neighbour_run(grid: Grid, nb: Neighbourhood, q: int, cell_start: wp.array(dtype=int), cell_end: wp.array(dtype=int)):
  """The sorted entries [start, end) of the q-th run (0 <= q < nb.runs) of the neighbourhood: the
  cells along z at one (x, y), whose entries follow each other in the sorted order (a cell's index
  runs fastest along z). A walk over runs visits the entries of a walk over cells in the same order
  with a third of the loops (reach 1) and no division per cell; its lanes share runs of several
  cells rather than one cell's few entries. Empty cells hold [0, 0) (`cell_ranges`), so the run
  spans its non-empty cells; an empty run is [0, 0)."""
  b = q % nb.span[1]
  a = q // nb.span[1]
  first = nb.base + ((nb.lo[0] + a) * grid.ny + nb.lo[1] + b) * grid.nz + nb.lo[2]
  start = int(2147483647)
  end = int(0)
  for cz in range(nb.span[2]):
    s = cell_start[first + cz]
    e = cell_end[first + cz]
    start = wp.min(start, wp.where(e > s, s, 2147483647))
    end = wp.max(end, e)
  # an empty run gives [0, 0): its start must stay small, as lanes begin at start + lane
  return wp.vec2i(wp.min(start, end), end)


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


class CellSort:
  """Sort buffers for `count = nworld * n` points over a grid: keys and values (2 count, the
  radix sort's scratch) and each cell's [start, end) in the sorted order (nworld * ncell +
  extra_cells,: keys past the last cell sort points out of every range)."""

  def __init__(self, grid: Grid, nworld: int, n: int, device, extra_cells: int = 0):
    self.grid, self.nworld, self.n, self.device = grid, nworld, n, device
    count = nworld * n
    self.keys = wp.zeros(2 * count, dtype=int, device=device)
    self.values = wp.zeros(2 * count, dtype=int, device=device)  # [:count]: point slots by cell
    # one buffer, cleared by one memset per sort: its halves are the ranges' starts and ends
    ncell = nworld * grid.ncell + extra_cells
    self._ranges = wp.zeros(2 * ncell, dtype=int, device=device)
    self.cell_start, self.cell_end = self._ranges[:ncell], self._ranges[ncell:]

  def bin(self, x: wp.array):
    """Sorts the points x (nworld * n,) by cell; `values[:count]` then lists them by cell."""
    wp.launch(cell_keys, dim=(self.nworld, self.n), inputs=[self.grid, self.n, x], outputs=[self.keys, self.values], device=self.device)
    self.sort()

  def sort(self):
    """Sorts by the keys already written (values: the points' slots) and finds the cell ranges."""
    count = self.nworld * self.n
    wp.utils.radix_sort_pairs(self.keys, self.values, count)
    self._ranges.zero_()
    wp.launch(cell_ranges, dim=count, inputs=[count, self.keys], outputs=[self.cell_start, self.cell_end], device=self.device)
