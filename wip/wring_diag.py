"""tests/test_porous.py::test_wringing_releases_water's run, printing what it measures."""
import os, sys
sys.path.insert(0, os.getcwd())
import numpy as np, mjsponge
sim = mjsponge.load("models/wring.xml", device="cpu")
sp = sim.sponges["sponge"]
print("particles in the pores at load", sim.fluids["sponge:pores"].count if "sponge:pores" in sim.fluids else None)
sim.step(100)
before = sp.absorbed_mass()[0]
ctrl = np.zeros((1, 2), dtype=np.float32)
steps = int(round(1.0 / sim.timestep))
for k in range(steps):
  a = 0.5 * np.pi * min(1.0, (k + 1) / (0.7 * steps))
  ctrl[0] = (a, -a); sim.data.ctrl.assign(ctrl); sim.step(1)
q = sim.data.qpos.numpy()[0]
after = sp.absorbed_mass()[0]
print(f"twist {np.degrees(q[0]-q[1]):.0f} deg, absorbed {before*1e3:.0f} -> {after*1e3:.0f} g, out {1e3*(before-after):.0f} g ({(before-after)/before:.1%})")
