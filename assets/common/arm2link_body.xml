<!--
  The planar 2-link arm's kinematic tree: shoulder at the origin, upper link 0.10 m, forearm
  0.11 m to the fingertip (hilserl/tasks/arm2link.py holds these numbers; tests check them), so
  the fingertip reaches the annulus 0.01 .. 0.21 m. Included inside a task's <worldbody>, or
  inside a <frame> that mounts the arm higher; see arm2link.xml for the "fingertip" class a task
  must define.
-->
<mujoco>
  <geom name="shoulder" type="cylinder" fromto="0 0 -0.005 0 0 0.02" size="0.011" rgba="0.25 0.25 0.25 1"/>

  <body name="body0" pos="0 0 0.01">
    <joint name="joint0" type="hinge" axis="0 0 1" limited="false"/>
    <geom name="link0" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
    <body name="body1" pos="0.1 0 0">
      <joint name="joint1" type="hinge" axis="0 0 1" range="-3.0 3.0"/>
      <geom name="link1" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01" rgba="0.3 0.55 0.8 1"/>
      <body name="fingertip" pos="0.11 0 0">
        <geom name="fingertip" class="fingertip" size="0.01" rgba="0.1 0.75 0.3 1"/>
        <site name="fingertip" class="fingertip" size="0.004" rgba="0 0 0 0"/>
      </body>
    </body>
  </body>
</mujoco>
