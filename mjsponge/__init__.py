"""mjsponge: porous sponges and SPH water in MuJoCo Warp scenes."""

from .loading import scene
from .loading.config import ConfigError
from .simulation import PER_WORLD_KEYS, Simulation, SimulationDiverged, load

__all__ = ["ConfigError", "PER_WORLD_KEYS", "Simulation", "SimulationDiverged", "load", "scene"]
__version__ = "0.1.0"


def _point_mediapy_at_ffmpeg():
  # so that plain mediapy.read_video reads the videos mjsponge writes (see render/video.py)
  try:
    from .render.video import ensure_ffmpeg  # pylint: disable=import-outside-toplevel

    ensure_ffmpeg()
  except (ImportError, RuntimeError):
    return  # no mediapy or no ffmpeg: simulating needs neither, and writing a video says what is missing


_point_mediapy_at_ffmpeg()


def _register_envs():
  # the Gymnasium tasks (mjsponge/Lift-v0, ...), only where gymnasium is installed: the core runs without it
  try:
    import gymnasium  # noqa: F401  pylint: disable=import-outside-toplevel,unused-import
  except ImportError:
    return
  from .envs import register  # pylint: disable=import-outside-toplevel

  register()


_register_envs()
