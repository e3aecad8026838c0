<!--
  pusher_push: the planar 2-link arm pushes a puck onto a goal disc.

  The arm is common/arm2link*.xml, unchanged, mounted one layer higher (the <frame> below) so its
  links pass over the puck; the fingertip is a pin down to the puck's layer, rounded at its end
  (the "fingertip" class). The fingertip-puck pair is the only contact in the model: every geom
  defaults to contype = conaffinity = 0 and the pair is declared explicitly, so the forearm can
  never sweep the puck.

  Heights (m): ground -0.01; puck -0.01 .. 0.01 (centre 0, where the fingertip's sphere is);
  links 0.02 .. 0.04 (1 cm clear of the puck); camera 0.62.

  Puck: cylinder r 0.02, h 0.02, 0.025 kg, on x/y slides, so nq = nv = 4 (two hinges, two slides)
  and the goal, a mocap body, is not in qpos. Its joints set armature 0: the file-wide default of
  1 would make it weigh like the arm (1 kg of reflected inertia against the arm's 1 kg m^2).
  Damping 0.5 N s/m plus 0.05 N of frictionloss as dry friction: released at 0.1 / 0.5 / 1 m/s it
  glides about 0.2 / 1.6 / 3.8 cm, so a push ends near where the fingertip stops.

  Step: 0.005 s, and the env's frame_skip 4 keeps the 0.02 s control period of pusher_reach.
  Contact solref 0.01 s (the stiffest MuJoCo allows at this step, 2 * timestep): a soft contact
  lets a fingertip in by about its speed times that time constant, so at reach's 0.01 s step the
  prototype's expert sank 3.2 mm into the puck and 1.4 mm at this one. Tip-puck
  friction is the pair's default (1); the puck cannot spin (slides only), so friction just drags
  it along with a fingertip that slides across its face.
-->
<mujoco model="pusher_push">
  <include file="common/arm2link.xml"/>
  <option timestep="0.005" integrator="RK4" gravity="0 0 -9.81"/>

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
