<!--
  pusher_reach: the planar 2-link arm reaching a target, at the scale of Gymnasium's Reacher.

  The arm (geometry, dynamics, motors, camera, light) is written once in common/arm2link.xml and
  common/arm2link_body.xml; this file adds what is the task's: the integrator step, the fingertip
  as a plain sphere at the link layer, and the target. The target is a mocap body, so it is not
  part of qpos: nq = nv = 2 (the two hinges). RK4 at 0.01 s as Reacher.

  tests/test_arm_include.py checks that this compiles to the same model as the file had before
  the arm moved into common/.
-->
<mujoco model="pusher_reach">
  <include file="common/arm2link.xml"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81"/>

  <default>
    <default class="fingertip">
      <geom type="sphere"/>
    </default>
  </default>

  <worldbody>
    <include file="common/arm2link_body.xml"/>

    <body name="target" mocap="true" pos="0.1 -0.1 0.01">
      <geom name="target" type="sphere" size="0.009" rgba="0.9 0.15 0.15 1"/>
      <!-- success disk; its radius is set from the env's success_radius at construction -->
      <geom name="success_zone" type="cylinder" pos="0 0 -0.018" size="0.05 0.0005" rgba="0.95 0.6 0.6 0.5"/>
      <site name="target" size="0.004" rgba="0 0 0 0"/>
    </body>
  </worldbody>
</mujoco>
