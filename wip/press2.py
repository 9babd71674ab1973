import sys, numpy as np
import os; sys.path[:0] = [os.getcwd(), "tests"]
import test_sponge as T
import mjsponge
for it in (30, 8, 4):
  sim = mjsponge.load(T.PRESS.replace('value="30"', f'value="{it}"'), device="cpu")
  view = sim.sponges["sponge"]; h0, strain = 0.04, 0.04; rest = view.rest_positions()[0]
  for k in range(6):
    T._set_ctrl(sim, -min(1.0, (k + 1) / 3) * strain * h0); sim.step(30)
  eps = 1.0 - (h0 + sim.data.qpos.numpy()[0, 0]) / h0
  force = np.mean([sim.body_wrench()[0, 1, 2] for _ in range(10) if sim.step(5) is None])
  cur = view.positions()[0]
  inner = np.all(np.abs(rest - rest.mean(0)) < 0.011, 1)
  X = np.c_[rest[inner] - rest[inner].mean(0), np.ones(inner.sum())]
  F = np.linalg.lstsq(X, cur[inner], rcond=None)[0][:3].T
  nu = -0.5 * (F[0, 0] + F[1, 1] - 2.0) / (F[2, 2] - 1.0)
  u_, s_, vt_ = np.linalg.svd(F); U = vt_.T @ np.diag(s_) @ vt_
  nu_u = -0.5 * (U[0, 0] + U[1, 1] - 2.0) / (U[2, 2] - 1.0)
  ang = np.degrees(np.arctan2((u_ @ vt_)[1,0], (u_ @ vt_)[0,0]))
  # lateral strain of the whole faces (nominal)
  lat = -0.5*(np.ptp(cur[:,0])+np.ptp(cur[:,1]) - 2*0.04)/0.04 / eps
  print(f"iterations {it}: E nominal {force/0.0016/eps:.0f} Pa, nu inner {nu:.3f}, nu stretch (polar) {nu_u:.3f}, turned {ang:.2f} deg, eps {eps:.4f}", flush=True)
