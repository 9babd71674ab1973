"""Offscreen rendering: water, depth, sponge, batching, cameras, video and the render command.

Images are small (64 x 48 and the like) and every scene uses the same geom types and one light,
so that MuJoCo Warp's render kernel is compiled once for the whole file.
"""

import math
import os
import subprocess
import sys

import mujoco

import numpy as np
import pytest

import mjsponge
from mjsponge import cli, render
from mjsponge.render import video

W, H = 64, 48

# Camera looking along +y at a wall; one water block hides behind the wall, one stands in front of
# it and rises above its top edge, where only the sky is behind it. A free box sits to the side.
DEPTH_SCENE = """<mujoco>
  <extension><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <light pos="0 -0.4 0.6" dir="0 0.6 -1"/>
    <camera name="side" pos="0 -0.3 0.12" xyaxes="1 0 0 0 0 1"/>
    <geom name="wall" type="box" pos="0 0 0.1" size="0.07 0.005 0.03" rgba="0.8 0.3 0.2 1"/>
    <body name="back" pos="-0.03 0.04 0.1">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.012 0.012 0.012"/>
        <config key="spacing" value="0.005"/>
      </plugin>
    </body>
    <body name="front" pos="0.03 -0.05 0.13">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.015 0.015 0.03"/>
        <config key="spacing" value="0.005"/>
      </plugin>
    </body>
    <body name="marker" pos="-0.09 -0.05 0.09">
      <freejoint/>
      <geom name="marker" type="box" size="0.008 0.008 0.008" rgba="0.2 0.7 0.3 1"/>
    </body>
  </worldbody>
</mujoco>"""

# A flat layer of water, 4 cm deep, on a checkerboard of 4 cm squares.
LAYER_SCENE = """<mujoco>
  <extension><plugin plugin="mjsponge.fluid"/></extension>
  <asset>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.95 0.95 0.95" rgb2="0.1 0.1 0.1" width="64" height="64"/>
    <material name="checker" texture="checker" texrepeat="12.5 12.5" texuniform="true"/>
  </asset>
  <worldbody>
    <light pos="0 -0.4 0.6" dir="0 0.6 -1"/>
    <geom name="floor" type="plane" size="0.3 0.3 0.01" material="checker"/>
    <body name="water" pos="0 0 0.02">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.1 0.1 0.02"/>
        <config key="spacing" value="0.01"/>
      </plugin>
    </body>
  </worldbody>
</mujoco>"""

# A sponge between two plates; the top plate is velocity-servoed (ctrl = its speed, m/s).
SPONGE_SCENE = """<mujoco>
  <extension><plugin plugin="mjsponge.sponge"/></extension>
  <option timestep="0.002" integrator="implicitfast"/>
  <worldbody>
    <light pos="0 -0.4 0.6" dir="0 0.6 -1"/>
    <geom name="base" type="box" pos="0 0 -0.005" size="0.06 0.06 0.005" rgba="0.4 0.4 0.45 1"/>
    <body name="plate" pos="0 0 0.045">
      <joint name="plate" type="slide" axis="0 0 1"/>
      <geom name="plate" type="box" size="0.06 0.06 0.005" density="2000" rgba="0.4 0.4 0.45 1"/>
    </body>
    <body name="sponge" pos="0 0 0.02">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.04 0.03 0.02"/>
        <config key="spacing" value="0.01"/>
        <config key="damping" value="5"/>
      </plugin>
    </body>
  </worldbody>
  <actuator><velocity name="plate" joint="plate" kv="20000" ctrlrange="-0.5 0.5"/></actuator>
</mujoco>"""


def free_camera(lookat, distance, azimuth, elevation):
  cam = mujoco.MjvCamera()
  cam.type = mujoco.mjtCamera.mjCAMERA_FREE
  cam.lookat[:] = lookat
  cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
  return cam


SIDE = free_camera((0.0, 0.0, 0.12), 0.3, 90.0, 0.0)  # the same view as the scene's camera "side"


