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
