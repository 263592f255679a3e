<!-- The Panda alone: the arm on a mount at the origin, nothing else (no floor, so no pose
     touches anything). The arm's own tests and the controller tests run on it
     (models/README.md "The Panda arm"). -->
<mujoco model="dia_panda_bare">
  <compiler angle="radian"/>
  <!-- 500 Hz, robosuite's and D4RL's simulation rate. -->
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="panda_mount" pos="0 0 0">
      <include file="panda.xml"/>
    </body>
  </worldbody>
</mujoco>
