<!--
  pusher_slot: the planar 2-link arm pushes a puck through a slot in a wall onto a goal behind it.

  The arm is common/arm2link*.xml, unchanged, mounted one layer up (the <frame> below) exactly as
  in pusher_push, so its links pass over the puck and the wall; the fingertip is the same pin down
  to the puck's layer. Every geom defaults to contype = conaffinity = 0; the five contacts that
  exist are the explicit pairs at the end: fingertip-puck, and each of fingertip and puck against
  each of the wall's two segments. The links cannot touch anything.

  Heights (m): ground -0.01; puck and wall -0.01 .. 0.01 (centre 0, where the fingertip's sphere
  is); links 0.02 .. 0.04 (1 cm clear of both); camera 0.62.

  Puck: pusher_push's, unchanged, for its reasons (cylinder r 0.02, h 0.02, 0.025 kg, on x/y
  slides with armature 0, damping 0.5 N s/m, frictionloss 0.05 N: released at 0.1 / 0.5 / 1 m/s
  it glides 1.4 / 16 / 38 mm here, under Euler, so a push ends near where the fingertip stops).

  Wall: one straight wall along a ray from the shoulder, in two box segments (mocap bodies the
  env places at each reset) that leave a slot 0.08 m wide (the puck's diameter plus 2 cm a side:
  a puck aimed at the slot's centre from anywhere in its 20-degree start cone clears the slot's
  corners by 1.3 cm).
  Each segment is 0.2 m long (half-length 0.1), so the outer one runs past the reach and the inner
  one through the shoulder and 0.11 - 0.14 m beyond it: the straight way is through the slot.
  Thickness 0.024 m (half 0.012): wider than the shoulder's riser (radius 0.011), which stands
  inside it, so the puck can never reach the riser and needs no pair with it; and no fingertip
  swing tunnels through it (a full-torque swing moves the fingertip at most 3 cm per 5 ms step,
  less than the 4.4 cm its sphere and the wall span together). Wall contacts use the pair
  default friction (1) and push's solref.

  Integrator Euler (Gymnasium Pusher's), not push's RK4: RK4 also detects collisions at its
  intermediate stages, so a contact can move the puck within a step whose contact list is empty;
  with Euler a contact force acts only in a step that lists the contact, so the test of no motion
  before first contact is exact. Step 0.005 s, frame_skip 4 in the env: the 0.02 s control
  period of every arm task. Contact solref 0.01 s (2 * timestep, the stiffest MuJoCo allows) as
  pusher_push: a soft contact lets a body in by about its speed times that time constant.
-->
<mujoco model="pusher_slot">
  <include file="common/arm2link.xml"/>
  <option timestep="0.005" integrator="Euler" gravity="0 0 -9.81"/>

  <default>
    <!-- pin + rounded end in one capsule: the end's centre is 0.03 m below the link layer -->
    <default class="fingertip">
      <geom type="capsule" fromto="0 0 -0.03 0 0 0"/>
      <site pos="0 0 -0.03"/>
    </default>
    <default class="wall">
      <geom type="box" size="0.1 0.012 0.01" rgba="0.45 0.42 0.38 1"/>
    </default>
  </default>

  <worldbody>
    <frame pos="0 0 0.02">
      <include file="common/arm2link_body.xml"/>
    </frame>
    <!-- the raised shoulder's post down to the floor -->
    <geom name="riser" type="cylinder" fromto="0 0 -0.01 0 0 0.015" size="0.011" rgba="0.25 0.25 0.25 1"/>

    <body name="puck" pos="0 0 0">
      <joint name="puck_x" type="slide" axis="1 0 0" limited="false" armature="0" damping="0.5" frictionloss="0.05"/>
      <joint name="puck_y" type="slide" axis="0 1 0" limited="false" armature="0" damping="0.5" frictionloss="0.05"/>
      <geom name="puck" type="cylinder" size="0.02 0.01" mass="0.025" rgba="0.85 0.55 0.15 1"/>
    </body>

    <!-- the wall's segments; each body's x axis runs along the wall -->
    <body name="wall_in" mocap="true" pos="0 -0.2 0">
      <geom name="wall_in" class="wall"/>
    </body>
    <body name="wall_out" mocap="true" pos="0 0.2 0">
      <geom name="wall_out" class="wall"/>
    </body>

    <body name="goal" mocap="true" pos="0.1 0.1 0">
      <geom name="goal" type="cylinder" pos="0 0 -0.0075" size="0.004 0.0005" rgba="0.9 0.15 0.15 1"/>
      <!-- success disc; its radius is set from the env's success_radius at construction -->
      <geom name="success_zone" type="cylinder" pos="0 0 -0.008" size="0.05 0.0005" rgba="0.95 0.6 0.6 0.5"/>
      <site name="goal" size="0.004" rgba="0 0 0 0"/>
    </body>
  </worldbody>

  <contact>
    <pair name="push" geom1="fingertip" geom2="puck" condim="3" solref="0.01 1"/>
    <pair name="puck_wall_in" geom1="puck" geom2="wall_in" condim="3" solref="0.01 1"/>
    <pair name="puck_wall_out" geom1="puck" geom2="wall_out" condim="3" solref="0.01 1"/>
    <pair name="tip_wall_in" geom1="fingertip" geom2="wall_in" condim="3" solref="0.01 1"/>
    <pair name="tip_wall_out" geom1="fingertip" geom2="wall_out" condim="3" solref="0.01 1"/>
  </contact>
</mujoco>
