"""The water's reconstructed surface (mjsponge.render.surface, splashsurf) and its USD export
(`UsdRecorder(water="surface"|"both")`, `mjsponge export --water surface`)."""

import os
import sys

import numpy as np
import pytest

pytest.importorskip("pysplashsurf")
from mjsponge.render import surface  # noqa: E402  pylint: disable=wrong-import-position

MODELS = os.path.join(os.path.dirname(__file__), "..", "models")
DX = 0.005  # m
N = 12  # particles along each edge of the block


def _block(n=N, dx=DX, origin=(0.1, -0.2, 0.3)):
  """A cube of water: n^3 particles on the lattice, its faces half a spacing beyond the outer ones."""
  g = (np.arange(n) + 0.5) * dx
  x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
  lo = np.asarray(origin, dtype=np.float64)
  return x + lo, lo, lo + n * dx


def _volume(v, tri):
  """Enclosed volume by the divergence theorem (positive for an outward winding)."""
  v = np.asarray(v, dtype=np.float64)
  a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
  return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _closed_edges(tri):
  """Whether every directed edge appears once and its reverse once: closed, consistently wound."""
  e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]).astype(np.int64)
  key = e[:, 0] * (int(e.max()) + 1) + e[:, 1]
  rev = e[:, 1] * (int(e.max()) + 1) + e[:, 0]
  return len(np.unique(key)) == len(key) and np.isin(rev, key).all()


def _winding(v, tri, q):
  """Winding numbers of the closed mesh (v, tri) at points q: 1 inside, 0 outside (solid angles,
  Van Oosterom and Strackee)."""
  a, b, c = (np.asarray(v, np.float64)[tri[:, i]][None] - np.asarray(q, np.float64)[:, None] for i in range(3))
  la, lb, lc = (np.linalg.norm(e, axis=2) for e in (a, b, c))
  det = np.einsum("qti,qti->qt", a, np.cross(b, c))
  den = la * lb * lc + np.einsum("qti,qti->qt", a, b) * lc + np.einsum("qti,qti->qt", b, c) * la + np.einsum("qti,qti->qt", c, a) * lb
  return (2.0 * np.arctan2(det, den)).sum(axis=1) / (4.0 * np.pi)


def _face_distance(v, lo, hi):
  """Each vertex's distance to the nearest face plane of the box [lo, hi]."""
  return np.minimum(np.abs(v - lo), np.abs(v - hi)).min(axis=1)


@pytest.mark.parametrize("iters, vol_tol, face_tol", [(0, 0.03, 0.25), (surface.SMOOTHING_ITERS, 0.10, 1.0)])
def test_block_of_water_reconstructs_to_its_cube(iters, vol_tol, face_tol):
  x, lo, hi = _block()
  v, tri, n = surface.reconstruct_surface(x, DX, 2 * DX, smoothing_iters=iters, normals=True)
  assert v.dtype == np.float32 and tri.dtype == np.int32 and v.shape == n.shape
  assert len(tri) > 0 and tri.min() >= 0 and tri.max() < len(v)
  assert _closed_edges(tri)
  want = (N * DX) ** 3
  # raw marching cubes keeps the volume to a few %; smoothing rounds the 12 edges and 8 corners
  assert _volume(v, tri) == pytest.approx(want, rel=vol_tol)
  assert _face_distance(v, lo, hi).max() < face_tol * DX
  # the surface covers each face: vertices reach out to within a tenth of a spacing of all six
  assert np.abs(v.min(0) - lo).max() < 0.1 * DX + (0.0 if iters == 0 else 0.4 * DX)
  assert np.abs(v.max(0) - hi).max() < 0.1 * DX + (0.0 if iters == 0 else 0.4 * DX)
  # normals: unit, pointing away from the block's centre
  np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-5)
  assert (np.einsum("ij,ij->i", n, v - 0.5 * (lo + hi)) > 0).all()


def test_resolution_and_isolated_drops():
  x, lo, hi = _block(n=8)
  drop = hi + 10 * DX  # one particle far from the block: spray, kept as a small closed blob
  v, tri = surface.reconstruct_surface(np.vstack([x, drop, [np.nan] * 3]), DX)
  near_drop = np.linalg.norm(v - drop, axis=1) < 2 * DX
  assert near_drop.any()
  assert (_face_distance(v[~near_drop], lo, hi) < DX).all()
  assert _closed_edges(tri)
  # a finer grid, more triangles, the same volume (to the raw marching cubes' few %)
  coarse = surface.reconstruct_surface(x, DX, cell=0.75, smoothing_iters=0)
  fine = surface.reconstruct_surface(x, DX, cell=0.3, smoothing_iters=0)
  assert len(fine[1]) > 2 * len(coarse[1])
  assert _volume(*fine) == pytest.approx((8 * DX) ** 3, rel=0.03)
  assert _volume(*coarse) == pytest.approx((8 * DX) ** 3, rel=0.06)


