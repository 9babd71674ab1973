<!-- The gantry gripper (gantry.xml) wipes a puddle off a table with a dry sponge (demos/wipe.py).

   The sponge (3 x 4 x 3 cm, 5 mm lattice, dry) rests on the table at x = -0.1 m, away from the
   puddle. The puddle (6.2 x 4.2 x 1 cm of water, 192 particles at about 5 mm, 24 g, over twice the
   sponge's 12 cm^2 footprint) lies in a tray on the table, x = 0.015 .. 0.085 m, y = -0.03 .. 0.03 m inside,
   walls 12 mm high; site "tray" fills the tray's inside, so Simulation.water_in_site("tray") is
   the water left on the table.
   Table top z = 0.40 m. At home (keyframe "home") the TCP (site gripper/grip_site) is 2 cm above
   the sponge's bottom, z = 0.42 m, with the pads open 8 cm across its 4 cm width (y): closing
   grasps it with the pads' lower edges 9 mm above the table; the pads (at |y| = 2 .. 2.8 cm) stay
   inside the tray while the sponge wipes along x, and a lift of 2 cm clears its walls. Wiping: from x = 0.03 to 0.07 m.
   ctrl order: gantry_x, gantry_y, gantry_z, gantry_yaw, gripper/grip (gantry.xml). -->
<mujoco model="wipe">
  <compiler angle="radian"/>
  <extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002" integrator="implicitfast"/>
  <visual><global offwidth="640" offheight="480"/></visual>

  <asset><model name="gripper" file="gripper.xml"/></asset>
  <include file="gantry.xml"/>

  <default>
    <default class="tray">
      <geom type="box" rgba="0.85 0.85 0.9 0.5"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 -0.5 1.5" dir="0 0.3 -1"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.8 0.8 0.8 1"/>
    <camera name="task" pos="0.26 -0.16 0.52" xyaxes="0.5711 0.8209 0 -0.3000 0.2087 0.9308"/>
    <geom name="table_top" type="box" pos="0 0 0.38" size="0.35 0.3 0.02" rgba="0.6 0.45 0.3 1"/>
    <!-- a lip along the table's edges: spray that bounces off the bowl stays on the table, inside
         the fluid's domain (drops bounce off solids nearly elastically) -->
    <geom name="lip0" type="box" pos="-0.345 0 0.41" size="0.005 0.3 0.01" rgba="0.5 0.37 0.25 1"/>
    <geom name="lip1" type="box" pos="0.345 0 0.41" size="0.005 0.3 0.01" rgba="0.5 0.37 0.25 1"/>
    <geom name="lip2" type="box" pos="0 -0.295 0.41" size="0.34 0.005 0.01" rgba="0.5 0.37 0.25 1"/>
    <geom name="lip3" type="box" pos="0 0.295 0.41" size="0.34 0.005 0.01" rgba="0.5 0.37 0.25 1"/>

    <body name="tray" pos="0.05 0 0.40">
      <geom name="tray_wall0" class="tray" pos="-0.04 0 0.006" size="0.005 0.035 0.006"/>
      <geom name="tray_wall1" class="tray" pos="0.04 0 0.006" size="0.005 0.035 0.006"/>
      <geom name="tray_wall2" class="tray" pos="0 -0.035 0.006" size="0.035 0.005 0.006"/>
      <geom name="tray_wall3" class="tray" pos="0 0.035 0.006" size="0.035 0.005 0.006"/>
      <site name="tray" type="box" pos="0 0 0.01" size="0.035 0.03 0.01" rgba="0 0 0 0"/>
    </body>

    <body name="puddle" pos="0.05 0 0.405">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.031 0.021 0.005"/>
        <config key="spacing" value="0.005"/>
        <config key="sound_speed" value="10"/>
        <config key="domain" value="-0.35 -0.3 0.395 0.35 0.3 0.75"/>
      </plugin>
    </body>

    <body name="sponge" pos="-0.1 0 0.4151">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.015 0.02 0.015"/>
        <config key="spacing" value="0.005"/>
        <config key="suction" value="800"/>
        <config key="iterations" value="4"/>
      </plugin>
    </body>
  </worldbody>

  <keyframe>
    <!-- qpos: gantry x y z yaw, left and right finger openings; ctrl: gantry x y z yaw, gripper width -->
    <key name="home" qpos="-0.1 0 -0.08 0 0.04 0.04" ctrl="-0.1 0 -0.08 0 0.08"/>
  </keyframe>
</mujoco>