def box_pixels(r: render.Renderer, centre, half, shrink=0.6):
  """Pixel (row, column) slices of the image box around a world box shrunk by `shrink`."""
  c, h = np.asarray(centre), np.asarray(half) * shrink
  corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h + c
  p = r.project(corners)
  x0, x1 = math.ceil(p[:, 0].min()), math.floor(p[:, 0].max())
  y0, y1 = math.ceil(p[:, 1].min()), math.floor(p[:, 1].max())
  assert 0 <= x0 < x1 < r.width and 0 <= y0 < y1 < r.height, "the box is not in the picture"
  return slice(y0, y1 + 1), slice(x0, x1 + 1)


@pytest.fixture(scope="module")
def depth_scene():
  sim = mjsponge.load(DEPTH_SCENE, nworld=2, device="cpu")
  wet = render.Renderer(sim, SIDE, W, H)
  dry = render.Renderer(sim, SIDE, W, H, water=False)
  return sim, wet, dry, wet.render(), dry.render()


def test_water_is_visible_where_the_block_projects(depth_scene):
  sim, wet, _, img, img_dry = depth_scene
  # the front block's part in front of the wall: 1.5 cm wide, z from 0.10 to 0.13
  rows, cols = box_pixels(wet, (0.03, -0.05, 0.113), (0.015, 0.015, 0.012))
  diff = np.abs(img[0, rows, cols].astype(int) - img_dry[0, rows, cols]).sum(-1)
  assert (diff > 30).mean() > 0.9
  # the wall's red, seen through water, loses red to the tint
  assert img[0, rows, cols, 0].mean() < img_dry[0, rows, cols, 0].mean() - 20


def test_water_against_the_sky_refracts_and_tints(depth_scene):
  _, wet, _, img, img_dry = depth_scene
  # the front block above the wall's top (z > 0.13) has only the sky behind it
  rows, cols = box_pixels(wet, (0.03, -0.05, 0.148), (0.015, 0.015, 0.012))
  sky = img_dry[0, rows, cols].astype(int)
  water = img[0, rows, cols].astype(int)
  assert (np.abs(water - sky).sum(-1) > 20).mean() > 0.9
  # bluer than the sky it shows (red is absorbed most)
  assert (water[..., 2] - water[..., 0]).mean() > (sky[..., 2] - sky[..., 0]).mean() + 15


def test_water_behind_an_opaque_box_is_hidden(depth_scene):
  _, wet, _, img, img_dry = depth_scene
  rows, cols = box_pixels(wet, (-0.03, 0.04, 0.1), (0.012, 0.012, 0.012), shrink=1.2)
  assert wet.depth()[0, rows, cols].max() < 0.3  # the wall is what these pixels see (at y = -0.005)
  np.testing.assert_array_equal(img[0, rows, cols], img_dry[0, rows, cols])


def test_depth_is_the_nearest_surface(depth_scene):
  _, wet, dry, _, _ = depth_scene
  rows, cols = box_pixels(wet, (0.03, -0.05, 0.113), (0.015, 0.015, 0.012))
  # dry: the wall's front face, 0.295 m away; wet: the front block's face, 0.235 m
  assert np.allclose(dry.depth()[0, rows, cols], 0.295, atol=2e-3)
  assert np.all(np.abs(wet.depth()[0, rows, cols] - 0.235) < 0.006)
  assert np.isinf(dry.depth()[0, 0, 0])  # the sky


