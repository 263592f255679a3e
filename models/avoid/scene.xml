<!-- dia Avoid (D3IL "avoiding" as DPPO fine-tunes it), docs: models/README.md.
     A vertical rod (radius 0.01) on two slide joints, driven to a desired planar position
     by stiff, force-limited position servos, among six static cylinders. Only rod-obstacle
     contacts exist (the floor neither collides nor is collided with). -->
<mujoco model="dia_avoid">
  <compiler angle="radian"/>
  <!-- 1 ms steps: an env step (35 ms) is 35 substeps. The servo's natural frequency
       (sqrt(kp/m) = 141 rad/s) times dt is 0.14: well inside Euler's stable range. -->
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <default>
    <!-- Stiff, nearly critically damped contacts so the rod stops within a few mm of an
         obstacle's surface instead of sinking in; solref's time constant >= 2 dt. -->
    <geom solref="0.004 1" solimp="0.95 0.99 0.001" friction="0.3 0.005 0.0001"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.01" pos="0.5 0.1 0" contype="0" conaffinity="0"
          rgba="0.9 0.9 0.9 1"/>
    <!-- row 1 (y = -0.1) -->
    <geom name="obstacle_0" type="cylinder" pos="0.5 -0.1 0.05" size="0.03 0.05" contype="1" conaffinity="1" rgba="0.8 0.2 0.2 1"/>
    <!-- row 2 (y = 0.08) -->
    <geom name="obstacle_1" type="cylinder" pos="0.425 0.08 0.05" size="0.025 0.05" contype="1" conaffinity="1" rgba="0.8 0.2 0.2 1"/>
    <geom name="obstacle_2" type="cylinder" pos="0.575 0.08 0.05" size="0.025 0.05" contype="1" conaffinity="1" rgba="0.8 0.2 0.2 1"/>
    <!-- row 3 (y = 0.26) -->
    <geom name="obstacle_3" type="cylinder" pos="0.35 0.26 0.05" size="0.025 0.05" contype="1" conaffinity="1" rgba="0.8 0.2 0.2 1"/>
    <geom name="obstacle_4" type="cylinder" pos="0.5 0.26 0.05" size="0.025 0.05" contype="1" conaffinity="1" rgba="0.8 0.2 0.2 1"/>
    <geom name="obstacle_5" type="cylinder" pos="0.65 0.26 0.05" size="0.025 0.05" contype="1" conaffinity="1" rgba="0.8 0.2 0.2 1"/>
    <!-- The end effector. Joint positions are world x, y (body origin at 0). -->
    <body name="rod" pos="0 0 0">
      <joint name="rod_x" type="slide" axis="1 0 0" damping="28"/>
      <joint name="rod_y" type="slide" axis="0 1 0" damping="28"/>
      <inertial pos="0 0 0.06" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
      <geom name="rod" type="cylinder" pos="0 0 0.06" size="0.01 0.04" contype="1" conaffinity="1"
            rgba="0.2 0.3 0.9 1"/>
    </body>
  </worldbody>
  <actuator>
    <!-- Force limits bound the push into an obstacle when the desired position runs
         inside it, so the contact (not the servo) decides where the rod stops. -->
    <position name="servo_x" joint="rod_x" kp="2000" forcelimited="true" forcerange="-20 20"/>
    <position name="servo_y" joint="rod_y" kp="2000" forcelimited="true" forcerange="-20 20"/>
  </actuator>
</mujoco>
