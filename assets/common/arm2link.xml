<!--
  The planar 2-link arm's model-level parts, shared by every arm task: compiler, rendering,
  defaults, light, camera, floor and motors. Its kinematic tree is in arm2link_body.xml.

  A task's model includes both (paths are relative to the task file, in assets/):

    <include file="common/arm2link.xml"/>             at the top level
    <worldbody>
      <include file="common/arm2link_body.xml"/>      inside worldbody (or a frame that mounts it)
    </worldbody>

  and defines the one default class the arm leaves to it, "fingertip" (the fingertip geom's type,
  and where geom and site sit in the fingertip body): a sphere at the link layer for reaching, a
  pin down to a lower layer for pushing. The timestep (<option>) is the task's, too.

  Dynamics follow Gymnasium's Reacher (armature 1, damping 1, gear 200) so figures measured there
  transfer. Every geom defaults to contype = conaffinity = 0: nothing collides unless a task says
  so with an explicit <contact><pair>.

  Rendering is kept cheap for offscreen video: one directional light without shadows, plain
  colours, no textures or reflective materials, and a fixed top-down camera named "top" that
  frames the whole reachable disk (0.62 m up, fovy 45: +-0.26 m visible).
-->
<mujoco>
  <compiler angle="radian" inertiafromgeom="true"/>

  <visual>
    <quality shadowsize="0"/>
    <global offwidth="480" offheight="480"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
  </visual>

  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom contype="0" conaffinity="0" friction="1 0.1 0.1" rgba="0.2 0.45 0.7 1"/>
  </default>

  <worldbody>
    <light name="sun" directional="true" castshadow="false" pos="0 0 1" dir="0 0 -1" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
    <camera name="top" pos="0 0 0.62" xyaxes="1 0 0 0 1 0" fovy="45"/>

    <geom name="ground" type="plane" pos="0 0 -0.01" size="0.25 0.25 0.01" rgba="0.75 0.75 0.72 1"/>
    <!-- the reachable disk, drawn faintly so a viewer sees where the task can happen -->
    <geom name="workspace" type="cylinder" pos="0 0 -0.009" size="0.21 0.0005" rgba="0.9 0.92 0.95 1"/>
  </worldbody>

  <actuator>
    <motor name="shoulder" joint="joint0" ctrllimited="true" ctrlrange="-1 1" gear="200"/>
    <motor name="elbow" joint="joint1" ctrllimited="true" ctrlrange="-1 1" gear="200"/>
  </actuator>
</mujoco>
