<!-- The Cartesian gantry carrying the parallel-jaw gripper of gripper.xml, as a fragment for
     <include file="gantry.xml"/> at the top level of a scene (gantry_gripper.xml, squeeze.xml,
     wipe.xml), placed after the scene's own <asset><model name="gripper" file="gripper.xml"/>
     (the scene declares it: mujoco 4.0.1 resolves a model asset inside an included file against
     the wrong folder). It brings the frame, the four axes with their servos and the gripper
     (prefix "gripper/"); the scene brings the table, the sponge, the camera and the keyframe.

   Axes (qpos0: every gantry joint at 0, the gripper open; the TCP, site gripper/grip_site, at
   (0, 0, 0.50), pointing down):
     gantry_x, gantry_y  slides, m, +-0.25; position servos kp 5000 N/m, kv 300 / 200 N s/m
                         (damping ratio about 0.75 for the 7.5 / 3.5 kg they carry), +-200 / +-150 N
     gantry_z            slide, m, -0.15 (down) .. 0.25; kp 8000 N/m, kv 250 N s/m, +-100 N
     gantry_yaw          hinge about the vertical, rad, +-pi; kp 50 N m/rad, kv 2 N m s/rad, +-10 N m
     gripper/grip        the gripper's width servo: ctrl 0 (closed) .. 0.08 m (open), +-70 N
   ctrl order: gantry_x, gantry_y, gantry_z, gantry_yaw, gripper/grip; qpos: the four axes, then
   the left and right finger openings.

   The carriages are counterbalanced (gravcomp 1); the z servo carries the 0.73 kg hand (0.9 mm of
   sag at kp 8000). Their geoms are visual only (contype = conaffinity = 0).
   Sensors: gripper/wrist_force, gripper/wrist_torque (site gripper/wrist), gripper/width. -->
<mujoco model="gantry">
  <default>
    <default class="frame">
      <geom type="box" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    </default>
  </default>

  <worldbody>
    <!-- fixed frame: four posts and two rails along x at y = +-0.4 -->
    <geom class="frame" size="0.02 0.02 0.485" pos="0.42 0.4 0.485"/>
    <geom class="frame" size="0.02 0.02 0.485" pos="-0.42 0.4 0.485"/>
    <geom class="frame" size="0.02 0.02 0.485" pos="0.42 -0.4 0.485"/>
    <geom class="frame" size="0.02 0.02 0.485" pos="-0.42 -0.4 0.485"/>
    <geom class="frame" size="0.44 0.02 0.02" pos="0 0.4 0.95"/>
    <geom class="frame" size="0.44 0.02 0.02" pos="0 -0.4 0.95"/>

    <body name="gantry_x" pos="0 0 0.95" gravcomp="1">
      <joint name="gantry_x" type="slide" axis="1 0 0" range="-0.25 0.25"/>
      <geom name="bridge" class="frame" size="0.03 0.38 0.025" mass="4" rgba="0.3 0.32 0.36 1"/>
      <body name="gantry_y" gravcomp="1">
        <joint name="gantry_y" type="slide" axis="0 1 0" range="-0.25 0.25"/>
        <geom name="carriage" class="frame" size="0.05 0.05 0.04" mass="1.5" rgba="0.85 0.45 0.1 1"/>
        <body name="gantry_z" gravcomp="1">
          <joint name="gantry_z" type="slide" axis="0 0 1" range="-0.15 0.25"/>
          <geom name="ram" class="frame" size="0.02 0.02 0.165" pos="0 0 -0.115" mass="1"/>
          <body name="gantry_yaw" pos="0 0 -0.3466" gravcomp="1">
            <joint name="gantry_yaw" type="hinge" axis="0 0 1" range="-3.1416 3.1416" armature="0.01"/>
            <geom name="yaw_motor" class="frame" type="cylinder" size="0.035 0.035" pos="0 0 0.035" mass="0.3"
                  rgba="0.85 0.45 0.1 1"/>
            <!-- the hand points down: its +z (approach) axis along world -z -->
            <frame quat="0 1 0 0">
              <attach model="gripper" body="hand" prefix="gripper/"/>
            </frame>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="gantry_x" joint="gantry_x" kp="5000" kv="300" ctrlrange="-0.25 0.25" forcerange="-200 200"/>
    <position name="gantry_y" joint="gantry_y" kp="5000" kv="200" ctrlrange="-0.25 0.25" forcerange="-150 150"/>
    <position name="gantry_z" joint="gantry_z" kp="8000" kv="250" ctrlrange="-0.15 0.25" forcerange="-100 100"/>
    <position name="gantry_yaw" joint="gantry_yaw" kp="50" kv="2" ctrlrange="-3.1416 3.1416" forcerange="-10 10"/>
  </actuator>
</mujoco>
