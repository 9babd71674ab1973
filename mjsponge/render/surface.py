"""The water's free surface as a triangle mesh, reconstructed from the particles by splashsurf
(pysplashsurf: `pip install mjsponge[hq]`), for offline renders and the USD export.

splashsurf maps the SPH "colour field" (sum over particles of volume times kernel) onto a sparse
marching-cubes grid and takes its iso-surface; optional weighted Laplacian smoothing (Löschner et
al. 2023) and barnacle decimation take out the particle-scale bumps without shrinking thin sheets
and drops. pysplashsurf is imported here only, when used.
"""

from __future__ import annotations

import math

import numpy as np

# a particle's sphere of the lattice cell's volume: splashsurf's particle volume is (4/3) pi r^3
RADIUS_PER_SPACING = (3.0 / (4.0 * math.pi)) ** (1.0 / 3.0)
ISO = 0.6  # colour field threshold, splashsurf's default: the surface lies ~0.1 spacing outside the outer particles
CELL = 0.5  # marching cubes cell, spacings
# weighted Laplacian smoothing of the vertices (0: the raw marching cubes mesh); it rounds corners
# and edges by ~0.4 spacing at 10 iterations of 0.5-spacing cells (a 12^3 block keeps 95% of its volume)
SMOOTHING_ITERS = 10


def require_splashsurf():
  """The pysplashsurf module, or an ImportError that says how to get it."""
  try:
    import pysplashsurf  # pylint: disable=import-outside-toplevel
  except ImportError as e:
    raise ImportError(
      "the water surface needs splashsurf's Python package: pip install mjsponge[hq] "
      f"(or pip install pysplashsurf); importing it failed: {e}"
    ) from e
  return pysplashsurf


def reconstruct_surface(points, spacing: float, support: float | None = None, *, iso: float = ISO,
                        cell: float = CELL, smoothing_iters: int = SMOOTHING_ITERS, decimate: bool = True,
                        normals: bool = False):
  """The closed free surface of a set of fluid particles.

  Args:
    points: (n, 3) particle positions, m; rows that are not finite are left out.
    spacing: the particles' rest spacing, m (a particle stands for spacing^3 of water).
    support: the SPH kernel's support radius, m (the fluid's `smoothing` x spacing; default
      2 spacings, mjsponge's default). splashsurf's cubic spline reaches as far.
    iso: the colour field's threshold (1 inside, 0 far outside).
    cell: marching cubes cell size, in spacings: smaller is finer and slower.
    smoothing_iters: iterations of weighted Laplacian smoothing (0: none).
    decimate: barnacle decimation (splashsurf's cleanup of marching cubes slivers before smoothing).
    normals: also return per-vertex normals (from the colour field's gradient, smoothed).

  Returns (vertices (V, 3) float32 m, triangles (T, 3) int32, wound outwards), and normals
  (V, 3) float32 unit vectors when asked; empty arrays for no particles.
  """
  ps = require_splashsurf()
  x = np.asarray(points, dtype=np.float32)
  if x.ndim != 2 or x.shape[1] != 3:
    raise ValueError(f"reconstruct_surface: points should have shape (n, 3), got {x.shape}")
  spacing = float(spacing)
  if not spacing > 0 or not math.isfinite(spacing):
    raise ValueError(f"reconstruct_surface: spacing must be a positive length, got {spacing}")
  support = 2.0 * spacing if support is None else float(support)
  if not support > 0 or not math.isfinite(support):
    raise ValueError(f"reconstruct_surface: support must be a positive length, got {support}")
  if not cell > 0 or not 0 < iso < 1 or int(smoothing_iters) < 0:
    raise ValueError(f"reconstruct_surface: need cell > 0, 0 < iso < 1, smoothing_iters >= 0 (got {cell}, {iso}, {smoothing_iters})")
  x = np.ascontiguousarray(x[np.isfinite(x).all(axis=1)])
  empty = (np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32))
  if len(x) == 0:
    return (*empty, np.zeros((0, 3), np.float32)) if normals else empty
  r = RADIUS_PER_SPACING * spacing
  iters = int(smoothing_iters)
  # the pipeline takes its lengths in particle radii; its smoothing length is half the support.
  # rest density cancels (a particle's volume there is its mass over its own SPH density)
  mesh, _ = ps.reconstruction_pipeline(
    x, particle_radius=r, rest_density=1000.0, smoothing_length=0.5 * support / r, cube_size=cell * spacing / r,
    iso_surface_threshold=float(iso), mesh_cleanup=True, decimate_barnacles=bool(decimate) and iters > 0,
    mesh_smoothing_iters=iters or None, mesh_smoothing_weights=True, compute_normals=bool(normals),
    sph_normals=bool(normals), normals_smoothing_iters=10 if normals else None)
  tri_mesh = mesh.mesh
  v = np.asarray(tri_mesh.vertices, dtype=np.float32).reshape(-1, 3)
  t = np.asarray(tri_mesh.triangles).reshape(-1, 3)
  if len(t) and int(t.max()) >= len(v):
    raise RuntimeError(f"splashsurf returned triangle indices up to {int(t.max())} for {len(v)} vertices")
  t = t.astype(np.int32)
  if not normals:
    return v, t
  n = np.asarray(mesh.point_attributes["normals"], dtype=np.float32).reshape(-1, 3)
  norm = np.linalg.norm(n, axis=1, keepdims=True)
  n = n / np.where(norm > 0, norm, 1.0)  # splashsurf's point outwards (minus the colour field's gradient)
  return v, t, n
