"""Videos of a simulation: frames rendered at a fixed simulated-time interval, written with mediapy.

mediapy drives an ffmpeg executable: the one the pinned `imageio-ffmpeg` package ships (ffmpeg
7.0.2, whose options mediapy's reader and writer both use; ffmpeg 9 refuses the `-vsync` that
mediapy's reader passes), else a system `ffmpeg` on PATH. `import mjsponge` points mediapy at it,
so plain `mediapy.read_video` reads what mjsponge wrote.
"""

from __future__ import annotations

import math
import os
import pathlib
import shutil
from typing import Callable, Optional

import numpy as np

from .renderer import Renderer


def ensure_ffmpeg() -> str:
  """Points mediapy at an ffmpeg executable and returns its path (see the module docstring;
  IMAGEIO_FFMPEG_EXE overrides imageio-ffmpeg's choice)."""
  import mediapy  # pylint: disable=import-outside-toplevel

  try:
    import imageio_ffmpeg  # pylint: disable=import-outside-toplevel

    path = imageio_ffmpeg.get_ffmpeg_exe()
  except (ImportError, RuntimeError):
    path = shutil.which("ffmpeg")
    if path is None:
      raise RuntimeError("no ffmpeg: install the imageio-ffmpeg package (pip install imageio-ffmpeg) or a system ffmpeg") from None
  mediapy.set_ffmpeg(path)
  return path


def read_video(path) -> np.ndarray:
  """The frames of a video file, (n, height, width, 3) uint8.

  Read through imageio-ffmpeg, which works with any ffmpeg (mediapy.read_video needs one that
  still takes -vsync, as the pinned imageio-ffmpeg's does).
  """
  import imageio_ffmpeg  # pylint: disable=import-outside-toplevel

  frames = imageio_ffmpeg.read_frames(str(path))
  meta = next(frames)
  w, h = meta["size"]
  out = [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in frames]
  return np.stack(out) if out else np.zeros((0, h, w, 3), dtype=np.uint8)


def frame_steps(timestep: float, fps: float) -> tuple:
  """(MuJoCo steps between frames, the frame rate that makes the video play in real time)."""
  if not fps > 0 or not math.isfinite(fps):
    raise ValueError(f"fps must be a positive number, got {fps}")
  steps = max(1, round(1.0 / (fps * timestep)))
  return steps, 1.0 / (steps * timestep)


def frame_plan(timestep: float, fps: float, seconds=None, frames=None) -> tuple:
  """(frames, MuJoCo steps between frames, real-time frame rate) for a clip given by exactly one
  of `seconds` and `frames`."""
  if (seconds is None) == (frames is None):
    raise ValueError("give exactly one of seconds and frames")
  steps, rate = frame_steps(timestep, fps)
  if frames is None:
    if not seconds > 0:
      raise ValueError(f"seconds must be positive, got {seconds}")
    frames = max(1, round(seconds * fps))
  if isinstance(frames, bool) or int(frames) != frames or frames < 1:
    raise ValueError(f"frames must be a positive integer, got {frames!r}")
  return int(frames), steps, rate


def tile(images: np.ndarray, columns: Optional[int] = None) -> np.ndarray:
  """(n, H, W, 3) -> one image with the n images on a grid (row-major, black where none)."""
  n, h, w, c = images.shape
  cols = columns or math.ceil(math.sqrt(n))
  rows = math.ceil(n / cols)
  out = np.zeros((rows * h, cols * w, c), dtype=images.dtype)
  for k in range(n):
    r, q = divmod(k, cols)
    out[r * h : (r + 1) * h, q * w : (q + 1) * w] = images[k]
  return out


def _tiled_size(nworld: int, width: int, height: int, columns: Optional[int]) -> tuple:
  cols = columns or math.ceil(math.sqrt(nworld))
  return width * cols, height * math.ceil(nworld / cols)


def world_paths(path, nworld: int) -> list:
  """out.mp4 -> [out_world0.mp4, out_world1.mp4, ...]."""
  p = pathlib.Path(path)
  return [p.with_name(f"{p.stem}_world{w}{p.suffix}") for w in range(nworld)]


def write_video(
  sim,
  path,
  seconds: Optional[float] = None,
  frames: Optional[int] = None,
  fps: float = 30.0,
  width: int = 640,
  height: int = 480,
  camera=None,
  separate: bool = False,
  progress: bool = True,
  control: Optional[Callable] = None,
  renderer: Optional[Renderer] = None,
  **render_options,
) -> list:
  """Simulates `sim` and writes what its camera sees; returns the paths written.

  Frame 0 is the current state; each further frame follows `frame_steps(timestep, fps)` MuJoCo
  steps, and the video's frame rate is set so that it plays in real time. Give `frames`, or
  `seconds` of simulated time (round(seconds * fps) frames).

  Args:
    sim: the Simulation (it is stepped).
    path: the video file (.mp4, .gif, ...).
    camera, width, height, **render_options: as for `Renderer` (ignored if `renderer` is given).
    separate: with several worlds, one file per world (`world_paths`) rather than a tiled video.
    control: called as control(sim) before every MuJoCo step (set ctrl or mocap poses from
      sim.time here); without it the steps between two frames run in one call.
    progress: a tqdm progress bar.
  """
  import mediapy  # pylint: disable=import-outside-toplevel
  from tqdm import tqdm  # pylint: disable=import-outside-toplevel

  frames, steps, rate = frame_plan(sim.timestep, fps, seconds, frames)
  r = renderer or Renderer(sim, camera, width, height, **render_options)
  if separate:
    paths = world_paths(path, sim.nworld)
    shape = (r.height, r.width)
  else:
    paths = [pathlib.Path(path)]
    w, h = _tiled_size(sim.nworld, r.width, r.height, None)
    shape = (h, w)
  if pathlib.Path(paths[0]).suffix.lower() in (".mp4", ".mov", ".mkv", ".webm") and (shape[0] % 2 or shape[1] % 2):
    raise ValueError(f"video size {shape[1]}x{shape[0]}: H.264 needs an even width and height")
  ensure_ffmpeg()
  for p in paths:
    os.makedirs(pathlib.Path(p).parent, exist_ok=True)
  # ffmpeg's gif muxer takes only the gif codec; mediapy's default is H.264
  codec = lambda p: {"codec": "gif"} if pathlib.Path(p).suffix.lower() == ".gif" else {}
  writers = [mediapy.VideoWriter(p, shape=shape, fps=rate, **codec(p)) for p in paths]
  try:
    for wr in writers:
      wr.__enter__()
    with tqdm(total=frames, unit="frame", desc="rendering", disable=not progress, dynamic_ncols=True) as bar:
      for k in range(frames):
        if k:
          if control is None:
            sim.step(steps)
          else:
            for _ in range(steps):
              control(sim)
              sim.step(1)
        images = r.render()
        if separate:
          for wr, img in zip(writers, images):
            wr.add_image(img)
        else:
          writers[0].add_image(tile(images) if sim.nworld > 1 else images[0])
        bar.update(1)
    sim.check()
  finally:
    for wr in writers:
      wr.__exit__(None, None, None)
  return [str(p) for p in paths]
