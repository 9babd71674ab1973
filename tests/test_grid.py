"""The cell grid's neighbour walks: runs of cells along z against a walk cell by cell."""

import numpy as np
import warp as wp

from mjsponge.grid import CellSort, Grid, make_grid, neighbour_cell, neighbour_run, neighbourhood

LANES = 4  # threads sharing a walk on a card; here one thread plays each lane in turn


@wp.kernel
def _walks(
  grid: Grid,
  reach: int,
  queries: wp.array(dtype=wp.vec3),
  cell_start: wp.array(dtype=int),
  cell_end: wp.array(dtype=int),
  by_cell: wp.array2d(dtype=int),  # (nquery, n): times each sorted entry is visited cell by cell
  by_run: wp.array2d(dtype=int),  # the same over runs, each lane's share of every run
  bad: wp.array(dtype=int),  # (nquery,) entries visited outside the sorted arrays
):
  i = wp.tid()
  nb = neighbourhood(grid, 0, queries[i], reach)
  for q in range(nb.count):
    cell = neighbour_cell(grid, nb, q)
    for j in range(cell_start[cell], cell_end[cell]):
      by_cell[i, j] += 1
  n = by_run.shape[1]
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, cell_start, cell_end)
    for lane in range(LANES):
      for j in range(run[0] + lane, run[1], LANES):
        if j < 0 or j >= n:
          bad[i] += 1
        else:
          by_run[i, j] += 1


def test_runs_along_z_visit_the_entries_of_the_cells_around_a_point_once_each():
  """Points in a few clusters leave most cells empty, so runs start, end and lie wholly in empty
  cells; from every query (inside the clusters, between them, at the grid's faces) the runs visit
  exactly the entries the cell-by-cell walk visits, each once, with every lane's share in range."""
  rng = np.random.default_rng(3)
  grid = make_grid(np.zeros(3), np.array([0.10, 0.08, 0.12]), 0.01)
  centres = np.array([[0.02, 0.02, 0.03], [0.07, 0.05, 0.09], [0.05, 0.075, 0.005]])
  pts = np.concatenate([c + rng.normal(0.0, 0.006, (40, 3)) for c in centres]).astype(np.float32)
  device = wp.get_device("cpu")
  cells = CellSort(grid, 1, len(pts), device)
  cells.bin(wp.array(pts, dtype=wp.vec3, device=device))
  queries = np.concatenate([centres, rng.uniform(-0.01, 0.13, (60, 3))]).astype(np.float32)
  for reach in (1, 2):
    by_cell = wp.zeros((len(queries), len(pts)), dtype=int, device=device)
    by_run = wp.zeros_like(by_cell)
    bad = wp.zeros(len(queries), dtype=int, device=device)
    wp.launch(_walks, dim=len(queries),
              inputs=[grid, reach, wp.array(queries, dtype=wp.vec3, device=device), cells.cell_start, cells.cell_end],
              outputs=[by_cell, by_run, bad], device=device)
    assert bad.numpy().sum() == 0
    c, r = by_cell.numpy(), by_run.numpy()
    assert c.max() == 1 and c.sum() > 0
    np.testing.assert_array_equal(r, c)
    # some queries see nothing at all (their runs are all empty), others many points
    seen = c.sum(axis=1)
    assert (seen == 0).any() and seen.max() >= 20