def test_bad_input_and_empty():
  v, tri = surface.reconstruct_surface(np.zeros((0, 3)), DX)
  assert v.shape == (0, 3) and tri.shape == (0, 3)
  with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
    surface.reconstruct_surface(np.zeros((4, 2)), DX)
  with pytest.raises(ValueError, match="spacing"):
    surface.reconstruct_surface(np.zeros((4, 3)), 0.0)
  with pytest.raises(ValueError, match="iso"):
    surface.reconstruct_surface(np.zeros((4, 3)), DX, iso=1.5)


def test_missing_splashsurf_says_how_to_install(monkeypatch, tmp_path, capsys):
  pytest.importorskip("pxr")
  from mjsponge import cli

  monkeypatch.setitem(sys.modules, "pysplashsurf", None)
  with pytest.raises(ImportError, match=r"pip install mjsponge\[hq\]"):
    surface.reconstruct_surface(np.zeros((4, 3)), DX)
  scene = os.path.join(MODELS, "ball_on_wet_sponge.xml")
  out = tmp_path / "x.usda"
  assert cli.main(["export", scene, "--out", str(out), "--seconds", "0.01", "--water", "surface"]) == 2
  assert "pip install mjsponge[hq]" in capsys.readouterr().err
  assert not out.exists()


FPS = 250.0
FRAMES = 3


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
  """The wet-sponge clip exported with water="both", then (going on) with water="surface"."""
  pytest.importorskip("pxr")
  import mjsponge
  from mjsponge.render import usd
  from pxr import Usd

  sim = mjsponge.load(os.path.join(MODELS, "ball_on_wet_sponge.xml"), device="cpu")
  d = tmp_path_factory.mktemp("surface")
  both = usd.export_usd(sim, d / "both.usdc", fps=FPS, frames=FRAMES, progress=False, water="both")
  only = usd.export_usd(sim, d / "surface.usda", fps=FPS, frames=FRAMES, progress=False, water="surface",
                        surface={"smoothing_iters": 0})
  return sim, Usd.Stage.Open(both), Usd.Stage.Open(only)


def test_export_surface_mesh_at_every_sample(clips):
  from pxr import UsdGeom

  sim, stage, _ = clips
  fm = sim.water_model
  mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/WaterSurface/water"))
  assert mesh
  samples = [float(k) for k in range(FRAMES)]
  for attr in (mesh.GetPointsAttr(), mesh.GetNormalsAttr(), mesh.GetFaceVertexCountsAttr(), mesh.GetFaceVertexIndicesAttr()):
    assert attr.GetTimeSamples() == samples, attr.GetName()
  for k in range(FRAMES):
    v = np.asarray(mesh.GetPointsAttr().Get(k))
    tri = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(k)).reshape(-1, 3)
    assert len(v) > 0 and len(np.asarray(mesh.GetNormalsAttr().Get(k))) == len(v)
    assert (np.asarray(mesh.GetFaceVertexCountsAttr().Get(k)) == 3).all() and tri.max() < len(v)
    assert _closed_edges(tri)
    # built from the shown particles only (the points' width > 0): every vertex lies within the
    # kernel's support of one of them, none around the pore water hidden inside the sponge
    water = [UsdGeom.Points(p) for p in stage.GetPrimAtPath("/World/Water").GetChildren()]
    shown = np.concatenate([np.asarray(p.GetPointsAttr().Get(k))[np.asarray(p.GetWidthsAttr().Get(k)) > 0] for p in water])
    nearest = np.linalg.norm(v[:, None, :] - shown[None, :, :], axis=2).min(axis=1)
    assert nearest.max() < fm.params.h
    # and it wraps them: the shown particles lie inside it (winding number 1)
    inside = np.abs(_winding(v, tri, shown) - 1.0) < 0.01
    assert inside.mean() > 0.95, (k, inside.mean())


def test_export_surface_only(clips):
  from pxr import UsdGeom, UsdShade

  _, _, stage = clips
  assert not stage.GetPrimAtPath("/World/Water")  # no points written
  mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/WaterSurface/water"))
  assert mesh.GetPointsAttr().GetTimeSamples() == [float(k) for k in range(FRAMES)]
  assert mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.rightHanded
  mat, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
  assert mat.GetPath() == "/World/Looks/water_surface"
  shader = UsdShade.Shader(stage.GetPrimAtPath("/World/Looks/water_surface/surface"))
  assert shader.GetInput("ior").Get() == pytest.approx(1.33)
  validation = pytest.importorskip("pxr.UsdValidation")
  ctx = validation.ValidationContext(validation.ValidationRegistry().GetOrLoadAllValidators())
  assert not [e.GetMessage() for e in ctx.Validate(stage)]
