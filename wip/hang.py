import os, sys, numpy as np
sys.path[:0] = [os.getcwd(), "tests"]
import test_porous as T
import mjsponge
sim = mjsponge.load(T._hang_xml(), device="cpu")
sp = sim.sponges["sponge"]; print(list(sim.fluids))

mbody = sim.mj_model.body("holder").mass[0]

print("particles", sim.water_model.n, "mass", sim.water_model.blocks[0].config.get("density"), sim.water_model.spacing)
forces = []
for k in range(60):
  sim.step(5); forces.append(sim.data.actuator_force.numpy()[0,0])
  if k % 20 == 19:
    x = np.concatenate([v.positions()[0] for v in sim.fluids.values()])
    ab = sp.absorbed_mass()[0]
    load = np.mean(forces[-10:]) - mbody*9.81
    rest = sp.positions()[0]; lo, hi = rest.min(0), rest.max(0)
    near = np.all((x > lo - 0.01) & (x < hi + 0.01), 1)
    print(f"t {sim.time:.2f} load {load:.4f} N expect {(sp.mass()[0]+ab)*9.81:.4f} absorbed {ab*1e3:.1f} g, sponge box {np.round(lo,3)} {np.round(hi,3)}, particles within 1 cm of the box {near.sum()}, above z 0.294 {(x[:,2]>0.294).sum()}, z>0.2 {(x[:,2]>0.2).sum()}", flush=True)
import warp as wp
from mjsponge import geometry
surf = sp.block.lattice.surface
ins = geometry.points_inside(sp.positions()[0], surf, x, "cpu")
out = x[~ins]
print("outside particles rel. to the sponge box: below bottom", (out[:,2] < lo[2]).sum(), "beside", ((out[:,2] >= lo[2]) & (out[:,2] <= hi[2])).sum(), "above", (out[:,2]>hi[2]).sum())
print(np.round((out - np.array([0,0,lo[2]]))*1000, 1)[:16])
