<!-- dia Lift (robomimic/robosuite Lift stand-in), docs: models/README.md.
     A floating two-finger gripper (the Panda's stand-in) over a table whose top is at
     z = 0.8, and a cube. The gripper base is a free body driven by a pose servo written in
     lift_env.cpp (forces and torques through xfrc_applied, with gravity compensation), the
     fingers by force-limited position servos. The cube's size is set per episode by the
     env (geom_size, mass, inertia); the value here is the nominal 0.021. -->
<mujoco model="dia_lift">
  <compiler angle="radian"/>
  <!-- 500 Hz simulation, 25 substeps per 20 Hz control step. Elliptic friction cones with a
       high impratio make pinch grasps hold without creeping. -->
  <option timestep="0.002" gravity="0 0 -9.81" cone="elliptic" impratio="10"/>
  <default>
    <geom solref="0.01 1" solimp="0.95 0.99 0.001"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.01" contype="0" conaffinity="0" rgba="0.8 0.8 0.8 1"/>
    <geom name="table" type="box" pos="0 0 0.4" size="0.4 0.4 0.4" friction="1 0.005 0.0001"
          contype="1" conaffinity="1" rgba="0.6 0.45 0.3 1"/>
    <body name="cube" pos="0 0 0.821">
      <freejoint name="cube_joint"/>
      <!-- Explicit inertial: the env rescales mass and inertia with the sampled size
           (density 1000 kg/m^3, robosuite's cube). -->
      <inertial pos="0 0 0" mass="0.074088" diaginertia="2.178e-5 2.178e-5 2.178e-5"/>
      <geom name="cube" type="box" size="0.021 0.021 0.021" condim="4" friction="1.5 0.01 0.0001"
            contype="1" conaffinity="1" rgba="0.9 0.1 0.1 1"/>
    </body>
    <!-- The gripper. Its origin is the grasp point (the "eef" site); fingers hang below the
         palm and close along the gripper's y axis. -->
    <body name="gripper" pos="-0.1 0 1.0">
      <freejoint name="gripper_joint"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="2e-3 2e-3 2e-3"/>
      <site name="eef" pos="0 0 0" size="0.005"/>
      <geom name="palm" type="box" pos="0 0 0.06" size="0.02 0.06 0.01" contype="1" conaffinity="1"
            rgba="0.3 0.3 0.3 1"/>
      <body name="finger_l" pos="0 0.006 0">
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 0.04" limited="true" damping="14"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <geom name="finger_l" type="box" pos="0 0 0.02" size="0.012 0.006 0.03" condim="4"
              friction="1.5 0.01 0.0001" contype="1" conaffinity="1" rgba="0.2 0.2 0.8 1"/>
      </body>
      <body name="finger_r" pos="0 -0.006 0">
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 0.04" limited="true" damping="14"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <geom name="finger_r" type="box" pos="0 0 0.02" size="0.012 0.006 0.03" condim="4"
              friction="1.5 0.01 0.0001" contype="1" conaffinity="1" rgba="0.2 0.2 0.8 1"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- The fingers slide past each other's bodies inside the hand; only pads touch the world. -->
    <exclude body1="gripper" body2="finger_l"/>
    <exclude body1="gripper" body2="finger_r"/>
    <exclude body1="finger_l" body2="finger_r"/>
  </contact>
  <actuator>
    <!-- Force limits: the grip is a bounded squeeze (10 N per finger), whatever the command. -->
    <position name="finger_l" joint="finger_l" kp="1000" forcelimited="true" forcerange="-10 10"/>
    <position name="finger_r" joint="finger_r" kp="1000" forcelimited="true" forcerange="-10 10"/>
  </actuator>
</mujoco>
