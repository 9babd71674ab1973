"""tests/test_tasks.py::test_squeeze_over_the_bowl's run, printing absorbed before/after; argv[1]: young (Pa) or 'default'."""
import os, sys, re, pathlib
sys.path[:0] = [os.getcwd(), "tests"]
import numpy as np, mjsponge
from mjsponge.robots.scripts import squeeze_over_bowl
xml = pathlib.Path("models/robots/squeeze.xml").read_text()
if sys.argv[1] != "default":
  xml = xml.replace('<config key="spacing" value="0.005"/>', f'<config key="spacing" value="0.005"/><config key="young" value="{sys.argv[1]}"/>')
path = pathlib.Path("models/robots/_diag.xml"); path.write_text(xml)
sim = mjsponge.load(str(path), nworld=1, device="cpu")
path.unlink()
task = squeeze_over_bowl(sim, hold=0.5)
while not task.finished:
  task(sim); sim.step(1)
print("young", sys.argv[1], "absorbed before", task.marks["absorbed_before"] * 1e3, "after", sim.sponges["sponge"].absorbed_mass() * 1e3, "g; timed out", task.timed_out())