def test_refraction_displaces_the_checkerboard():
  sim = mjsponge.load(LAYER_SCENE, device="cpu")
  cam = free_camera((0.0, 0.0, 0.02), 0.35, 90.0, -40.0)
  w, h = 80, 60
  r = render.Renderer(sim, cam, w, h)
  refracting = r.render()[0]
  dry = render.Renderer(sim, cam, w, h, water=False).render()[0]
  straight = render.Renderer(sim, cam, w, h, style=render.Style(water_ior=1.0)).render()[0]
  rows, cols = box_pixels(r, (0.0, 0.0, 0.04), (0.1, 0.1, 0.0), shrink=0.5)

  def dark(img):
    lum = img.astype(float).mean(-1)
    return lum < np.median(lum[rows, cols])

  def mismatch(wet, shift):
    """Fraction of pixels whose light/dark differs from the dry floor `shift` rows lower."""
    a = dark(wet)[rows, cols]
    b = dark(dry)[rows.start + shift : rows.stop + shift, cols]
    return (a != b).mean()

  shifts = range(-5, 6)
  best = min(shifts, key=lambda s: mismatch(refracting, s))
  # seen through the water the floor looks raised: each pixel shows floor nearer to the camera,
  # lower in the dry picture
  assert best >= 1 and mismatch(refracting, 0) > 0.25
  # with the refractive index of air, the water only tints: the pattern stays where it was (but
  # for the blurred edges of the squares)
  assert mismatch(straight, 0) < 0.1 and min(shifts, key=lambda s: mismatch(straight, s)) == 0


@pytest.fixture(scope="module")
def sponge_scene():
  sim = mjsponge.load(SPONGE_SCENE, nworld=2, device="cpu")
  cam = free_camera((0.0, 0.0, 0.02), 0.25, 90.0, -20.0)
  return sim, render.Renderer(sim, cam, W, H), render.Renderer(sim, cam, W, H, sponge=False)


def sponge_mask(with_sponge, without):
  return np.abs(with_sponge.astype(int) - without).sum(-1) > 0


def test_saturated_sponge_renders_darker(sponge_scene):
  sim, r, bare = sponge_scene
  s = sim.sponges["sponge"].saturation(backend="warp")  # the live state
  sat = np.zeros(s.shape, dtype=np.float32)
  sat[1] = 1.0
  s.assign(sat)
  try:
    img, ref = r.render(), bare.render()
  finally:
    s.zero_()
  m0, m1 = sponge_mask(img[0], ref[0]), sponge_mask(img[1], ref[1])
  np.testing.assert_array_equal(m0, m1)  # same shape in both worlds
  lum0, lum1 = img[0][m0].astype(float).mean(), img[1][m1].astype(float).mean()
  assert lum1 < 0.75 * lum0


def test_sponge_looks_porous(sponge_scene):
  sim, r, bare = sponge_scene
  # at 320 x 240 a pore spans ~2.5 px; in smaller images pores finer than a pixel fade to their
  # mean darkening (drawn, they would alias into speckle)
  big = render.Renderer(sim, r.free_camera, 320, 240)
  img = big.render()[0]
  mask = sponge_mask(img, render.Renderer(sim, r.free_camera, 320, 240, sponge=False).render()[0])
  lum = img.astype(float).mean(-1)[mask]
  # yellow foam with dark pores: the sponge is yellow on the whole and its brightness is spread
  rgb = img[mask].astype(float).mean(0)
  assert rgb[0] > rgb[2] + 40 and rgb[1] > rgb[2] + 20
  assert np.percentile(lum, 90) > 1.8 * np.percentile(lum, 10)


@pytest.mark.slow
def test_sponge_silhouette_changes_when_squeezed():
  sim = mjsponge.load(SPONGE_SCENE, device="cpu")
  cam = free_camera((0.0, 0.0, 0.02), 0.25, 90.0, 0.0)
  r, bare = render.Renderer(sim, cam, W, H), render.Renderer(sim, cam, W, H, sponge=False)
  before = sponge_mask(r.render()[0], bare.render()[0])
  sim.data.ctrl.fill_(-0.1)  # the plate comes down at 10 cm/s
  sim.step(60)
  after = sponge_mask(r.render()[0], bare.render()[0])
  top = lambda m: np.nonzero(m.any(1))[0].min()
  assert after.sum() < 0.85 * before.sum()
  assert top(after) > top(before) + 1  # the top edge came down
  # squeezed foam bulges sideways
  width = lambda m: m.any(0).sum()
  assert width(after) >= width(before)


