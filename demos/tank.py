"""Water in a tank with a floating and a sinking box (models/tank.xml), about 1 simulated second.

Until rendering exists this prints a text summary instead of writing a video.
Usage: python demos/tank.py [--seconds S] [--device D]
"""

import argparse
import pathlib
import sys
import time

import warp as wp

import mjsponge
from mjsponge import cli

SCENE = pathlib.Path(__file__).resolve().parents[1] / "models" / "tank.xml"


def main() -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--seconds", type=float, default=1.0, help="simulated seconds (default 1.0)")
  parser.add_argument("--device", default=None, help="Warp device (default: CUDA if present, else CPU)")
  args = parser.parse_args()
  wp.config.log_level = wp.LOG_WARNING
  print(f"loading {SCENE.name} (the first run compiles kernels, about a minute on CPU)", file=sys.stderr)
  start = time.perf_counter()
  sim = mjsponge.load(SCENE, device=args.device)
  load_wall = time.perf_counter() - start
  nstep, wall = cli.step_for(sim, args.seconds)
  print(cli.summary(sim, str(SCENE.relative_to(SCENE.parents[1])), nstep, wall, load_wall))
  return 0


if __name__ == "__main__":
  sys.exit(main())
