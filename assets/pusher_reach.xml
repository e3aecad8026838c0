<!--
  pusher_reach: a planar 2-link arm reaching a target, at the scale of Gymnasium's Reacher.

  Geometry: shoulder at the origin, upper link 0.10 m, forearm 0.11 m to the fingertip, so the
  fingertip reaches the annulus 0.01 m .. 0.21 m. The target is a mocap body, so it is not part of
  qpos: nq = nv = 2 (the two hinges). Dynamics follow Reacher (armature 1, damping 1, gear 200,
  RK4 at 0.01 s) so figures measured on Reacher transfer.

  Rendering is kept cheap for offscreen video: one directional light without shadows, plain
  colours, no textures or reflective materials, and a fixed top-down camera named "top".
-->
<mujoco model="pusher_reach">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81"/>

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
    <!-- the reachable disk, drawn faintly so a viewer sees where targets can appear -->
    <geom name="workspace" type="cylinder" pos="0 0 -0.009" size="0.21 0.0005" rgba="0.9 0.92 0.95 1"/>
    <geom name="shoulder" type="cylinder" fromto="0 0 -0.005 0 0 0.02" size="0.011" rgba="0.25 0.25 0.25 1"/>

    <body name="body0" pos="0 0 0.01">
      <joint name="joint0" type="hinge" axis="0 0 1" limited="false"/>
      <geom name="link0" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
      <body name="body1" pos="0.1 0 0">
        <joint name="joint1" type="hinge" axis="0 0 1" range="-3.0 3.0"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01" rgba="0.3 0.55 0.8 1"/>
        <body name="fingertip" pos="0.11 0 0">
          <geom name="fingertip" type="sphere" size="0.01" rgba="0.1 0.75 0.3 1"/>
          <site name="fingertip" size="0.004" rgba="0 0 0 0"/>
        </body>
      </body>
    </body>

    <body name="target" mocap="true" pos="0.1 -0.1 0.01">
      <geom name="target" type="sphere" size="0.009" rgba="0.9 0.15 0.15 1"/>
      <!-- success disk; its radius is set from the env's success_radius at construction -->
      <geom name="success_zone" type="cylinder" pos="0 0 -0.018" size="0.05 0.0005" rgba="0.95 0.6 0.6 0.5"/>
      <site name="target" size="0.004" rgba="0 0 0 0"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder" joint="joint0" ctrllimited="true" ctrlrange="-1 1" gear="200"/>
    <motor name="elbow" joint="joint1" ctrllimited="true" ctrlrange="-1 1" gear="200"/>
  </actuator>
</mujoco>
