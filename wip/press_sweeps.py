"""E (nominal area) against SWEEPS_PER_WAVE: press_sweeps.py SPACING SWEEPS ITER [ITER...] [--wet]"""
import sys, os, time, numpy as np
sys.path[:0] = [os.getcwd(), "tests"]
import test_sponge as T
import mjsponge
from mjsponge.sponge import model as M
spacing, sweeps = sys.argv[1], float(sys.argv[2])
M.SWEEPS_PER_WAVE = sweeps
wet = "--wet" in sys.argv
xml = T.PRESS.replace('key="spacing" value="0.01"/>', f'key="spacing" value="{spacing}"/>', 1)
if wet:
  puddle = ('<body name="puddle" pos="0.2 0.2 0.006"><plugin plugin="mjsponge.fluid"><config key="size" value="0.02 0.02 0.005"/>'
            '<config key="spacing" value="0.01"/><config key="domain" value="-0.3 -0.3 -0.01 0.3 0.3 0.2"/></plugin></body>')
  xml = xml.replace('<extension><plugin plugin="mjsponge.sponge"/>', '<extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/>')
  xml = xml.replace("  </worldbody>", puddle + "\n  </worldbody>")
for it in [a for a in sys.argv[3:] if not a.startswith("--")]:
  t0 = time.time()
  sim = mjsponge.load(xml.replace('key="iterations" value="30"', f'key="iterations" value="{it}"'), device="cpu")
  h0, strain = 0.04, 0.04
  for j in range(6):
    T._set_ctrl(sim, -min(1.0, (j + 1) / 3) * strain * h0); sim.step(30)
  eps = 1.0 - (h0 + sim.data.qpos.numpy()[0, 0]) / h0
  force = np.mean([sim.body_wrench()[0, 1, 2] for _ in range(10) if sim.step(5) is None])
  print(f"{'wet' if wet else 'dry'} spacing {spacing} sweeps/wave {sweeps} iterations {it} substeps {sim.nsubstep}: E nominal {force/0.0016/eps:.0f} Pa eps {eps:.4f} ({time.time()-t0:.0f} s)", flush=True)
