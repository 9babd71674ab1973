"""The benchmarks' scenes build and hold the sizes they are named for (the timings need a GPU;
the scenes must not break silently when the library's API moves: render.paper_scene called the
lattice with the old half-extent signature after the lattice began to take shapes)."""

import os
import sys

import pytest

import mjsponge

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks")
sys.path.insert(0, BENCH)

import figure3  # noqa: E402
import render  # noqa: E402


def test_paper_scene_holds_its_particles_and_nodes():
  sim = mjsponge.load(render.paper_scene(8000, 1000), device="cpu")
  assert sim.water_model.n == pytest.approx(8000, rel=0.2)
  assert sim.sponge_model.nnode == pytest.approx(1000, rel=0.2)


def test_figure3_spacing_gives_the_nodes_asked_for():
  from mjsponge.sponge import lattice, shapes

  import numpy as np

  l = figure3.sponge_spacing(10000)
  assert lattice.build(shapes.box(np.array([0.05, 0.035, 0.02])), l).nnode == pytest.approx(10000, rel=0.1)
