<!-- The parallel-jaw gripper of gripper.xml on a Cartesian gantry, open 5 cm above a dry sponge
     that rests on a table.

   Axes (qpos0 is the home pose: every gantry joint at 0, the gripper open):
     gantry_x, gantry_y  slides, m, +-0.25; position servos kp 5000 N/m, kv 300 / 200 N s/m
                         (damping ratio about 0.75 for the 7.5 / 3.5 kg they carry), +-200 / +-150 N
     gantry_z            slide, m, -0.15 (down) .. 0.25; kp 8000 N/m, kv 250 N s/m, +-100 N
     gantry_yaw          hinge about the vertical, rad, +-pi; kp 50 N m/rad, kv 2 N m s/rad, +-10 N m
     gripper/grip        the gripper's width servo: ctrl 0 (closed) .. 0.08 m (open), +-70 N
   ctrl order: gantry_x, gantry_y, gantry_z, gantry_yaw, gripper/grip.

   The gantry's carriages are counterbalanced (gravcomp 1); the z servo carries the 0.73 kg hand
   (0.9 mm of sag at kp 8000). Their geoms are visual only (contype = conaffinity = 0).
   Table top: z = 0.40 m. At home the TCP (site gripper/grip_site) is at (0, 0, 0.50) and the pads'
   gap (8 cm) straddles the 6 cm wide sponge; lowering gantry_z by 0.08 brings the TCP to the
   sponge's mid-height.
   Sensors: gripper/wrist_force, gripper/wrist_torque (site gripper/wrist), gripper/width. -->
<mujoco model="gantry_gripper">
  <compiler angle="radian"/>
  <extension><plugin plugin="mjsponge.sponge"/></extension>
  <option timestep="0.002" integrator="implicitfast"/>
  <visual><global offwidth="640" offheight="480"/></visual>

  <asset><model name="gripper" file="gripper.xml"/></asset>
  <include file="gantry.xml"/>

  <default>
    <default class="table_leg">
      <geom type="box" size="0.02 0.02 0.19" contype="0" conaffinity="0" rgba="0.45 0.33 0.22 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 -0.5 1.5" dir="0 0.3 -1"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.8 0.8 0.8 1"/>
    <camera name="task" pos="0.25 -0.35 0.62" xyaxes="0.8137 0.5812 0 -0.2026 0.2837 0.9373"/>

    <body name="table" pos="0 0 0.38">
      <geom name="table_top" type="box" size="0.35 0.3 0.02" rgba="0.6 0.45 0.3 1"/>
      <geom class="table_leg" pos="0.32 0.27 -0.19"/>
      <geom class="table_leg" pos="-0.32 0.27 -0.19"/>
      <geom class="table_leg" pos="0.32 -0.27 -0.19"/>
      <geom class="table_leg" pos="-0.32 -0.27 -0.19"/>
    </body>

    <body name="sponge" pos="0 0 0.42">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.03 0.03 0.02"/>
        <config key="spacing" value="0.01"/>
        <config key="young" value="3e4"/>
      </plugin>
    </body>
  </worldbody>

  <keyframe>
    <!-- qpos: gantry x y z yaw, left and right finger openings; ctrl: gantry x y z yaw, gripper width -->
    <key name="home" qpos="0 0 0 0 0.04 0.04" ctrl="0 0 0 0 0.08"/>
  </keyframe>
</mujoco>