def test_two_worlds_in_different_states_give_different_images(depth_scene):
  sim, wet, _, img, _ = depth_scene
  np.testing.assert_array_equal(img[0], img[1])
  qpos = sim.data.qpos.numpy()
  moved = qpos.copy()
  moved[1, 0] += 0.04  # world 1's free box slides along x
  sim.data.qpos.assign(moved)
  try:
    out = wet.render()
  finally:
    sim.data.qpos.assign(qpos)
  np.testing.assert_array_equal(out[0], img[0])
  assert (np.abs(out[1].astype(int) - img[1]).sum(-1) > 30).sum() > 10


def test_named_camera_matches_the_same_free_camera(depth_scene):
  sim, wet, _, img, _ = depth_scene
  named = sim.render("side", W, H)
  assert named.shape == (2, H, W, 3) and named.dtype == np.uint8
  assert (np.abs(named.astype(int) - img).max(-1) > 8).mean() < 0.01
  # no camera given: the scene's first camera
  np.testing.assert_array_equal(render.render(sim, None, W, H), named)


def test_default_camera_frames_the_scene():
  sim = mjsponge.load(LAYER_SCENE.replace('<geom name="floor"', '<geom name="floor" group="3"'), device="cpu")
  r = render.Renderer(sim, None, W, H)
  img = r.render()
  assert r.camera_id == -1
  # all of the water's top face lies inside the picture
  corners = np.array([[sx, sy, 0.04] for sx in (-0.1, 0.1) for sy in (-0.1, 0.1)])
  p = r.project(corners)
  assert np.all((p[:, 0] > 0) & (p[:, 0] < W - 1) & (p[:, 1] > 0) & (p[:, 1] < H - 1))
  assert (np.isfinite(r.depth()[0])).mean() > 0.1 and img.std() > 5


def test_bad_camera_and_size_are_named(depth_scene):
  sim = depth_scene[0]
  with pytest.raises(ValueError, match="no camera named 'top'.*'side'"):
    render.Renderer(sim, "top", W, H)
  with pytest.raises(ValueError, match="camera index 3"):
    render.Renderer(sim, 3, W, H)
  with pytest.raises(ValueError, match="width"):
    render.Renderer(sim, None, 0, H)
  with pytest.raises(TypeError, match="height"):
    render.Renderer(sim, None, W, 4.5)


def test_video_has_the_requested_frames_and_size(tmp_path):
  sim = mjsponge.load(DEPTH_SCENE, nworld=2, device="cpu")
  tiled = video.write_video(sim, tmp_path / "tiled.mp4", frames=3, fps=50, width=W, height=H, camera=SIDE, progress=False)
  assert video.read_video(tiled[0]).shape == (3, H, 2 * W, 3)
  assert sim.time == pytest.approx(2 * 10 * sim.timestep)  # 50 fps at 2 ms: 10 steps a frame
  paths = video.write_video(sim, tmp_path / "w.mp4", seconds=0.04, fps=50, width=W, height=H, separate=True,
                            progress=False)
  assert [p.rsplit("/", 1)[1] for p in paths] == ["w_world0.mp4", "w_world1.mp4"]
  for p in paths:
    assert video.read_video(p).shape == (2, H, W, 3)
  with pytest.raises(ValueError, match="even"):
    video.write_video(sim, tmp_path / "odd.mp4", frames=1, width=W, height=H + 1, progress=False)


