<!--
  pusher_dial: the planar 2-link arm turns a hinged bar (a dial) to a target angle by pushing it.

  The arm is common/arm2link*.xml, unchanged, mounted one layer up (the <frame> below) exactly as
  in pusher_push, so its links pass over the bar; the fingertip is the same pin down to the bar's
  layer. The fingertip-bar pair is the only contact in the model: every geom defaults to
  contype = conaffinity = 0 and the pair is declared explicitly.

  Heights (m): ground -0.01; bar -0.008 .. 0.008 (centre 0, where the fingertip's sphere is);
  links 0.02 .. 0.04 (1.2 cm clear of the bar); camera 0.62.

  Dial: a capsule bar, 0.06 m from its pivot to its free end, radius 0.008 (a 16 mm bar: the
  pin's 1 cm sphere cannot slip over or under it), 0.03 kg (a short aluminium bar), on one
  unlimited hinge about z. The pivot's position is set by the env at each reset (body_pos of
  "dial"), so nq = nv = 3 and the target, a mocap body, is not in qpos. The hinge sets armature
  0: the file-wide default of 1 would be 1 kg m^2 of reflected inertia, 25,000 times the bar's
  own (4.0e-5 kg m^2 about the pivot). Damping 0.001 N m s and frictionloss 0.0023 N m are
  pusher_push's puck (0.5 N s/m, 0.05 N) referred to the bar's pushing point, 0.045 m from the
  pivot (times 0.045^2 and 0.045): released with its handle at 0.1 / 0.5 / 1 m/s it coasts
  1.1 / 12 / 30 mm of the handle's arc (the puck glides 2 / 16 / 38 mm), so a turn ends about
  where the fingertip stops.

  Integrator Euler, Gymnasium Pusher's, not push's RK4: RK4 runs collision detection at its
  intermediate stages too, so a contact can push the bar within a step that reports none (the
  expert's bar was turning at 2 rad/s after a step with no contact on 1 of 6 seeds under RK4);
  with Euler a contact force acts only in a step whose contact list holds it, so the test of no
  motion before contact is exact. Step: 0.005 s, frame_skip 4 in the env: the 0.02 s control
  period of every arm task. Contact solref 0.01 s is pusher_push's (the stiffest MuJoCo allows at this step, 2 * timestep), for
  the same reason: the soft contact lets the fingertip in by about its speed times that time
  constant, and a stiffer one is unstable. Friction is the pair's default (1): the bar can only
  turn, so friction at the contact drags it along a fingertip that slides along its side.
-->
<mujoco model="pusher_dial">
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

    <body name="dial" pos="0.1 0 0">
      <joint name="dial" type="hinge" axis="0 0 1" limited="false" armature="0" damping="0.001" frictionloss="0.0023"/>
      <geom name="bar" type="capsule" fromto="0 0 0 0.06 0 0" size="0.008" mass="0.03" rgba="0.85 0.55 0.15 1"/>
      <!-- the pivot pin, drawn only (inside the bar's rounded end, so nothing can reach it) -->
      <geom name="pin" type="cylinder" size="0.004 0.0085" rgba="0.25 0.25 0.25 1" mass="0"/>
      <site name="handle" pos="0.045 0 0" size="0.003" rgba="0 0 0 0"/>
      <site name="bar_end" pos="0.06 0 0" size="0.003" rgba="0 0 0 0"/>
    </body>

    <!-- the target angle, drawn as a thin bar on the floor from the pivot; its pose is set by the
         env at each reset -->
    <body name="target" mocap="true" pos="0.1 0 0">
      <geom name="target" type="box" pos="0.03 0 -0.0085" size="0.03 0.002 0.0005" rgba="0.9 0.15 0.15 1"/>
      <site name="target_end" pos="0.06 0 0" size="0.003" rgba="0 0 0 0"/>
    </body>
  </worldbody>

  <contact>
    <pair name="push" geom1="fingertip" geom2="bar" condim="3" solref="0.01 1"/>
  </contact>
</mujoco>
