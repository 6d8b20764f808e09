<!--
  KUKA LBR iiwa 14 R820 with a parallel two-finger gripper, written for handlfd.

  Kinematics after the manufacturer's data: joint axes z, y, z, y, z, y, z in the
  zero configuration (arm straight up), joint 2 at 0.36 m, joint 4 at 0.78 m,
  joint 6 at 1.18 m, flange at 1.306 m above the base; joint limits +-170, +-120,
  +-170, +-120, +-170, +-120, +-175 deg; maximum torques 320, 320, 176, 176, 110,
  40, 40 N m; link masses approximate (29.5 kg in all). Simple capsule geometry.

  The gripper stands in for the thesis's Baxter electric gripper: two fingers
  that slide 0-5 cm each (10 cm opening, a 6 cm cube fits), position-controlled
  with a force limit. Site "tcp" sits between the finger pads: z is the approach
  axis, y the direction in which the fingers open (the hand frame of thesis 3.4.2).

  Collision classes: the robot (contype 2) touches the world (conaffinity 1) but
  not itself; world geoms (table, cubes) have contype 1 and conaffinity 3.
-->
<mujoco model="iiwa14_gripper">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="iiwa">
      <joint damping="2.0" armature="0.1" frictionloss="0.1"/>
      <position kp="4000" kv="300"/>
      <geom type="capsule" contype="2" conaffinity="1" condim="3" rgba="0.92 0.45 0.1 1"/>
    </default>
    <default class="finger">
      <joint type="slide" damping="5" armature="0.01" range="0 0.05"/>
      <position kp="600" kv="30" ctrlrange="0 0.05" forcerange="-30 30"/>
      <geom type="box" contype="2" conaffinity="1" condim="6" friction="1.6 0.05 0.002"
            solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.25 0.25 0.27 1" priority="1"/>
    </default>
  </default>
  <worldbody>
    <body name="robot_base" pos="0 0 0">
      <geom class="iiwa" type="cylinder" size="0.11 0.08" pos="0 0 0.08" mass="5" rgba="0.3 0.3 0.3 1"/>
      <body name="link1" pos="0 0 0.1575" gravcomp="1">
        <joint name="joint1" class="iiwa" axis="0 0 1" range="-2.967 2.967"/>
        <geom class="iiwa" size="0.075" fromto="0 0 0 0 0 0.2025" mass="4"/>
        <body name="link2" pos="0 0 0.2025" gravcomp="1">
          <joint name="joint2" class="iiwa" axis="0 1 0" range="-2.094 2.094"/>
          <geom class="iiwa" size="0.075" fromto="0 0 0 0 0 0.2045" mass="4"/>
          <body name="link3" pos="0 0 0.2045" gravcomp="1">
            <joint name="joint3" class="iiwa" axis="0 0 1" range="-2.967 2.967"/>
            <geom class="iiwa" size="0.065" fromto="0 0 0 0 0 0.2155" mass="3"/>
            <body name="link4" pos="0 0 0.2155" gravcomp="1">
              <joint name="joint4" class="iiwa" axis="0 -1 0" range="-2.094 2.094"/>
              <geom class="iiwa" size="0.065" fromto="0 0 0 0 0 0.1845" mass="2.7"/>
              <body name="link5" pos="0 0 0.1845" gravcomp="1">
                <joint name="joint5" class="iiwa" axis="0 0 1" range="-2.967 2.967"/>
                <geom class="iiwa" size="0.055" fromto="0 0 0 0 0 0.2155" mass="1.7"/>
                <body name="link6" pos="0 0 0.2155" gravcomp="1">
                  <joint name="joint6" class="iiwa" axis="0 1 0" range="-2.094 2.094"/>
                  <geom class="iiwa" size="0.055" fromto="0 0 0 0 0 0.081" mass="1.8"/>
                  <body name="link7" pos="0 0 0.081" gravcomp="1">
                    <joint name="joint7" class="iiwa" axis="0 0 1" range="-3.054 3.054"/>
                    <geom class="iiwa" type="cylinder" size="0.045 0.0225" pos="0 0 0.0225" mass="0.3"
                          rgba="0.3 0.3 0.3 1"/>
                    <body name="gripper" pos="0 0 0.045" gravcomp="1">
                      <geom name="palm" class="iiwa" type="box" size="0.03 0.075 0.02" pos="0 0 0.02"
                            mass="0.6" rgba="0.2 0.2 0.22 1"/>
                      <site name="flange" pos="0 0 0" size="0.005"/>
                      <body name="finger_left" pos="0 0 0.04" gravcomp="1">
                        <joint name="finger_left" class="finger" axis="0 1 0"/>
                        <geom name="finger_left" class="finger" size="0.012 0.006 0.04" pos="0 0.006 0.04"
                              mass="0.05"/>
                      </body>
                      <body name="finger_right" pos="0 0 0.04" gravcomp="1">
                        <joint name="finger_right" class="finger" axis="0 -1 0"/>
                        <geom name="finger_right" class="finger" size="0.012 0.006 0.04" pos="0 -0.006 0.04"
                              mass="0.05"/>
                      </body>
                      <site name="tcp" pos="0 0 0.105" size="0.006" rgba="0 1 0 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="joint1" class="iiwa" joint="joint1" forcerange="-320 320" ctrlrange="-2.967 2.967"/>
    <position name="joint2" class="iiwa" joint="joint2" forcerange="-320 320" ctrlrange="-2.094 2.094"/>
    <position name="joint3" class="iiwa" joint="joint3" forcerange="-176 176" ctrlrange="-2.967 2.967"/>
    <position name="joint4" class="iiwa" joint="joint4" forcerange="-176 176" ctrlrange="-2.094 2.094"/>
    <position name="joint5" class="iiwa" joint="joint5" forcerange="-110 110" ctrlrange="-2.967 2.967"
              kp="1500" kv="100"/>
    <position name="joint6" class="iiwa" joint="joint6" forcerange="-40 40" ctrlrange="-2.094 2.094"
              kp="800" kv="50"/>
    <position name="joint7" class="iiwa" joint="joint7" forcerange="-40 40" ctrlrange="-3.054 3.054"
              kp="500" kv="30"/>
    <position name="finger_left" class="finger" joint="finger_left"/>
    <position name="finger_right" class="finger" joint="finger_right"/>
  </actuator>
</mujoco>
