<!-- dia Kitchen on the arm (models/README.md "Kitchen on the arm"): the Panda of
     models/arms/panda.xml on a counter with D4RL's seven elements, laid out so that the
     kettle's start and goal are D4RL's world coordinates (start (-0.269, 0.35, 1.62) on the
     bottom left burner, goal (-0.23, 0.75, 1.62) on the top left burner) and every element is
     within the arm's reach. Joint signs follow D4RL's goals: knobs, light switch and
     microwave open towards negative angles, the slide cabinet towards +x, the hinge
     cabinet's right door towards positive angles. The arm's geoms (contype 1, conaffinity
     0) collide with every scene geom (conaffinity 1): arm-element contacts are on. -->
<mujoco model="dia_kitchen_arm">
  <compiler angle="radian"/>
  <!-- D4RL: 2 ms timestep, 40 substeps per 80 ms control step. Elliptic cones and impratio
       10 keep a pinch grasp on the kettle, as in the gripper Kitchen. -->
  <option timestep="0.002" gravity="0 0 -9.81" cone="elliptic" impratio="10"/>
  <default>
    <geom solref="0.01 1" solimp="0.95 0.99 0.001" contype="1" conaffinity="1"/>
    <default class="visual">
      <geom contype="0" conaffinity="0"/>
    </default>
    <default class="knob">
      <joint type="hinge" axis="0 1 0" limited="true" range="-1.2 0" damping="0.05" frictionloss="0.02"/>
      <geom type="box" size="0.006 0.01 0.04" pos="0 0 0.04" mass="0.02" rgba="0.85 0.85 0.2 1"/>
    </default>
    <default class="door">
      <joint type="hinge" axis="0 0 1" limited="true" damping="0.1" frictionloss="0.05"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.01" class="visual" rgba="0.8 0.8 0.8 1"/>
    <!-- Counter (top z 1.57) from y -0.25 to 0.95, the wall behind it. Both collide as
         planes (the counter's top, the wall's face): a box this large is within the
         bounding-sphere broadphase of every arm geom, and box-capsule tests on each substep
         cost more than the rest of the step (models/README.md "Kitchen on the arm", speed). -->
    <geom name="counter" type="box" pos="0 0.35 0.785" size="1.0 0.6 0.785" class="visual" rgba="0.6 0.45 0.3 1"/>
    <geom name="counter_top" type="plane" pos="0 0.35 1.57" size="1.0 0.6 0.01" rgba="0.6 0.45 0.3 1"/>
    <geom name="wall" type="box" pos="0 0.97 2.1" size="1.0 0.02 0.55" class="visual" rgba="0.9 0.9 0.85 1"/>
    <geom name="wall_face" type="plane" pos="0 0.95 2.1" zaxis="0 -1 0" size="1.0 0.55 0.01" rgba="0.9 0.9 0.85 1"/>
    <!-- Burner plates (visual): left column at D4RL's kettle start and goal. -->
    <geom name="bottom_left_plate" type="cylinder" pos="-0.269 0.35 1.571" size="0.08 0.001" class="visual" rgba="0.2 0.2 0.2 1"/>
    <geom name="top_left_plate" type="cylinder" pos="-0.23 0.75 1.571" size="0.08 0.001" class="visual" rgba="0.2 0.2 0.2 1"/>
    <geom name="bottom_right_plate" type="cylinder" pos="0.25 0.35 1.571" size="0.08 0.001" class="visual" rgba="0.2 0.2 0.2 1"/>
    <geom name="top_right_plate" type="cylinder" pos="0.25 0.75 1.571" size="0.08 0.001" class="visual" rgba="0.2 0.2 0.2 1"/>

    <!-- The arm on the counter, its x axis towards -x of the world (yaw pi): D4RL's start
         pose then holds the hand level, pointing into the kitchen (+y). -->
    <body name="panda_mount" pos="0 0.15 1.571" quat="0 0 0 1">
      <include file="panda.xml"/>
    </body>

    <!-- Four burner knobs on pedestals along the front edge, levers up from pivots 1 cm
         above the pedestals, pushed in -x (D4RL's object block: bottom right, bottom left,
         top right, top left). -->
    <geom name="knob_br_base" type="box" pos="0.45 -0.15 1.59" size="0.02 0.02 0.02" rgba="0.3 0.3 0.3 1"/>
    <body name="knob_br" pos="0.45 -0.15 1.62"><joint name="knob_br" class="knob"/><geom name="knob_br" class="knob"/></body>
    <geom name="knob_bl_base" type="box" pos="-0.45 -0.15 1.59" size="0.02 0.02 0.02" rgba="0.3 0.3 0.3 1"/>
    <body name="knob_bl" pos="-0.45 -0.15 1.62"><joint name="knob_bl" class="knob"/><geom name="knob_bl" class="knob"/></body>
    <geom name="knob_tr_base" type="box" pos="0.55 -0.15 1.59" size="0.02 0.02 0.02" rgba="0.3 0.3 0.3 1"/>
    <body name="knob_tr" pos="0.55 -0.15 1.62"><joint name="knob_tr" class="knob"/><geom name="knob_tr" class="knob"/></body>
    <geom name="knob_tl_base" type="box" pos="-0.35 -0.15 1.59" size="0.02 0.02 0.02" rgba="0.3 0.3 0.3 1"/>
    <body name="knob_tl" pos="-0.35 -0.15 1.62"><joint name="knob_tl" class="knob"/><geom name="knob_tl" class="knob"/></body>

    <!-- Light switch: a lever on a pedestal right of the arm, pushed in -x. -->
    <geom name="light_base" type="box" pos="0.45 0.45 1.59" size="0.02 0.02 0.02" rgba="0.3 0.3 0.3 1"/>
    <body name="light_switch" pos="0.45 0.45 1.62">
      <joint name="light_switch" class="knob" range="-0.9 0"/>
      <geom name="light_switch" class="knob" rgba="0.9 0.5 0.1 1"/>
    </body>

    <!-- Upper cabinets on the wall (the hinge cabinet's bottom at z 2.1, so the wrist passes under it carrying the kettle;
         the slide cabinet's at 1.85, within the turned hand's reach). Slide cabinet (right): a 0.3 m door on a
         slide along +x, 0..0.45 m, its handle towards the arm. -->
    <geom name="slide_cabinet_box" type="box" pos="0.45 0.85 2.05" size="0.35 0.1 0.2" rgba="0.85 0.85 0.8 1"/>
    <body name="slide_cabinet" pos="0.25 0.735 2.0">
      <joint name="slide_cabinet" type="slide" axis="1 0 0" limited="true" range="0 0.45" damping="2" frictionloss="0.5"/>
      <geom name="slide_door" type="box" size="0.15 0.01 0.14" mass="0.5" rgba="0.5 0.7 0.9 1"/>
      <geom name="slide_handle" type="box" pos="-0.12 -0.035 -0.05" size="0.01 0.025 0.07" mass="0.02" rgba="0.2 0.2 0.2 1"/>
    </body>
    <!-- Hinge cabinet (left): two doors on vertical hinges at its outer edges; the left door
         opens towards negative angles, the right door towards positive ones (D4RL's goal
         opens the right door to 1.45 rad and keeps the left one shut). -->
    <geom name="hinge_cabinet_box" type="box" pos="-0.45 0.85 2.3" size="0.35 0.1 0.2" rgba="0.85 0.85 0.8 1"/>
    <body name="hinge_left_door" pos="-0.8 0.735 2.3">
      <joint name="hinge_left" class="door" range="-1.7 0"/>
      <geom name="hinge_left_door" type="box" pos="0.17 0 0" size="0.17 0.01 0.19" mass="0.5" rgba="0.5 0.7 0.9 1"/>
      <geom name="hinge_left_handle" type="box" pos="0.32 -0.035 -0.05" size="0.01 0.025 0.07" mass="0.02" rgba="0.2 0.2 0.2 1"/>
    </body>
    <body name="hinge_right_door" pos="-0.1 0.735 2.3">
      <joint name="hinge_right" class="door" range="0 1.7"/>
      <geom name="hinge_right_door" type="box" pos="-0.17 0 0" size="0.17 0.01 0.19" mass="0.5" rgba="0.5 0.7 0.9 1"/>
      <geom name="hinge_right_handle" type="box" pos="-0.32 -0.035 -0.05" size="0.01 0.025 0.07" mass="0.02" rgba="0.2 0.2 0.2 1"/>
    </body>

    <!-- Microwave on the counter, left of the arm, its door on a vertical hinge at the left
         edge opening towards negative angles, pulled by a T handle (as in the gripper
         Kitchen). -->
    <geom name="microwave" type="box" pos="-0.75 0.55 1.695" size="0.15 0.13 0.125" rgba="0.7 0.7 0.7 1"/>
    <body name="microwave_door" pos="-0.9 0.405 1.695">
      <joint name="microwave" class="door" range="-1.6 0"/>
      <geom name="microwave_door" type="box" pos="0.15 0 0" size="0.15 0.01 0.1" mass="0.5" rgba="0.25 0.25 0.3 1"/>
      <geom name="microwave_standoff" type="box" pos="0.27 -0.04 0" size="0.008 0.03 0.006" mass="0.01" rgba="0.2 0.2 0.2 1"/>
      <geom name="microwave_handle" type="box" pos="0.27 -0.076 0.03" size="0.012 0.006 0.06" mass="0.02" rgba="0.2 0.2 0.2 1"/>
    </body>

    <!-- Kettle: a free body (0.45 kg) with a handle bar along x, at D4RL's start. -->
    <body name="kettle" pos="-0.269 0.35 1.62">
      <freejoint name="kettle"/>
      <geom name="kettle_body" type="box" size="0.06 0.05 0.05" mass="0.4" condim="4" friction="1 0.01 0.0001" rgba="0.8 0.1 0.1 1"/>
      <geom name="kettle_post_l" type="box" pos="-0.035 0 0.07" size="0.006 0.006 0.02" mass="0.01" rgba="0.3 0.3 0.3 1"/>
      <geom name="kettle_post_r" type="box" pos="0.035 0 0.07" size="0.006 0.006 0.02" mass="0.01" rgba="0.3 0.3 0.3 1"/>
      <geom name="kettle_handle" type="box" pos="0 0 0.098" size="0.045 0.008 0.008" mass="0.03" condim="4" friction="1.5 0.05 0.0001" rgba="0.3 0.3 0.3 1"/>
    </body>
  </worldbody>
  <!-- An element on its joint never needs contacts with the static scene (its joint range
       keeps it out of its cabinet, pedestal or wall) nor the two hinge doors with each other;
       these pairs would otherwise be tested every substep (models/README.md "Kitchen on the
       arm", speed). The arm, the kettle and the elements still collide with each other. -->
  <contact>
    <exclude body1="world" body2="knob_br"/>
    <exclude body1="world" body2="knob_bl"/>
    <exclude body1="world" body2="knob_tr"/>
    <exclude body1="world" body2="knob_tl"/>
    <exclude body1="world" body2="light_switch"/>
    <exclude body1="world" body2="slide_cabinet"/>
    <exclude body1="world" body2="hinge_left_door"/>
    <exclude body1="world" body2="hinge_right_door"/>
    <exclude body1="world" body2="microwave_door"/>
    <exclude body1="hinge_left_door" body2="hinge_right_door"/>
  </contact>
</mujoco>
