<!-- dia Kitchen (D4RL / relay-policy-learning Franka Kitchen stand-in), docs: models/README.md.
     A counter (top at z = 0.8) against a back wall with six manipulable elements, each on
     its own joint, and a floating two-finger gripper instead of the Franka arm (TASKS.md
     allows the stand-in for the Robomimic tasks; here it keeps the task fast and the
     scripted demonstrators simple). The gripper keeps a fixed orientation, fingers
     pointing down: three slide joints (world x, y, z) driven by position servos, the
     gripper weight cancelled by a constant qfrc_applied set by the env, two fingers as in
     Lift. Elements, in D4RL's order of the object block:
       bottom burner knob, top burner knob: levers on hinges about world y (pushed in -x),
       light switch: a lever on a hinge about world y (pushed in -x),
       slide cabinet: a door on a slide joint along world x (pushed in +x by its handle),
       microwave: a door on a vertical hinge at its left edge (pulled open by its handle),
       kettle: a free body with a handle bar on top (grasped and carried to the top burner).
     Joint ranges and goals are chosen so that D4RL's 0.3 threshold needs most of the
     motion (kitchen_env.h lists them). -->
<mujoco model="dia_kitchen">
  <compiler angle="radian"/>
  <!-- 500 Hz simulation, 40 substeps per 12.5 Hz control step. Elliptic friction cones
       with a high impratio make the pinch grasp on the kettle hold, as in Lift. -->
  <option timestep="0.002" gravity="0 0 -9.81" cone="elliptic" impratio="10"/>
  <default>
    <geom solref="0.01 1" solimp="0.95 0.99 0.001" contype="1" conaffinity="1"/>
    <default class="visual">
      <geom contype="0" conaffinity="0"/>
    </default>
    <default class="lever">
      <joint type="hinge" axis="0 1 0" limited="true" damping="0.05" frictionloss="0.02"/>
      <geom type="box" size="0.006 0.01 0.04" pos="0 0 0.04" mass="0.02" rgba="0.85 0.85 0.2 1"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.01" class="visual" rgba="0.8 0.8 0.8 1"/>
    <geom name="counter" type="box" pos="0 0.35 0.4" size="0.9 0.3 0.4" rgba="0.6 0.45 0.3 1"/>
    <geom name="wall" type="box" pos="0 0.67 1.2" size="0.9 0.02 0.4" rgba="0.9 0.9 0.85 1"/>
    <!-- Burner plates (visual): the kettle's goal is the top burner. -->
    <geom name="bottom_burner_plate" type="cylinder" pos="-0.2 0.2 0.801" size="0.07 0.001"
          class="visual" rgba="0.2 0.2 0.2 1"/>
    <geom name="top_burner_plate" type="cylinder" pos="-0.2 0.45 0.801" size="0.07 0.001"
          class="visual" rgba="0.2 0.2 0.2 1"/>

    <!-- Burner knobs: pedestals on the front of the counter, levers pointing up from pivots
         1 cm above them (a lever's bottom corners swing below its pivot). -->
    <geom name="bottom_knob_base" type="box" pos="-0.05 0.12 0.82" size="0.02 0.02 0.02" rgba="0.3 0.3 0.3 1"/>
    <body name="bottom_knob" pos="-0.05 0.12 0.85">
      <joint name="bottom_knob" class="lever" range="-1.05 0"/>
      <geom name="bottom_knob" class="lever"/>
    </body>
    <geom name="top_knob_base" type="box" pos="0.05 0.12 0.82" size="0.02 0.02 0.02" rgba="0.3 0.3 0.3 1"/>
    <body name="top_knob" pos="0.05 0.12 0.85">
      <joint name="top_knob" class="lever" range="-1.05 0"/>
      <geom name="top_knob" class="lever"/>
    </body>

    <!-- Light switch: a lever on a pedestal at the back of the counter. -->
    <geom name="light_base" type="box" pos="0.25 0.5 0.82" size="0.02 0.02 0.02" rgba="0.3 0.3 0.3 1"/>
    <body name="light_switch" pos="0.25 0.5 0.85">
      <joint name="light_switch" class="lever" range="-0.75 0"/>
      <geom name="light_switch" class="lever" rgba="0.9 0.5 0.1 1"/>
    </body>

    <!-- Slide cabinet door: 0.2 m wide, slides up to 0.5 m to the right along a rail
         (the rail itself is not modelled). Its handle protrudes towards the robot. -->
    <body name="slide_cabinet" pos="0.5 0.55 0.9">
      <joint name="slide_cabinet" type="slide" axis="1 0 0" limited="true" range="0 0.5"
             damping="2" frictionloss="0.5"/>
      <geom name="slide_door" type="box" size="0.1 0.01 0.09" mass="0.5" rgba="0.5 0.7 0.9 1"/>
      <geom name="slide_handle" type="box" pos="-0.08 -0.035 0" size="0.01 0.025 0.07" mass="0.02"
            rgba="0.2 0.2 0.2 1"/>
    </body>

    <!-- Microwave: a box on the counter, its door on a vertical hinge at the left edge;
         negative angles open it towards the robot (D4RL's sign). The handle is a T: a
         short standoff at mid-height and a vertical bar, leaving a 6 cm gap a
         finger hooks into. -->
    <geom name="microwave" type="box" pos="-0.5 0.5 0.925" size="0.15 0.13 0.125" rgba="0.7 0.7 0.7 1"/>
    <body name="microwave_door" pos="-0.65 0.355 0.925">
      <joint name="microwave" type="hinge" axis="0 0 1" limited="true" range="-1.6 0"
             damping="0.1" frictionloss="0.05"/>
      <geom name="microwave_door" type="box" pos="0.15 0 0" size="0.15 0.01 0.1" mass="0.5"
            rgba="0.25 0.25 0.3 1"/>
      <geom name="microwave_standoff" type="box" pos="0.27 -0.04 0" size="0.008 0.03 0.006"
            mass="0.01" rgba="0.2 0.2 0.2 1"/>
      <geom name="microwave_handle" type="box" pos="0.27 -0.076 0.03" size="0.012 0.006 0.06"
            mass="0.02" rgba="0.2 0.2 0.2 1"/>
    </body>

    <!-- Kettle: a free body (0.45 kg) with a handle bar along x on two posts. -->
    <body name="kettle" pos="0.3 0.12 0.85">
      <freejoint name="kettle"/>
      <geom name="kettle_body" type="box" size="0.06 0.05 0.05" mass="0.4" condim="4"
            friction="1 0.01 0.0001" rgba="0.8 0.1 0.1 1"/>
      <geom name="kettle_post_l" type="box" pos="-0.035 0 0.07" size="0.006 0.006 0.02" mass="0.01"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="kettle_post_r" type="box" pos="0.035 0 0.07" size="0.006 0.006 0.02" mass="0.01"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="kettle_handle" type="box" pos="0 0 0.098" size="0.045 0.008 0.008" mass="0.03"
            condim="4" friction="1.5 0.01 0.0001" rgba="0.3 0.3 0.3 1"/>
    </body>

    <!-- The gripper: its origin is the grasp point ("eef"), 1 cm above the fingertips.
         Fingers close along world y; the palm is no wider in x than the fingers, so a
         finger can push a handle without the palm touching it first. -->
    <body name="gripper" pos="0 0.05 1.1">
      <joint name="gripper_x" type="slide" axis="1 0 0" damping="48"/>
      <joint name="gripper_y" type="slide" axis="0 1 0" damping="48"/>
      <joint name="gripper_z" type="slide" axis="0 0 1" damping="48"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="2e-3 2e-3 2e-3"/>
      <site name="eef" pos="0 0 0" size="0.005"/>
      <geom name="palm" type="box" pos="0 0 0.08" size="0.012 0.045 0.01" rgba="0.3 0.3 0.3 1"/>
      <body name="finger_l" pos="0 0.006 0">
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 0.03" limited="true" damping="14"/>
        <inertial pos="0 0 0.03" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <geom name="finger_l" type="box" pos="0 0 0.03" size="0.012 0.006 0.04" condim="4"
              friction="1.5 0.01 0.0001" rgba="0.2 0.2 0.8 1"/>
      </body>
      <body name="finger_r" pos="0 -0.006 0">
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 0.03" limited="true" damping="14"/>
        <inertial pos="0 0 0.03" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <geom name="finger_r" type="box" pos="0 0 0.03" size="0.012 0.006 0.04" condim="4"
              friction="1.5 0.01 0.0001" rgba="0.2 0.2 0.8 1"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="gripper" body2="finger_l"/>
    <exclude body1="gripper" body2="finger_r"/>
    <exclude body1="finger_l" body2="finger_r"/>
  </contact>
  <actuator>
    <!-- Gripper base: position servos, kp = m w^2 with w = 40 rad/s for the 0.6 kg hand
         (critically damped with the joints' damping 48 = 2 m w); force-limited so a hand
         pushing a lever to its stop cannot break the scene. -->
    <position name="gripper_x" joint="gripper_x" kp="960" forcelimited="true" forcerange="-40 40"/>
    <position name="gripper_y" joint="gripper_y" kp="960" forcelimited="true" forcerange="-40 40"/>
    <position name="gripper_z" joint="gripper_z" kp="960" forcelimited="true" forcerange="-40 40"/>
    <position name="finger_l" joint="finger_l" kp="1000" forcelimited="true" forcerange="-10 10"/>
    <position name="finger_r" joint="finger_r" kp="1000" forcelimited="true" forcerange="-10 10"/>
  </actuator>
</mujoco>
