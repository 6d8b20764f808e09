<!--
  The parallel two-finger gripper alone, attached by handlfd to another arm's flange
  site (e.g. a MuJoCo Menagerie arm): 10 cm opening, force-limited position control.
  Site "tcp" lies between the finger pads (z: approach, y: opening direction).
-->
<mujoco model="handlfd_gripper">
  <worldbody>
    <body name="gripper" gravcomp="1">
      <geom name="palm" type="box" size="0.03 0.075 0.02" pos="0 0 0.02" mass="0.6" contype="2"
            conaffinity="1" rgba="0.2 0.2 0.22 1"/>
      <site name="flange" pos="0 0 0" size="0.005"/>
      <body name="finger_left" pos="0 0 0.04" gravcomp="1">
        <joint name="finger_left" type="slide" axis="0 1 0" range="0 0.05" damping="5" armature="0.01"/>
        <geom name="finger_left" type="box" size="0.012 0.006 0.04" pos="0 0.006 0.04" mass="0.05"
              contype="2" conaffinity="1" condim="6" friction="1.6 0.05 0.002" solref="0.004 1"
              solimp="0.95 0.99 0.001" priority="1" rgba="0.25 0.25 0.27 1"/>
      </body>
      <body name="finger_right" pos="0 0 0.04" gravcomp="1">
        <joint name="finger_right" type="slide" axis="0 -1 0" range="0 0.05" damping="5" armature="0.01"/>
        <geom name="finger_right" type="box" size="0.012 0.006 0.04" pos="0 -0.006 0.04" mass="0.05"
              contype="2" conaffinity="1" condim="6" friction="1.6 0.05 0.002" solref="0.004 1"
              solimp="0.95 0.99 0.001" priority="1" rgba="0.25 0.25 0.27 1"/>
      </body>
      <site name="tcp" pos="0 0 0.105" size="0.006" rgba="0 1 0 1"/>
    </body>
  </worldbody>
  <actuator>
    <position name="finger_left" joint="finger_left" kp="600" kv="30" ctrlrange="0 0.05" forcerange="-30 30"/>
    <position name="finger_right" joint="finger_right" kp="600" kv="30" ctrlrange="0 0.05" forcerange="-30 30"/>
  </actuator>
</mujoco>
