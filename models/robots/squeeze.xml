<!-- The gantry gripper (gantry.xml) over a table with a saturated sponge and a bowl: grasp the wet
     sponge, lift it, carry it over the bowl and squeeze the water out (demos/squeeze.py).

   The sponge (3 x 4 x 3 cm, 5 mm lattice, pores full at 1 cm water spacing) rests on the table at
   the origin (a 1 cm lattice is too coarse for the 1.8 x 2.2 cm pads: squeezed, they push between
   its nodes and the sponge slips out); the bowl (10 x 10 cm inside, 4 cm deep, site "bowl" fills its inside) stands at
   x = 0.15 m. A thin layer of water in the bowl ("puddle") gives the scene its fluid material.
   Table top z = 0.40 m. At home (keyframe "home") the TCP (site gripper/grip_site) is at the
   sponge's mid-height, z = 0.415 m, with the pads open 8 cm across its 4 cm width (y); closing
   the gripper grasps it. Carrying it over the bowl is a move of gantry_x by +0.15 m.
   ctrl order: gantry_x, gantry_y, gantry_z, gantry_yaw, gripper/grip (gantry.xml). -->
<mujoco model="squeeze">
  <compiler angle="radian"/>
  <extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002" integrator="implicitfast"/>
  <visual><global offwidth="640" offheight="480"/></visual>

  <asset><model name="gripper" file="gripper.xml"/></asset>
  <include file="gantry.xml"/>

  <default>
    <default class="bowl">
      <geom type="box" rgba="0.85 0.85 0.9 0.5"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 -0.5 1.5" dir="0 0.3 -1"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.8 0.8 0.8 1"/>
    <camera name="task" pos="0.2 -0.42 0.62" xyaxes="0.9615 0.2747 0 -0.0996 0.3487 0.9319"/>
    <geom name="table_top" type="box" pos="0 0 0.38" size="0.35 0.3 0.02" rgba="0.6 0.45 0.3 1"/>
    <!-- a lip along the table's edges: spray that bounces off the bowl stays on the table, inside
         the fluid's domain (drops bounce off solids nearly elastically) -->
    <geom name="lip0" type="box" pos="-0.345 0 0.41" size="0.005 0.3 0.01" rgba="0.5 0.37 0.25 1"/>
    <geom name="lip1" type="box" pos="0.345 0 0.41" size="0.005 0.3 0.01" rgba="0.5 0.37 0.25 1"/>
    <geom name="lip2" type="box" pos="0 -0.295 0.41" size="0.34 0.005 0.01" rgba="0.5 0.37 0.25 1"/>
    <geom name="lip3" type="box" pos="0 0.295 0.41" size="0.34 0.005 0.01" rgba="0.5 0.37 0.25 1"/>

    <body name="bowl" pos="0.15 0 0.40">
      <geom name="bowl_floor" class="bowl" pos="0 0 0.0025" size="0.06 0.06 0.0025"/>
      <geom name="bowl_wall0" class="bowl" pos="-0.055 0 0.025" size="0.005 0.06 0.02"/>
      <geom name="bowl_wall1" class="bowl" pos="0.055 0 0.025" size="0.005 0.06 0.02"/>
      <geom name="bowl_wall2" class="bowl" pos="0 -0.055 0.025" size="0.05 0.005 0.02"/>
      <geom name="bowl_wall3" class="bowl" pos="0 0.055 0.025" size="0.05 0.005 0.02"/>
      <site name="bowl" type="box" pos="0 0 0.025" size="0.05 0.05 0.02" rgba="0 0 0 0"/>
    </body>

    <body name="puddle" pos="0.15 0 0.41">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.04 0.04 0.005"/>
        <config key="spacing" value="0.01"/>
        <config key="sound_speed" value="10"/>
        <config key="domain" value="-0.35 -0.3 0.395 0.35 0.3 0.75"/>
      </plugin>
    </body>

    <body name="sponge" pos="0 0 0.4151">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.015 0.02 0.015"/>
        <config key="spacing" value="0.005"/>
        <config key="saturation" value="1"/>
        <config key="suction" value="800"/>
        <config key="iterations" value="4"/>
      </plugin>
    </body>
  </worldbody>

  <keyframe>
    <!-- qpos: gantry x y z yaw, left and right finger openings; ctrl: gantry x y z yaw, gripper width -->
    <key name="home" qpos="0 0 -0.085 0 0.04 0.04" ctrl="0 0 -0.085 0 0.08"/>
  </keyframe>
</mujoco>
