"""SPH smoothing kernels and the wall tables derived from them.

The cubic spline with support radius h is used throughout. Walls are treated
as the continuation of the fluid's own particle lattice into the solid
(docs/physics.md, "Walls"; a signed-distance form of Akinci boundaries): their
density, pressure and viscous contributions are functions of the distance to
the wall alone, tabulated once at load by summing the kernel over that
lattice, so they match what a fluid neighbour at the same place would give.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

PI = 3.14159265358979


@wp.func
def cubic_w(r: float, h: float):
  q = r / h
  s = 8.0 / (PI * h * h * h)
  if q <= 0.5:
    return s * (6.0 * q * q * q - 6.0 * q * q + 1.0)
  if q <= 1.0:
    t = 1.0 - q
    return 2.0 * s * t * t * t
  return 0.0


@wp.func
def cubic_dw(r: float, h: float):
  """dW/dr."""
  q = r / h
  s = 8.0 / (PI * h * h * h * h)
  if q <= 0.5:
    return s * (18.0 * q * q - 12.0 * q)
  if q <= 1.0:
    t = 1.0 - q
    return -6.0 * s * t * t
  return 0.0


@wp.func
def cohesion_c(r: float, h: float):
  """Akinci et al. 2013 cohesion spline (both branches as published)."""
  s = 32.0 / (PI * wp.pow(h, 9.0))
  t = (h - r) * (h - r) * (h - r) * r * r * r
  if r > 0.5 * h and r <= h:
    return s * t
  if r > 0.0 and r <= 0.5 * h:
    return s * (2.0 * t - wp.pow(h, 6.0) / 64.0)
  return 0.0


def cubic_w_host(r, h):
  """`cubic_w` on the host, for numpy arrays or floats."""
  q = r / h
  s = 8.0 / (np.pi * h**3)
  return np.where(q <= 0.5, s * (6 * q**3 - 6 * q**2 + 1), np.where(q <= 1.0, 2 * s * (1 - q) ** 3, 0.0))


def _np_dw(r, h):
  q = r / h
  s = 8.0 / (np.pi * h**4)
  return np.where(q <= 0.5, s * (18 * q**2 - 12 * q), np.where(q <= 1.0, -6 * s * (1 - q) ** 2, 0.0))


@dataclasses.dataclass
class WallTable:
  """Functions of the distance d to a wall, sampled on [d0, d0 + (n-1) step].

  psi: the wall's share of a particle's density (wall density / rho0), see wall_table.
  dpsi: d psi / d d (negative: the wall is denser closer in).
  visc_n, visc_t: normal and tangential components of the viscous tensor
    sum_b V_b W'(r) / (r (r^2 + eps)) x_ib x_ib^T (negative).
  hyd_n, hyd_t: normal and tangential components of sum_b V_b grad_i W_ib (x_b - x_i)^T, the
    share of a fluid neighbour's hydrostatic pressure gradient that the wall's lattice supplies.
  """

  d0: float
  step: float
  psi: np.ndarray
  dpsi: np.ndarray
  visc_n: np.ndarray
  visc_t: np.ndarray
  hyd_n: np.ndarray
  hyd_t: np.ndarray


def wall_table(spacing: float, h: float, n: int = 96) -> WallTable:
  dx = spacing
  d0 = -0.5 * dx
  ds = (h - d0) / (n - 1)
  d = d0 + ds * np.arange(n)
  reach = int(np.ceil(h / dx)) + 2
  offs = (np.arange(4) + 0.5) / 4.0
  ij = np.arange(-reach, reach + 1)
  k = np.arange(0, int(np.ceil((h + dx) / dx)) + 2)
  eps = 0.01 * (0.5 * h) ** 2
  psi = np.zeros(n)
  dpsi = np.zeros(n)
  vn = np.zeros(n)
  vt = np.zeros(n)
  hn = np.zeros(n)
  ht = np.zeros(n)
  for ox in offs:
    for oy in offs:
      bx, by, bz = np.meshgrid((ij + ox) * dx, (ij + oy) * dx, -(k + 0.5) * dx, indexing="ij")
      bx, by, bz = bx.ravel(), by.ravel(), bz.ravel()
      for a, da in enumerate(d):
        rz = da - bz
        r = np.sqrt(bx**2 + by**2 + rz**2)
        w = cubic_w_host(r, h)
        dw = _np_dw(r, h)
        safe = np.maximum(r, 1e-12)
        psi[a] += w.sum()
        dpsi[a] += (dw * rz / safe).sum()
        f = dw / (safe * (r**2 + eps))
        vn[a] += (f * rz**2).sum()
        vt[a] += (f * 0.5 * (bx**2 + by**2)).sum()
        g = np.abs(dw) / safe  # grad_i W . (x_b - x_i) along one axis = |W'| dx_axis^2 / r
        hn[a] += (g * rz**2).sum()
        ht[a] += (g * 0.5 * (bx**2 + by**2)).sum()
  norm = dx**3 / len(offs) ** 2
  psi, dpsi, vn, vt, hn, ht = psi * norm, dpsi * norm, vn * norm, vt * norm, hn * norm, ht * norm
  # With the energy-consistent wall force (p_i / rho_i^2 once) the raw share psi pushes too
  # weakly, and the first layer would sit over-compressed. The share is scaled by lam and shifted
  # by s so that the fluid's rest lattice (layers at d_k = (k + 1/2) dx) is in equilibrium at
  # the wall: its density is right at d = dx/2, lam psi(dx/2 + s) = psi(dx/2), and the wall
  # carries the full pressure, sum_k lam |psi'(d_k + s)| dx = 1.
  layers = (np.arange(int(np.ceil(h / dx)) + 1) + 0.5) * dx
  rest = np.interp(0.5 * dx, d, psi)

  def shifted(lam):
    shift = np.interp(-rest / lam, -psi, d) - 0.5 * dx  # psi decreases with d
    return shift, lam * dx * np.abs(np.interp(layers + shift, d, dpsi, right=0.0)).sum()

  lo, hi = 1.0, 8.0
  for _ in range(60):
    lam = 0.5 * (lo + hi)
    if shifted(lam)[1] < 1.0:
      lo = lam
    else:
      hi = lam
  shift = shifted(lam)[0]
  psi_eff = lam * np.interp(d + shift, d, psi, right=0.0)
  dpsi_eff = lam * np.interp(d + shift, d, dpsi, right=0.0)
  return WallTable(d0, ds, psi_eff, dpsi_eff, vn, vt, hn, ht)


@wp.func
def table_lookup(table: wp.array(dtype=float), d0: float, step: float, d: float):
  n = table.shape[0]
  u = (d - d0) / step
  u = wp.clamp(u, 0.0, float(n - 1) - 1.0e-4)
  i = int(u)
  f = u - float(i)
  return table[i] * (1.0 - f) + table[i + 1] * f
