"""The arm is written once (``assets/common/arm2link*.xml``) and included by every arm task.

``pusher_reach.xml`` must compile to exactly the model it was before the arm moved into
``common/``: the file as it stood then is embedded below as a fixture, and both are compared
array by array and as MuJoCo's binary model (MJB) bytes. ``pusher_push.xml`` must carry the
same arm: dynamics, motors, link lengths.
"""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from hilserl.tasks.arm2link import ELBOW_LIMIT, LINK1, LINK2, asset_path

# assets/pusher_reach.xml at commit 200842c, before the include: a fixture, never edited
REACH_BEFORE_INCLUDE = """\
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
"""  # noqa: E501  (the file verbatim)

ARRAYS = [
    "body_mass",
    "body_inertia",
    "body_pos",
    "body_quat",
    "body_ipos",
    "body_iquat",
    "body_parentid",
    "body_mocapid",
    "jnt_type",
    "jnt_axis",
    "jnt_pos",
    "jnt_range",
    "jnt_limited",
    "jnt_qposadr",
    "dof_armature",
    "dof_damping",
    "dof_frictionloss",
    "actuator_gear",
    "actuator_ctrlrange",
    "actuator_ctrllimited",
    "actuator_trnid",
    "geom_type",
    "geom_size",
    "geom_pos",
    "geom_quat",
    "geom_contype",
    "geom_conaffinity",
    "geom_friction",
    "geom_rgba",
    "site_pos",
    "site_size",
    "cam_pos",
    "cam_quat",
    "cam_fovy",
    "light_pos",
    "light_dir",
]
OPTIONS = ["timestep", "integrator", "gravity", "o_solref", "o_solimp"]


def _mjb(model: mujoco.MjModel) -> np.ndarray:
    buf = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf


@pytest.fixture(scope="module")
def before():
    return mujoco.MjModel.from_xml_string(REACH_BEFORE_INCLUDE)


@pytest.fixture(scope="module")
def reach():
    return mujoco.MjModel.from_xml_path(str(asset_path("pusher_reach.xml")))


@pytest.fixture(scope="module")
def push():
    return mujoco.MjModel.from_xml_path(str(asset_path("pusher_push.xml")))


def _id(model, kind: str, name: str) -> int:
    i = mujoco.mj_name2id(model, getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}"), name)
    assert i >= 0, f"{kind} {name!r} missing"
    return i


@pytest.mark.parametrize("name", ARRAYS)
def test_reach_compiles_to_the_same_arrays(before, reach, name):
    np.testing.assert_array_equal(getattr(reach, name), getattr(before, name), err_msg=name)


@pytest.mark.parametrize("name", OPTIONS)
def test_reach_has_the_same_options(before, reach, name):
    np.testing.assert_array_equal(getattr(reach.opt, name), getattr(before.opt, name))


def test_reach_compiles_to_the_same_binary_model(before, reach):
    # every array, every name, every option and visual setting, byte for byte
    assert reach.names == before.names
    np.testing.assert_array_equal(_mjb(reach), _mjb(before))


def test_the_arm_is_written_once():
    arm = re.compile(r'name="(joint0|joint1|link0|link1|shoulder|elbow)"')
    for task in ("pusher_reach.xml", "pusher_push.xml"):
        text = asset_path(task).read_text()
        assert "common/arm2link.xml" in text and "common/arm2link_body.xml" in text
        assert not arm.search(text), f"{task} defines part of the arm itself"


def test_push_carries_the_same_arm(reach, push):
    for model in (reach, push):
        dofs = [model.jnt_dofadr[_id(model, "joint", j)] for j in ("joint0", "joint1")]
        np.testing.assert_array_equal(model.dof_armature[dofs], [1.0, 1.0])
        np.testing.assert_array_equal(model.dof_damping[dofs], [1.0, 1.0])
        np.testing.assert_array_equal(model.actuator_gear[:, 0], [200.0, 200.0])
        np.testing.assert_array_equal(model.actuator_ctrlrange, [[-1, 1], [-1, 1]])
        # link lengths and the elbow's range are the constants the experts' IK uses
        assert model.body_pos[_id(model, "body", "body1"), 0] == pytest.approx(LINK1)
        assert model.body_pos[_id(model, "body", "fingertip"), 0] == pytest.approx(LINK2)
        elbow = _id(model, "joint", "joint1")
        np.testing.assert_array_equal(model.jnt_range[elbow], [-ELBOW_LIMIT, ELBOW_LIMIT])
        for link in ("link0", "link1"):
            size = model.geom_size[_id(model, "geom", link)]
            np.testing.assert_array_equal(size, reach.geom_size[_id(reach, "geom", link)])
    # the same link bodies, inertias included: the push arm is only mounted higher
    for body in ("body0", "body1"):
        b, r = _id(push, "body", body), _id(reach, "body", body)
        assert push.body_mass[b] == reach.body_mass[r]
        np.testing.assert_array_equal(push.body_inertia[b], reach.body_inertia[r])


def test_reach_and_push_share_the_camera(reach, push):
    for name in ("cam_pos", "cam_quat", "cam_fovy"):
        np.testing.assert_array_equal(getattr(push, name), getattr(reach, name))
