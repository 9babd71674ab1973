"""E at the nominal area in a wet scene (a dry sponge, a puddle far off: the fluid's substep).
usage: press_wet.py SPACING ITER [ITER...]"""
import sys, os, time, numpy as np
sys.path[:0] = [os.getcwd(), "tests"]
import test_sponge as T
import mjsponge
spacing = sys.argv[1]
puddle = ('<body name="puddle" pos="0.2 0.2 0.006"><plugin plugin="mjsponge.fluid"><config key="size" value="0.02 0.02 0.005"/>'
          '<config key="spacing" value="0.01"/><config key="domain" value="-0.3 -0.3 -0.01 0.3 0.3 0.2"/></plugin></body>')
xml = T.PRESS.replace('<extension><plugin plugin="mjsponge.sponge"/>', '<extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/>')
xml = xml.replace("  </worldbody>", puddle + "\n  </worldbody>").replace('key="spacing" value="0.01"/><config key="young"', f'key="spacing" value="{spacing}"/><config key="young"')
wet = "--dry" not in sys.argv
if not wet: xml = T.PRESS.replace('key="spacing" value="0.01"/><config key="young"', f'key="spacing" value="{spacing}"/><config key="young"')
for it in [a for a in sys.argv[2:] if not a.startswith("--")]:
  t0 = time.time()
  sim = mjsponge.load(xml.replace('key="iterations" value="30"', f'key="iterations" value="{it}"'), device="cpu")
  h0, strain = 0.04, 0.04
  for j in range(6):
    T._set_ctrl(sim, -min(1.0, (j + 1) / 3) * strain * h0); sim.step(30)
  eps = 1.0 - (h0 + sim.data.qpos.numpy()[0, 0]) / h0
  force = np.mean([sim.body_wrench()[0, 1, 2] for _ in range(10) if sim.step(5) is None])
  print(f"{'wet' if wet else 'dry'} spacing {spacing} iterations {it} substeps {sim.nsubstep}: E nominal {force/0.0016/eps:.0f} Pa eps {eps:.4f} ({time.time()-t0:.0f} s)", flush=True)
