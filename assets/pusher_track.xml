<!--
  pusher_track: the planar 2-link arm pushes a puck onto a goal that keeps moving.

  pusher_push's model with two changes: the integrator, and the goal, a mocap body as in push,
  is moved by the env along a circle round the shoulder at every control step (it has no
  contacts and no dynamics, so moving it changes nothing but where success is judged).
  Everything else (the arm, mounted one layer up so its links pass over the puck; the fingertip
  pin down to the puck's layer; the puck, its slides, mass, damping and dry friction; the step;
  the one fingertip-puck contact pair and its solref) is push's, for the reasons
  assets/pusher_push.xml gives:

  - puck: cylinder r 0.02, h 0.02, 0.025 kg, on x/y slides (nq = nv = 4), armature 0 (the
    file-wide 1 would make it weigh like the arm); damping 0.5 N s/m and frictionloss 0.05 N:
    released at 0.1 / 0.5 / 1 m/s it glides 1.4 / 16 / 38 mm (under Euler), so a push ends
    near where the fingertip stops;
  - every geom defaults to contype = conaffinity = 0 and the fingertip-puck pair is the only
    contact, so the forearm can never sweep the puck;
  - step 0.005 s with the env's frame_skip 4 (the 0.02 s control period of every arm task);
    contact solref 0.01 s, the stiffest MuJoCo allows at this step (2 * timestep): a soft
    contact lets a fingertip in by about its speed times that time constant.

  Integrator Euler (Gymnasium Pusher's), not push's RK4: RK4 also detects collisions at its
  intermediate stages, so a contact can move the puck within a step whose contact list is empty;
  with Euler a contact force acts only in a step that lists the contact, so the test of no motion
  before first contact is exact.
-->
<mujoco model="pusher_track">
  <include file="common/arm2link.xml"/>
  <option timestep="0.005" integrator="Euler" gravity="0 0 -9.81"/>

  <default>
    <!-- pin + rounded end in one capsule: the end's centre is 0.03 m below the link layer -->
    <default class="fingertip">
      <geom type="capsule" fromto="0 0 -0.03 0 0 0"/>
      <site pos="0 0 -0.03"/>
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

    <!-- the goal: a mocap body the env moves along its circle round the shoulder every control step -->
    <body name="goal" mocap="true" pos="0.1 0.1 0">
      <geom name="goal" type="cylinder" pos="0 0 -0.0075" size="0.004 0.0005" rgba="0.9 0.15 0.15 1"/>
      <!-- success disc; its radius is set from the env's success_radius at construction -->
      <geom name="success_zone" type="cylinder" pos="0 0 -0.008" size="0.05 0.0005" rgba="0.95 0.6 0.6 0.5"/>
      <site name="goal" size="0.004" rgba="0 0 0 0"/>
    </body>
  </worldbody>

  <contact>
    <pair name="push" geom1="fingertip" geom2="puck" condim="3" solref="0.01 1"/>
  </contact>
</mujoco>
