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
  worlds: wp.array(dtype=int),  # (nquery,) the world each query walks
  cell_start: wp.array(dtype=int),
  cell_end: wp.array(dtype=int),
  order_cell: wp.array2d(dtype=int),  # (nquery, n): when each sorted entry was visited cell by cell (-1: never)
  order_run: wp.array2d(dtype=int),  # the same, one thread walking the runs
  by_lanes: wp.array2d(dtype=int),  # times each entry is visited over runs, each lane taking its share
  bad: wp.array(dtype=int),  # (nquery,) entries visited outside the sorted arrays
):
  i = wp.tid()
  nb = neighbourhood(grid, worlds[i], queries[i], reach)
  seq = int(0)
  for q in range(nb.count):
    cell = neighbour_cell(grid, nb, q)
    for j in range(cell_start[cell], cell_end[cell]):
      order_cell[i, j] = seq
      seq += 1
  n = by_lanes.shape[1]
  seq = int(0)
  for q in range(nb.runs):
    run = neighbour_run(grid, nb, q, cell_start, cell_end)
    for j in range(run[0], run[1]):
      order_run[i, j] = seq
      seq += 1
    for lane in range(LANES):
      for j in range(run[0] + lane, run[1], LANES):
        if j < 0 or j >= n:
          bad[i] += 1
        else:
          by_lanes[i, j] += 1


def test_runs_along_z_visit_the_entries_of_the_cells_around_a_point_in_the_same_order():
  """Two worlds of points in a few clusters each, so that most cells are empty and runs start, end
  and lie wholly in empty cells. From every query (inside the clusters, between them, at the
  grid's faces, in either world) one thread walking the runs visits exactly the entries of the
  cell-by-cell walk in the same order (the CPU's sums stay bit for bit what they were), and lanes
  sharing each run visit each of them once, never outside the sorted arrays."""
  rng = np.random.default_rng(3)
  grid = make_grid(np.zeros(3), np.array([0.10, 0.08, 0.12]), 0.01)
  centres = [np.array([[0.02, 0.02, 0.03], [0.07, 0.05, 0.09], [0.05, 0.075, 0.005]]),
             np.array([[0.08, 0.01, 0.11], [0.03, 0.06, 0.06]])]
  n = 120
  pts = [np.concatenate([c + rng.normal(0.0, 0.006, (n // len(cs), 3)) for c in cs]) for cs in centres]
  device = wp.get_device("cpu")
  cells = CellSort(grid, 2, n, device)
  cells.bin(wp.array(np.concatenate(pts).astype(np.float32), dtype=wp.vec3, device=device))
  queries = np.concatenate([np.concatenate(centres), rng.uniform(-0.01, 0.13, (80, 3))]).astype(np.float32)
  worlds = np.concatenate([np.zeros(3), np.ones(2), rng.integers(0, 2, 80)]).astype(np.int32)
  for reach in (1, 2):
    order_cell = wp.full((len(queries), 2 * n), -1, dtype=int, device=device)
    order_run = wp.full((len(queries), 2 * n), -1, dtype=int, device=device)
    by_lanes = wp.zeros((len(queries), 2 * n), dtype=int, device=device)
    bad = wp.zeros(len(queries), dtype=int, device=device)
    wp.launch(_walks, dim=len(queries),
              inputs=[grid, reach, wp.array(queries, dtype=wp.vec3, device=device), wp.array(worlds, dtype=int, device=device),
                      cells.cell_start, cells.cell_end],
              outputs=[order_cell, order_run, by_lanes, bad], device=device)
    assert bad.numpy().sum() == 0
    oc, orun, lanes = order_cell.numpy(), order_run.numpy(), by_lanes.numpy()
    np.testing.assert_array_equal(orun, oc)
    np.testing.assert_array_equal(lanes, (oc >= 0).astype(int))
    # each query sees only its own world's points; some see none at all, others many
    first = np.arange(2 * n) < n
    seen = oc >= 0
    assert not (seen[worlds == 0][:, ~first]).any() and not (seen[worlds == 1][:, first]).any()
    count = seen.sum(axis=1)
    assert (count == 0).any() and count.max() >= 20
