"""Plots of the sponge-water coupling (needs matplotlib: pip install -e ".[plots]").

  python demos/porous_plots.py --out porous.png [--device cpu]

Left: absorbed mass against time for three porosities (dry sponges standing in pools).
Middle and right: water expelled against plate travel and against time for two permeabilities
(saturated sponges squeezed between the floor and a plate moving down at 12 cm/s to 40% of their
thickness, then held there).
"""

import argparse

import numpy as np
import warp as wp
from tqdm import tqdm

import mjsponge

HEAD = '<mujoco><extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>' \
       '<option timestep="0.002"/><worldbody><geom type="plane" size="1 1 0.01"/>'


def _walls(cx, half, height):
  t = 0.005
  out = ""
  for dx, dy, sx, sy in ((-(half + t), 0, t, half + 2 * t), (half + t, 0, t, half + 2 * t),
                         (0, -(half + t), half + 2 * t, t), (0, half + t, half + 2 * t, t)):
    out += f'<geom type="box" pos="{cx + dx} {dy} {height / 2}" size="{sx} {sy} {height / 2}"/>'
  return out


def _sponge(name, pos, size, **keys):
  cfg = "".join(f'<config key="{k}" value="{v}"/>' for k, v in keys.items())
  return (f'<body name="{name}" pos="{pos}"><plugin plugin="mjsponge.sponge"><config key="size" value="{size}"/>'
          f'<config key="spacing" value="0.01"/>{cfg}</plugin></body>')


def _water(name, pos, size, domain):
  return (f'<body name="{name}" pos="{pos}"><plugin plugin="mjsponge.fluid"><config key="size" value="{size}"/>'
          f'<config key="spacing" value="0.01"/><config key="domain" value="{domain}"/></plugin></body>')


def absorption(porosities, device, seconds=2.0):
  body = ""
  for i, phi in enumerate(porosities):
    cx = 0.11 * i
    body += _walls(cx, 0.045, 0.06)
    body += _sponge(f"s{i}", f"{cx} 0 0.0401", "0.02 0.02 0.04", porosity=phi, suction=600, permeability=1e-8, iterations=4)
    body += _water(f"w{i}", f"{cx} 0 0.01", "0.045 0.045 0.01", f"-0.06 -0.06 -0.01 {0.11 * len(porosities)} 0.06 0.15")
  sim = mjsponge.load(HEAD + body + "</worldbody></mujoco>", device=device)
  t, m = [], []
  with tqdm(total=round(seconds / sim.timestep), desc="absorption", unit="step") as bar:
    while sim.time < seconds - 1e-9:
      sim.step(10)
      bar.update(10)
      t.append(sim.time)
      m.append([sim.sponges[f"s{i}"].absorbed_mass()[0] for i in range(len(porosities))])
  return np.array(t), np.array(m)


def squeeze(permeabilities, device, travel=0.024, speed=0.12, hold=0.6, settle=0.1):
  body = ""
  for i, k in enumerate(permeabilities):
    cx = 0.15 * i
    body += f'<body name="plate{i}" mocap="true" pos="{cx} 0 0.0451"><geom type="box" size="0.05 0.05 0.005"/></body>'
    body += _sponge(f"s{i}", f"{cx} 0 0.0201", "0.03 0.03 0.02", suction=3000, permeability=k, saturation=1, young=1e4,
                   poisson=0.05, iterations=4)
  body += _water("water", "-0.15 0 0.005", "0.01 0.01 0.005", "-0.5 -0.5 -0.01 0.6 0.5 0.6").replace(
    "</plugin>", '<config key="sound_speed" value="10"/></plugin>')
  sim = mjsponge.load(HEAD + body + "</worldbody></mujoco>", device=device)
  mocap0 = sim.data.mocap_pos.numpy().copy()
  sim.step(round(settle / sim.timestep))  # the filled pores settle before the plates move
  m0 = np.array([sim.sponges[f"s{i}"].absorbed_mass()[0] for i in range(len(permeabilities))])
  t, s, out = [], [], []
  t0, end = sim.time, travel / speed + hold
  with tqdm(total=round(end / sim.timestep), desc="squeeze", unit="step") as bar:
    k = 0
    while sim.time - t0 < end - 1e-9:
      d = min(speed * (sim.time - t0), travel)
      mp = mocap0.copy()
      mp[..., 2] -= d
      sim.data.mocap_pos.assign(mp)  # every step: a mocap plate that jumps hits the sponge
      sim.step(1)
      bar.update(1)
      k += 1
      if k % 5 == 0:
        t.append(sim.time - t0)
        s.append(d)
        out.append(m0 - np.array([sim.sponges[f"s{i}"].absorbed_mass()[0] for i in range(len(permeabilities))]))
  return np.array(t), np.array(s), np.array(out)


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--out", default="porous.png")
  ap.add_argument("--device", default=None)
  args = ap.parse_args()
  wp.config.log_level = wp.LOG_WARNING
  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  porosities, perms = (0.7, 0.8, 0.9), (1e-9, 1e-10)
  t, m = absorption(porosities, args.device)
  ts, s, e = squeeze(perms, args.device)
  fig, ax = plt.subplots(1, 3, figsize=(15, 4))
  for i, phi in enumerate(porosities):
    ax[0].plot(t, m[:, i] * 1e3, label=f"porosity {phi}")
  ax[0].set(xlabel="time (s)", ylabel="absorbed mass (g)", title="Dry sponge in a pool (suction 600 Pa)")
  ax[0].legend()
  moving = s < s.max()
  for i, k in enumerate(perms):
    ax[1].plot(s[moving] * 1e3, e[moving, i] * 1e3, "o-", ms=3, label=f"permeability {k:g} m$^2$")
    ax[2].plot(ts, e[:, i] * 1e3, label=f"permeability {k:g} m$^2$")
  ax[1].set(xlabel="plate travel (mm)", ylabel="water expelled (g)", title="Squeezing a saturated sponge")
  ax[1].legend()
  ax[2].axvline(ts[np.argmax(s)], color="0.6", ls="--", lw=1, label="plate stops")
  ax[2].set(xlabel="time (s)", ylabel="water expelled (g)", title="... and holding it at 40% thickness")
  ax[2].legend()
  fig.tight_layout()
  fig.savefig(args.out, dpi=120)
  print(f"wrote {args.out}")


if __name__ == "__main__":
  main()
