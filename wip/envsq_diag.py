"""tests/test_envs.py::test_squeezing_moves_water_into_the_bowl's run, printing what it measures."""
import os, sys
sys.path.insert(0, os.getcwd())
import numpy as np
from mjsponge.envs.vector import SpongeVectorEnv
env = SpongeVectorEnv("Squeeze-v0", num_envs=1, device="cpu", randomize="off", autoreset=False)
env.reset(seed=0)
s = env.water_state(); c0 = env.sim.sponges["sponge"].absorbed_mass()[0]
close = np.array([[0.0, 0.0, 0.0, -1.0]], np.float32)
for _ in range(25):
  env.step(close)
e = env.water_state(); c1 = env.sim.sponges["sponge"].absorbed_mass()[0]
print(f"obs absorbed {s['absorbed'][0]*1e3:.1f} -> {e['absorbed'][0]*1e3:.1f} g, counted {c0*1e3:.1f} -> {c1*1e3:.1f} g, bowl {s['bowl'][0]*1e3:.2f} -> {e['bowl'][0]*1e3:.2f} g, width {env.sim.data.qpos.numpy()[0][-2:]}")
