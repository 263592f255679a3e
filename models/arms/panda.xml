<!-- dia's Franka Emika Panda: seven revolute joints and a two-finger hand, written from
     Franka's published kinematics and limits and the identified link inertias (sources and
     every constant: models/README.md "The Panda arm"). Included by a task scene inside a
     mount body: <body name="panda_mount" pos=... euler=...><include file="panda.xml"/></body>.

     Frames: every link body is placed at its joint with Craig's (modified) Denavit-Hartenberg
     convention, T(i-1 -> i) = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i), so
     a body's pos is RotX(alpha) (a, 0, d) and its quat is RotX(alpha); the joint turns
     about the body's z axis. The inertial pos/fullinertia of link i are given in that same
     frame (the identification paper uses it too).

     Geometry: capsules and boxes that roughly follow the real links (collision only, no
     meshes). Arm geoms have contype 1, conaffinity 0: they collide with the scene's geoms
     (conaffinity 1) but never with each other (see models/README.md "The Panda arm" for
     why self-collision is off).

     The joints carry no damping, friction or armature: the controllers (models/arms/*) are
     torque controllers over MuJoCo's mass matrix and bias forces, as libfranka's torque
     interface, which compensates the real joints' friction. Each finger has 10 N s/m of
     damping, integrated implicitly, to keep the 15 g finger stable under its servo. -->
<mujoco model="panda">
  <body name="panda_link0">
    <inertial pos="-0.041018 -0.00014 0.049974" mass="0.629769"
              fullinertia="0.00315 0.00388 0.004285 8.2904e-07 0.00015 8.2299e-06"/>
    <geom name="panda_link0" type="cylinder" pos="0 0 0.07" size="0.075 0.07"
          contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
    <body name="panda_link1" pos="0 0 0.333">
      <joint name="panda_joint1" type="hinge" axis="0 0 1" limited="true" range="-2.8973 2.8973" solreflimit="0.005 1"/>
      <inertial pos="0.003875 0.002081 -0.04762" mass="4.970684"
                fullinertia="0.70337 0.70661 0.009117 -0.000139 0.006772 0.019169"/>
      <geom name="panda_link1" type="capsule" fromto="0 0 -0.18 0 0 -0.03" size="0.06"
            contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
      <body name="panda_link2" pos="0 0 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
        <joint name="panda_joint2" type="hinge" axis="0 0 1" limited="true" range="-1.7628 1.7628" solreflimit="0.005 1"/>
        <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926"
                  fullinertia="0.007962 0.02811 0.025995 -0.003925 0.010254 0.000704"/>
        <geom name="panda_link2_joint" type="capsule" fromto="0 0 -0.055 0 0 0.055" size="0.06"
              contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
        <geom name="panda_link2" type="capsule" fromto="0 -0.05 0 0 -0.2 0" size="0.06"
              contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
        <body name="panda_link3" pos="0 -0.316 0" quat="0.7071067811865476 0.7071067811865476 0 0">
          <joint name="panda_joint3" type="hinge" axis="0 0 1" limited="true" range="-2.8973 2.8973" solreflimit="0.005 1"/>
          <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604"
                    fullinertia="0.037242 0.036155 0.01083 -0.004761 -0.011396 -0.012805"/>
          <geom name="panda_link3" type="capsule" fromto="0 0 -0.1 0 0 -0.02" size="0.06"
                contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
          <geom name="panda_link3_elbow" type="capsule" fromto="0.0825 0.05 0 0.0825 -0.05 0" size="0.055"
                contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
          <body name="panda_link4" pos="0.0825 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
            <joint name="panda_joint4" type="hinge" axis="0 0 1" limited="true" range="-3.0718 -0.0698" solreflimit="0.005 1"/>
            <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895"
                      fullinertia="0.025853 0.019552 0.028323 0.007796 -0.001332 0.008641"/>
            <geom name="panda_link4" type="capsule" fromto="0 0.03 0 -0.0825 0.1 0" size="0.055"
                  contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
            <body name="panda_link5" pos="-0.0825 0.384 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
              <joint name="panda_joint5" type="hinge" axis="0 0 1" limited="true" range="-2.8973 2.8973" solreflimit="0.005 1"/>
              <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946"
                        fullinertia="0.035549 0.029474 0.008627 -0.002117 -0.004037 0.000229"/>
              <geom name="panda_link5" type="capsule" fromto="0 0 -0.27 0 0 -0.06" size="0.05"
                    contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
              <body name="panda_link6" pos="0 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                <joint name="panda_joint6" type="hinge" axis="0 0 1" limited="true" range="-0.0175 3.7525" solreflimit="0.005 1"/>
                <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555"
                          fullinertia="0.001964 0.004354 0.005433 0.000109 -0.001158 0.000341"/>
                <geom name="panda_link6" type="capsule" fromto="0 0 -0.04 0 0 0.03" size="0.05"
                      contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
                <body name="panda_link7" pos="0.088 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                  <joint name="panda_joint7" type="hinge" axis="0 0 1" limited="true" range="-2.8973 2.8973" solreflimit="0.005 1"/>
                  <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522"
                            fullinertia="0.012516 0.010027 0.004815 -0.000428 -0.001196 -0.000741"/>
                  <geom name="panda_link7" type="capsule" fromto="0 0 -0.03 0 0 0.08" size="0.045"
                        contype="1" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
                  <!-- The flange is 0.107 m along link 7's z; the hand sits on it turned -45
                       degrees about z, and its TCP is 0.1034 m further (Franka's docs). -->
                  <site name="panda_flange" pos="0 0 0.107" size="0.005"/>
                  <body name="panda_hand" pos="0 0 0.107" quat="0.9238795325112867 0 0 -0.3826834323650898">
                    <inertial pos="-0.01 0 0.03" mass="0.73" diaginertia="0.001 0.0025 0.0017"/>
                    <geom name="panda_hand" type="box" pos="0 0 0.03" size="0.025 0.095 0.028"
                          contype="1" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
                    <site name="panda_tcp" pos="0 0 0.1034" size="0.005"/>
                    <!-- The fingers slide along the hand's y axis, 0..0.04 m each (Franka Hand:
                         0..80 mm between the fingers). At 0 the pads touch at y = 0. -->
                    <body name="panda_finger_left" pos="0 0 0.0584">
                      <joint name="panda_finger_left" type="slide" axis="0 1 0" limited="true"
                             range="0 0.04" damping="10"/>
                      <inertial pos="0 0.008 0.025" mass="0.015" diaginertia="2.375e-06 2.375e-06 7.5e-07"/>
                      <geom name="panda_finger_left" type="box" pos="0 0.009 0.025" size="0.011 0.009 0.025"
                            contype="1" conaffinity="0" condim="4" friction="1.5 0.01 0.0001"
                            rgba="0.3 0.3 0.3 1"/>
                    </body>
                    <body name="panda_finger_right" pos="0 0 0.0584">
                      <joint name="panda_finger_right" type="slide" axis="0 -1 0" limited="true"
                             range="0 0.04" damping="10"/>
                      <inertial pos="0 -0.008 0.025" mass="0.015" diaginertia="2.375e-06 2.375e-06 7.5e-07"/>
                      <geom name="panda_finger_right" type="box" pos="0 -0.009 0.025" size="0.011 0.009 0.025"
                            contype="1" conaffinity="0" condim="4" friction="1.5 0.01 0.0001"
                            rgba="0.3 0.3 0.3 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </body>
</mujoco>
