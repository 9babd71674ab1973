"""E at the nominal area against iterations and substep multiplier (conform branch)."""
import sys, os, time, numpy as np
sys.path[:0] = [os.getcwd(), "tests"]
import test_sponge as T
import mjsponge
from mjsponge.sponge import model as M
orig = M.SpongeModel.dt_max
for spec in sys.argv[1:]:
  it, k = (int(s) for s in spec.split("x"))
  M.SpongeModel.dt_max = lambda self, k=k: orig(self) / k
  t0 = time.time()
  sim = mjsponge.load(T.PRESS.replace('key="iterations" value="30"', f'key="iterations" value="{it}"'), device="cpu")
  h0, strain = 0.04, 0.04
  for j in range(6):
    T._set_ctrl(sim, -min(1.0, (j + 1) / 3) * strain * h0); sim.step(30)
  eps = 1.0 - (h0 + sim.data.qpos.numpy()[0, 0]) / h0
  force = np.mean([sim.body_wrench()[0, 1, 2] for _ in range(10) if sim.step(5) is None])
  print(f"iterations {it} substeps {sim.nsubstep}: E nominal {force/0.0016/eps:.0f} Pa eps {eps:.4f} ({time.time()-t0:.0f} s)", flush=True)
