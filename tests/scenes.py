"""Small MJCF scenes built in code for the tests (models/ holds the user-facing ones)."""

TANK = """
<mujoco model="{name}">
  <extension><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="{timestep}" gravity="{gravity}"/>
  <worldbody>
    <geom name="floor" type="plane" size="0.3 0.3 0.01"/>
    <geom name="wall_xn" type="box" pos="-{wx} 0 {wz}" size="0.01 {wy1} {wz}"/>
    <geom name="wall_xp" type="box" pos="{wx} 0 {wz}" size="0.01 {wy1} {wz}"/>
    <geom name="wall_yn" type="box" pos="0 -{wy} {wz}" size="{wx1} 0.01 {wz}"/>
    <geom name="wall_yp" type="box" pos="0 {wy} {wz}" size="{wx1} 0.01 {wz}"/>
    <body name="water" pos="0 0 {hz}">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="{hx} {hy} {hz}"/>
        <config key="spacing" value="{dx}"/>
        {extra}
      </plugin>
    </body>
    {bodies}
  </worldbody>
</mujoco>
"""


def tank(hx, hy, depth, dx, bodies="", extra="", timestep=0.001, gravity="0 0 -9.81", wall_height=None, name="tank"):
  """Water block of half extents (hx, hy, depth/2) filling a box tank whose inner walls touch it."""
  wz = 0.5 * (wall_height or 2.5 * depth)
  return TANK.format(
    name=name, timestep=timestep, gravity=gravity, wx=hx + 0.01, wy=hy + 0.01, wx1=hx + 0.02, wy1=hy + 0.02,
    wz=wz, hx=hx, hy=hy, hz=0.5 * depth, dx=dx, extra=extra, bodies=bodies,
  )


def box_body(name, pos, half, density, quat="1 0 0 0"):
  return (
    f'<body name="{name}" pos="{pos}" quat="{quat}"><freejoint/>'
    f'<geom name="{name}" type="box" size="{half}" density="{density}"/></body>'
  )


WET = """
<mujoco model="{name}">
  <extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002" gravity="{gravity}"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.01"/>
    {geoms}
    {bodies}
    <body name="water" pos="{water_pos}">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="{water_size}"/>
        <config key="spacing" value="0.01"/>
        <config key="domain" value="{domain}"/>{fluid_extra}
      </plugin>
    </body>
  </worldbody>
  {actuators}
</mujoco>
"""


def wet(geoms="", bodies="", water_pos="0 0 0.005", water_size="0.01 0.01 0.005", domain="-0.3 -0.3 -0.01 0.3 0.3 0.5",
        gravity="0 0 -9.81", actuators="", name="wet", fluid_extra=""):
  """A scene with sponges and water on a 1 cm lattice (coarse, so it runs on a CPU)."""
  return WET.format(
    name=name, gravity=gravity, geoms=geoms, bodies=bodies, water_pos=water_pos, water_size=water_size,
    domain=domain, actuators=actuators, fluid_extra=fluid_extra,
  )


def sponge_body(name, pos, size, **keys):
  cfg = "".join(f'<config key="{k}" value="{v}"/>' for k, v in keys.items())
  return (
    f'<body name="{name}" pos="{pos}"><plugin plugin="mjsponge.sponge">'
    f'<config key="size" value="{size}"/><config key="spacing" value="0.01"/>{cfg}</plugin></body>'
  )


def pool_walls(cx, cy, half, height, prefix):
  """Four walls of a square pool of inner half width `half` centred at (cx, cy)."""
  t = 0.005
  out = []
  for i, (dx, dy, sx, sy) in enumerate(
    ((-(half + t), 0, t, half + 2 * t), (half + t, 0, t, half + 2 * t), (0, -(half + t), half + 2 * t, t), (0, half + t, half + 2 * t, t))
  ):
    out.append(
      f'<geom name="{prefix}{i}" type="box" pos="{cx + dx} {cy + dy} {height / 2}" size="{sx} {sy} {height / 2}"/>'
    )
  return "".join(out)
