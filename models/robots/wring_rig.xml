<!-- Two grippers of gripper.xml face each other along x and hold the two ends of one dry sponge by
     friction: each sits on a slide along x (pull) and a hinge about x (twist).

   The sponge (12 x 3 x 3 cm, 5 mm lattice, its pores full of water at 1 cm spacing; on a 1 cm lattice
   the wet sponge slips out of the 1.8 x 2.2 cm pads while twisting) starts on "rest", a small support under its middle, between the open grippers (qpos0: every joint at 0, fingers open, rest up).
   To grasp: close both grippers on the sponge (ctrl "west/grip" = "east/grip" = 0.022: the pads
   reach 1.1 cm from the sponge's axis, 4 mm into each 1.5 cm half-width), then lower the rest
   (ctrl "rest" = -0.05), then pull (west_pull < 0, east_pull > 0) and twist (west_twist = a,
   east_twist = -a). The "home" keyframe is the grasped state with the rest lowered.

   Actuators (ctrl order: west_pull, west_twist, east_pull, east_twist, rest, west/grip, east/grip):
     west_pull, east_pull    slides along x, m, +-0.05; kp 2000 N/m, kv 100 N s/m, +-50 N
     west_twist, east_twist  hinges about x, rad, +-pi; kp 20 N m/rad, kv 1 N m s/rad, +-5 N m
     rest                    slide along z, m, -0.06 .. 0; kp 2000 N/m, kv 60 N s/m, +-40 N
     west/grip, east/grip    the grippers' width servos: 0 (closed) .. 0.08 m (open), +-70 N
   The hands' centres of mass lie on the twist axes, so gravity puts no torque on the hinges;
   the rest is counterbalanced (gravcomp 1). A basin on the bed (site "basin") catches the water
   wrung out; it holds a little water from the start (body "water", the scene's fluid material);
   15 cm splash guards around the floor ("tub") keep spray inside the fluid's domain.
   Sensors: west/wrist_force, west/wrist_torque,
   east/wrist_force, east/wrist_torque, west/width, east/width. -->
<mujoco model="wring_rig">
  <compiler angle="radian"/>
  <extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002" integrator="implicitfast"/>
  <visual><global offwidth="640" offheight="480"/></visual>

  <asset><model name="gripper" file="gripper.xml"/></asset>

  <default>
    <default class="rig">
      <geom type="box" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    </default>
    <default class="pull">
      <joint type="slide" axis="1 0 0" range="-0.05 0.05" damping="5"/>
      <position kp="2000" kv="100" ctrlrange="-0.05 0.05" forcerange="-50 50"/>
    </default>
    <default class="twist">
      <joint type="hinge" axis="1 0 0" range="-3.1416 3.1416" armature="0.01" damping="0.05"/>
      <position kp="20" kv="1" ctrlrange="-3.1416 3.1416" forcerange="-5 5"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 -0.4 0.9" dir="0 0.4 -1"/>
    <geom name="floor" type="plane" size="0.6 0.6 0.01" rgba="0.8 0.8 0.8 1"/>
    <camera name="task" pos="0 -0.55 0.42" xyaxes="1 0 0 0 0.2132 0.9770"/>

    <!-- bed and the two pillars carrying the slides (visual only) -->
    <geom class="rig" size="0.3 0.06 0.01" pos="0 0 0.01"/>
    <geom class="rig" size="0.02 0.03 0.12" pos="-0.22 0 0.13"/>
    <geom class="rig" size="0.02 0.03 0.12" pos="0.22 0 0.13"/>
    <geom class="rig" size="0.07 0.03 0.008" pos="-0.19 0 0.258" rgba="0.3 0.32 0.36 1"/>
    <geom class="rig" size="0.07 0.03 0.008" pos="0.19 0 0.258" rgba="0.3 0.32 0.36 1"/>

    <!-- west gripper: mounting face at x = -0.1484, TCP at x = -0.045 (pads over x -0.056 .. -0.034) -->
    <body name="west_slide" pos="-0.1484 0 0.3">
      <joint name="west_pull" class="pull"/>
      <geom name="west_carriage" class="rig" size="0.04 0.03 0.025" pos="-0.06 0 -0.008" mass="0.5"
            rgba="0.85 0.45 0.1 1"/>
      <body name="west_twist">
        <joint name="west_twist" class="twist"/>
        <geom name="west_motor" class="rig" type="cylinder" fromto="-0.03 0 0 0 0 0" size="0.035" mass="0.2"/>
        <!-- the hand's +z (approach) axis along world +x, its fingers along world y -->
        <frame quat="0.7071068 0 0.7071068 0">
          <attach model="gripper" body="hand" prefix="west/"/>
        </frame>
      </body>
    </body>

    <!-- east gripper, mirrored -->
    <body name="east_slide" pos="0.1484 0 0.3">
      <joint name="east_pull" class="pull"/>
      <geom name="east_carriage" class="rig" size="0.04 0.03 0.025" pos="0.06 0 -0.008" mass="0.5"
            rgba="0.85 0.45 0.1 1"/>
      <body name="east_twist">
        <joint name="east_twist" class="twist"/>
        <geom name="east_motor" class="rig" type="cylinder" fromto="0 0 0 0.03 0 0" size="0.035" mass="0.2"/>
        <frame quat="0.7071068 0 -0.7071068 0">
          <attach model="gripper" body="hand" prefix="east/"/>
        </frame>
      </body>
    </body>

    <!-- a support under the sponge's middle, to be lowered once the grippers hold it -->
    <body name="rest" pos="0 0 0.275" gravcomp="1">
      <joint name="rest" type="slide" axis="0 0 1" range="-0.06 0" damping="5"/>
      <geom name="rest_top" type="box" size="0.015 0.02 0.01" mass="0.1" rgba="0.3 0.32 0.36 1"/>
      <geom name="rest_post" class="rig" type="cylinder" fromto="0 0 -0.01 0 0 -0.2" size="0.006" mass="0.05"/>
    </body>

    <!-- a basin on the bed catches what is wrung out; site "basin" fills its inside -->
    <body name="basin" pos="0 0 0.02">
      <geom name="basin_floor" type="box" pos="0 0 0.0025" size="0.1 0.05 0.0025" rgba="0.85 0.85 0.9 0.5"/>
      <geom name="basin_wall0" type="box" pos="-0.095 0 0.02" size="0.005 0.05 0.015" rgba="0.85 0.85 0.9 0.5"/>
      <geom name="basin_wall1" type="box" pos="0.095 0 0.02" size="0.005 0.05 0.015" rgba="0.85 0.85 0.9 0.5"/>
      <geom name="basin_wall2" type="box" pos="0 -0.045 0.02" size="0.09 0.005 0.015" rgba="0.85 0.85 0.9 0.5"/>
      <geom name="basin_wall3" type="box" pos="0 0.045 0.02" size="0.09 0.005 0.015" rgba="0.85 0.85 0.9 0.5"/>
      <site name="basin" type="box" pos="0 0 0.02" size="0.09 0.04 0.015" rgba="0 0 0 0"/>
    </body>
    <!-- splash guards around the floor under the rig keep spray in the fluid's domain -->
    <geom name="tub_wall0" type="box" pos="-0.305 0 0.075" size="0.005 0.2 0.075" rgba="0.7 0.7 0.75 0.3"/>
    <geom name="tub_wall1" type="box" pos="0.305 0 0.075" size="0.005 0.2 0.075" rgba="0.7 0.7 0.75 0.3"/>
    <geom name="tub_wall2" type="box" pos="0 -0.205 0.075" size="0.31 0.005 0.075" rgba="0.7 0.7 0.75 0.3"/>
    <geom name="tub_wall3" type="box" pos="0 0.205 0.075" size="0.31 0.005 0.075" rgba="0.7 0.7 0.75 0.3"/>
    <!-- a little water already in the basin: the scene's fluid material (the pores' water takes it) -->
    <body name="water" pos="-0.07 0 0.03">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.015 0.03 0.005"/>
        <config key="spacing" value="0.01"/>
        <config key="sound_speed" value="10"/>
        <config key="domain" value="-0.31 -0.21 -0.01 0.31 0.21 0.6"/>
      </plugin>
    </body>

    <body name="sponge" pos="0 0 0.3">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.06 0.015 0.015"/>
        <config key="spacing" value="0.005"/>
        <config key="young" value="3e4"/>
        <config key="saturation" value="1"/>
        <config key="suction" value="800"/>
        <config key="iterations" value="4"/>
      </plugin>
    </body>
  </worldbody>

  <actuator>
    <position name="west_pull" joint="west_pull" class="pull"/>
    <position name="west_twist" joint="west_twist" class="twist"/>
    <position name="east_pull" joint="east_pull" class="pull"/>
    <position name="east_twist" joint="east_twist" class="twist"/>
    <position name="rest" joint="rest" kp="2000" kv="60" ctrlrange="-0.06 0" forcerange="-40 40"/>
  </actuator>

  <keyframe>
    <!-- qpos: west pull, twist, left and right finger; east pull, twist, fingers; rest.
         ctrl: west_pull, west_twist, east_pull, east_twist, rest, west/grip, east/grip -->
    <key name="home" qpos="0 0 0.011 0.011 0 0 0.011 0.011 -0.05" ctrl="0 0 0 0 -0.05 0.022 0.022"/>
  </keyframe>
</mujoco>