def test_render_command_writes_the_video(tmp_path, capsys):
  scene = tmp_path / "scene.xml"
  scene.write_text(DEPTH_SCENE)
  out = tmp_path / "out.mp4"
  args = ["render", str(scene), "-o", str(out), "--seconds", "0.06", "--fps", "50", "--width", "32",
          "--height", "24", "--device", "cpu", "--no-progress"]
  assert cli.main(args) == 0
  assert video.read_video(out).shape == (3, 24, 32, 3)
  assert str(out) in capsys.readouterr().out
  # what a user does in a fresh process: import mjsponge, then plain mediapy (not patched)
  code = "import mjsponge, mediapy, sys; v = mediapy.read_video(sys.argv[1]); print(v.shape)"
  done = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True, timeout=120,
                        env={**os.environ, "PATH": "/usr/bin:/bin"})  # no ffmpeg of the system's on PATH
  assert done.returncode == 0, done.stderr[-2000:]
  assert done.stdout.strip().endswith("(3, 24, 32, 3)"), done.stdout
  assert cli.main(args[:-1] + ["--camera", "nope", "--no-progress"]) == 2
  assert "no camera named 'nope'" in capsys.readouterr().err


# -- looks: foam and spray --------------------------------------------------------------------------

# A dry box sponge resting on a slab, lit as the other scenes; a lone water particle beside it.
FOAM_SCENE = """<mujoco>
  <extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>
  <worldbody>
    <light pos="0 -0.4 0.6" dir="0 0.6 -1"/>
    <geom name="base" type="box" pos="0 0 -0.005" size="0.1 0.1 0.005" rgba="0.4 0.4 0.45 1"/>
    <body name="sponge" pos="0 0 0.02">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.04 0.03 0.02"/>
        <config key="spacing" value="0.01"/>
      </plugin>
    </body>
    <body name="drop" pos="0.07 -0.02 0.03">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.004 0.004 0.004"/>
        <config key="spacing" value="0.008"/>
      </plugin>
    </body>
  </worldbody>
</mujoco>"""
FOAM_HALF = np.array([0.04, 0.03, 0.02])
FOAM_CENTRE = np.array([0.0, 0.0, 0.02])


@pytest.fixture(scope="module")
def foam():
  return mjsponge.load(FOAM_SCENE, device="cpu")


def face_pixels(r, axis, sign, shrink=0.8):
  """(rows, cols) of the image box around one face of the foam box, shrunk by `shrink` within the face."""
  half = FOAM_HALF * shrink
  half[axis] = 0.0
  centre = FOAM_CENTRE.copy()
  centre[axis] += sign * FOAM_HALF[axis]
  return box_pixels(r, centre, half, shrink=1.0)


def patchiness(lum, block=4):
  """RMS, relative to the mean, of block means of `lum` about their best-fitting plane: patches and
  bands at the lattice's scale, with the lights' smooth falloff and the pores (finer) taken out."""
  h, w = (lum.shape[0] // block) * block, (lum.shape[1] // block) * block
  m = lum[:h, :w].reshape(h // block, block, w // block, block).mean((1, 3))
  ys, xs = np.mgrid[0 : m.shape[0], 0 : m.shape[1]]
  a = np.stack([np.ones(m.size), xs.ravel(), ys.ravel()], 1)
  coef = np.linalg.lstsq(a, m.ravel(), rcond=None)[0]
  return np.sqrt(np.mean((m.ravel() - a @ coef) ** 2)) / m.mean()


def test_flat_sponge_faces_are_evenly_lit(foam):
  # the lattice's boundary is an egg crate (cell-centre nodes half a spacing in): drawn as it is,
  # the faces show rows of highlights and dark patches a spacing apart
  r = render.Renderer(foam, free_camera(FOAM_CENTRE, 0.22, 90.0, -35.0), 160, 120, water=False)
  lum = r.render()[0].astype(float).mean(-1)
  for axis, sign in ((2, 1), (1, -1)):  # the top face, the front face
    rows, cols = face_pixels(r, axis, sign)
    assert patchiness(lum[rows, cols]) < 0.05, (axis, patchiness(lum[rows, cols]))


def pixels_per_metre(r, point):
  """Image scale at a point, px/m, from two points 1 cm apart across the view."""
  p = r.project([point, np.asarray(point) + [0.01, 0.0, 0.0]])
  return abs(p[1, 0] - p[0, 0]) / 0.01


def edge_residual(mask, top: bool):
  """Largest distance, px, of the silhouette's top (bottom) edge from the straight line fitted to
  it, over the middle half of the sponge's columns (away from the corners)."""
  cols = np.nonzero(mask.any(0))[0]
  lo, hi = cols.min(), cols.max()
  sel = np.arange(lo + int(0.25 * (hi - lo)), hi - int(0.25 * (hi - lo)) + 1)
  rows = np.array([np.nonzero(mask[:, c])[0][0 if top else -1] for c in sel], dtype=float)
  fit = np.polyval(np.polyfit(sel, rows, 1), sel)
  return np.abs(rows - fit).max()


def test_box_sponge_has_straight_edges(foam):
  # seen from above, a box's silhouette is its back top edge and its front bottom edge, straight
  # lines; the lattice's boundary zigzags by half a spacing (8 px here) between the nodes on them
  cam = free_camera(FOAM_CENTRE, 0.2, 90.0, -30.0)
  r = render.Renderer(foam, cam, 320, 240, water=False)
  bare = render.Renderer(foam, cam, 320, 240, water=False, sponge=False)
  mask = sponge_mask(r.render()[0], bare.render()[0])
  scale = pixels_per_metre(r, FOAM_CENTRE - [0.0, FOAM_HALF[1], FOAM_HALF[2]])  # at the front bottom edge
  assert 0.005 * scale > 3  # half a spacing is several pixels
  assert edge_residual(mask, top=True) < 0.75
  assert edge_residual(mask, top=False) < 0.75
  # and the box drawn has the size asked for, within a fifth of a spacing (and a pixel), across
  # the middle of its front face (the lattice lacks the box's corner nodes: its corners are cut
  # by a spacing, which the drawing keeps)
  middle = FOAM_CENTRE - [0.0, FOAM_HALF[1], 0.0]
  width = mask[int(round(r.project([middle])[0, 1]))].sum() / pixels_per_metre(r, middle)
  assert abs(width - 2 * FOAM_HALF[0]) < 0.2 * 0.01 + 1.0 / scale, width


@pytest.mark.parametrize("saturation", [0.0, 1.0])
def test_sponge_has_no_white_highlight(foam, saturation):
  # head-on, the headlight's mirror reflection lies on the face: foam is matte, and wet foam only
  # takes a faint sheen; a white highlight shows as the blue channel rising towards red
  r = render.Renderer(foam, free_camera(FOAM_CENTRE, 0.2, 90.0, 0.0), 160, 120, water=False)
  s = foam.sponges["sponge"].saturation(backend="warp")
  s.fill_(saturation)
  try:
    img = r.render()[0].astype(float)
  finally:
    s.zero_()
  rows, cols = face_pixels(r, 1, -1)
  face = img[rows, cols].reshape(-1, 3)
  ratio = face[:, 2] / np.maximum(face[:, 0], 1.0)
  assert np.percentile(ratio, 99) < 1.25 * np.median(ratio), (np.percentile(ratio, 99), np.median(ratio))
  assert np.median(face[:, 0]) > np.median(face[:, 2]) + 40  # still yellow


def test_lone_water_particle_is_a_drop_of_its_volume(foam):
  # a single particle's field barely reaches the surface level: unweighted it shows as a speck
  assert foam.water_model.n == 1
  cam = free_camera((0.07, -0.02, 0.03), 0.12, 90.0, 0.0)
  r = render.Renderer(foam, cam, 160, 120, sponge=False)
  dry = render.Renderer(foam, cam, 160, 120, sponge=False, water=False)
  drawn = (np.abs(r.render()[0].astype(int) - dry.render()[0]).sum(-1) > 6).sum()
  radius = (3.0 / (4.0 * math.pi)) ** (1.0 / 3.0) * 0.008  # the sphere of the particle's volume
  disc = math.pi * (radius * pixels_per_metre(r, (0.07, -0.02, 0.03))) ** 2
  assert 0.6 * disc < drawn < 1.4 * disc, (drawn, disc)
