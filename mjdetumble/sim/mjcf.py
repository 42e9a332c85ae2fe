"""Generate the MJCF plant (assets/robot.xml, target.xml, actuators.xml, scene.xml) from the Model.

Pure text generation: no mujoco import. ``python scripts/make_model.py`` writes the files and a
test checks that the committed files equal a fresh generation.

``qpos0`` is the closed home configuration (the initial state of case ``HOME_CASE``), so that
``mj_resetData`` and the viewer open at rest with both welds closed. Each arm body hangs in a
``<frame>`` at its joint's pivot turned by the home angle about the joint axis, and the hinge's
``ref`` is that same angle: MuJoCo turns a body by ``qpos - ref`` from its written pose, so
``qpos`` stays the paper's joint angle (zero = all frames parallel) and the analytic state maps
to qpos unchanged. The free bodies (base, target) are written at their home poses.
"""

from __future__ import annotations

import numpy as np

from mjdetumble.analytic.initial import InitialState, initial_state
from mjdetumble.model.cases import Case
from mjdetumble.model.params import BODY_NAMES, JOINT_NAMES, Model
from mjdetumble.model.rotations import matrix_to_quat, quat_to_matrix

# Simulation settings measured to keep the welds tight and momentum conserved (docs/model.md)
TIMESTEP = 5e-4  # (seconds); 1e-3 drifts 1.65e-8 in momentum over 60 s (docs/model.md)
WELD_SOLREF = "0.001 1"
WELD_SOLIMP = "0.9999 0.9999 0.001 0.5 2"
SOLVER_TOLERANCE = 1e-10

HOME_CASE = "1"  # the case whose initial state is qpos0 and keyframe ``home``

_ARM_COLOR = {"alpha": "0.35 0.55 0.85 1", "beta": "0.35 0.75 0.55 1"}


CAMERAS = ("overview", "side", "top")  # the cameras of ``scene_xml``, in order: the scripts' --camera choices


def _f(x) -> str:
    """Format numbers for the XML: shortest exact repr for data, no trailing noise."""
    arr = np.atleast_1d(np.asarray(x, dtype=float))
    return " ".join(repr(float(v)) if v != 0 else "0" for v in np.round(arr, 15))


def _k(x) -> str:
    """Keyframe numbers (derived by Newton): 12 significant digits, stable across BLAS builds."""
    return " ".join(f"{float(v):.12g}" for v in np.atleast_1d(x))


def _link_geoms(model: Model, i: int, arm: str, indent: str) -> list[str]:
    a, b = model.a[i], model.b[i]
    r = model.visual.get("link_radius", 0.06)
    out = []
    # capsules joint -> CM -> outer joint (the link's shape), a disc at the inner joint
    for name, p0, p1 in (("in", -a, np.zeros(3)), ("out", np.zeros(3), b)):
        if np.linalg.norm(p1 - p0) > 1e-9:
            out.append(
                f'{indent}<geom name="{BODY_NAMES[i]}_{name}" class="visual" type="capsule" '
                f'size="{_f(r)}" fromto="{_f(p0)} {_f(p1)}" rgba="{_ARM_COLOR[arm]}"/>'
            )
    return out


def robot_xml(model: Model, home: InitialState) -> str:
    """The servicer: base B1 on a free joint and the two 7-DOF arms (bodies B2..B15), at the home pose.

    Args:
        model: the physical model.
        home: the state whose pose is qpos0 (base pose, joint angles = the hinges' ``ref``).
    """
    L = ["<mujoco model=\"mjdetumble robot\">", "  <worldbody>"]
    L.append(f'    <body name="B1" pos="{_k(home.base_pos)}" quat="{_k(home.base_quat)}">')
    L.append('      <freejoint name="base_free"/>')
    L.append(f'      <inertial pos="0 0 0" mass="{_f(model.mass[0])}" diaginertia="{_f(model.inertia[0])}"/>')
    h = model.visual.get("base_half_size", 0.85)
    L.append(f'      <geom name="B1_box" class="visual" type="box" size="{_f([h] * 3)}" rgba="0.85 0.7 0.3 1"/>')
    L.append('      <site name="base_center" size="0.02"/>')
    for arm, joints, mount in (
        ("alpha", range(0, 7), model.mount_alpha),
        ("beta", range(7, 14), model.mount_beta),
    ):
        indent = "      "
        closes = []
        prev_b = mount
        for j in joints:
            i = j + 1
            ref = _k(home.theta[j])
            # the joint's pivot (b_parent in the parent's frame), turned by the home angle about the axis
            L.append(f'{indent}<frame pos="{_f(prev_b)}" axisangle="{_f(model.axes[j])} {ref}">')
            L.append(f'{indent}  <body name="{BODY_NAMES[i]}" pos="{_f(model.a[i])}">')
            indent += "    "
            L.append(
                f'{indent}<joint name="{JOINT_NAMES[j]}" class="arm_joint" pos="{_f(-model.a[i])}" '
                f'axis="{_f(model.axes[j])}" ref="{ref}"/>'
            )
            L.append(
                f'{indent}<inertial pos="0 0 0" mass="{_f(model.mass[i])}" '
                f'diaginertia="{_f(model.inertia[i])}"/>'
            )
            L.append(
                f'{indent}<geom name="{JOINT_NAMES[j]}_housing" class="visual" type="cylinder" '
                f'size="0.08 0.07" pos="{_f(-model.a[i])}" zaxis="{_f(model.axes[j])}" rgba="0.2 0.2 0.25 1"/>'
            )
            L.extend(_link_geoms(model, i, arm, indent))
            closes.append(f"{indent[:-2]}</body>\n{indent[:-4]}</frame>")
            prev_b = model.b[i]
        L.append(f'{indent}<site name="{arm}_ee" pos="{_f(model.b[joints[-1] + 1])}" size="0.03"/>')
        L.extend(reversed(closes))
    L.append("    </body>")
    L.append("  </worldbody>")
    L.append("</mujoco>")
    return "\n".join(L) + "\n"


def target_xml(model: Model, pos: np.ndarray, quat: np.ndarray) -> str:
    """The captured target B16 on a free joint, placed at (pos, quat) in qpos0."""
    h = model.visual.get("target_half_size", 0.79)
    L = ['<mujoco model="mjdetumble target">', "  <worldbody>"]
    L.append(f'    <body name="B16" pos="{_k(pos)}" quat="{_k(quat)}">')
    L.append('      <freejoint name="target_free"/>')
    L.append(f'      <inertial pos="0 0 0" mass="{_f(model.mass[15])}" diaginertia="{_f(model.inertia[15])}"/>')
    L.append(f'      <geom name="B16_box" class="visual" type="box" size="{_f([h] * 3)}" rgba="0.75 0.3 0.3 1"/>')
    L.append(f'      <site name="grasp_alpha" pos="{_f(model.grasp_alpha)}" size="0.03"/>')
    L.append(f'      <site name="grasp_beta" pos="{_f(model.grasp_beta)}" size="0.03"/>')
    L.append("    </body>")
    L.append("  </worldbody>")
    L.append("</mujoco>")
    return "\n".join(L) + "\n"


def actuators_xml(torque_limit: np.ndarray | None = None) -> str:
    """Motor actuators (torque, N m) on all 14 joints; any subset can be driven.

    Args:
        torque_limit: (14,) joint-torque limits H2..H15, N m, written as each motor's ``forcerange``
            (MuJoCo clamps the actuator force there: the plant saturates physically); None: unlimited.
    """
    L = ['<mujoco model="mjdetumble actuators">', "  <actuator>"]
    if torque_limit is not None:
        L.append("    <!-- forcerange: the home case's [limits] joint-torque limit (mjdetumble/model/cases.py) -->")
    for j, name in enumerate(JOINT_NAMES):
        force = "" if torque_limit is None else f' forcelimited="true" forcerange="{_f([-torque_limit[j], torque_limit[j]])}"'
        L.append(f'    <motor name="motor_{name}" joint="{name}" gear="1"{force}/>')
    L.append("  </actuator>")
    L.append("</mujoco>")
    return "\n".join(L) + "\n"


def weld_relpose(model: Model) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Pose of the target B16 in each end link's frame (pos, quat), from the grasp frames."""
    out = {}
    for key, end, g, q in (
        ("alpha", 7, model.grasp_alpha, model.grasp_alpha_quat),
        ("beta", 14, model.grasp_beta, model.grasp_beta_quat),
    ):
        Q = quat_to_matrix(q)  # end link in target frame
        out[key] = (model.b[end] - Q.T @ g, matrix_to_quat(Q.T))
    return out


def scene_xml(model: Model, st: InitialState) -> str:
    """The scene: options, defaults, includes, welds, cameras, lights and the ``home`` keyframe.

    Args:
        model: the physical model.
        st: the closure-consistent initial state that becomes keyframe ``home`` (its qpos equals qpos0,
            its qvel is the state's velocities).
    """
    qpos = np.concatenate([st.base_pos, st.base_quat, st.theta, st.target_pos, matrix_to_quat(st.target_R)])
    qvel = np.concatenate(
        [st.base_vel, st.base_omega, st.theta_dot, st.target_vel, st.target_R.T @ st.target_omega]
    )
    rel = weld_relpose(model)
    L = [
        '<mujoco model="mjdetumble scene">',
        "  <!-- generated by scripts/make_model.py from mjdetumble/model/data/model.toml: do not edit -->",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{TIMESTEP}" gravity="0 0 0" integrator="RK4" solver="Newton" '
        f'tolerance="{SOLVER_TOLERANCE}" iterations="100" jacobian="dense">',
        '    <flag contact="disable"/>',
        "  </option>",
        '  <visual><global offwidth="1280" offheight="720"/><quality shadowsize="2048"/></visual>',
        "  <default>",
        '    <default class="visual"><geom contype="0" conaffinity="0" group="2"/></default>',
        '    <default class="arm_joint"><joint type="hinge" damping="0" armature="0"/></default>',
        "  </default>",
        "  <asset>",
        '    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.05 0.05 0.12" rgb2="0 0 0" width="256" height="256"/>',
        "  </asset>",
        '  <include file="robot.xml"/>',
        '  <include file="target.xml"/>',
        "  <worldbody>",
        '    <light name="sun" directional="true" pos="0 0 10" dir="-0.3 -0.3 -1" diffuse="0.8 0.8 0.8"/>',
        '    <light name="fill" directional="true" pos="0 0 -10" dir="0.3 0.3 1" diffuse="0.3 0.3 0.3"/>',
        '    <camera name="overview" mode="trackcom" pos="5.5 -7.5 4.5" xyaxes="0.81 0.59 0 -0.3 0.41 0.86"/>',
        '    <camera name="side" mode="trackcom" pos="0 -10 0" xyaxes="1 0 0 0 0 1"/>',
        '    <camera name="top" mode="trackcom" pos="0 0 10" xyaxes="1 0 0 0 1 0"/>',
        "  </worldbody>",
        "  <equality>",
    ]
    for key, end in (("alpha", "B8"), ("beta", "B15")):
        p, q = rel[key]
        L.append(
            f'    <weld name="grasp_{key}" body1="{end}" body2="B16" relpose="{_f(p)} {_f(q)}" '
            f'solref="{WELD_SOLREF}" solimp="{WELD_SOLIMP}"/>'
        )
    L += [
        "  </equality>",
        '  <include file="actuators.xml"/>',
        "  <keyframe>",
        f'    <key name="home" qpos="{_k(qpos)}" qvel="{_k(qvel)}"/>',
        "  </keyframe>",
        "</mujoco>",
    ]
    return "\n".join(L) + "\n"


def generate(model: Model, home: Case) -> dict[str, str]:
    """All asset files as {file name: text}; qpos0 (and keyframe ``home``) is ``home``'s initial pose, its limits the motors'."""
    st = initial_state(model, home)
    return {
        "robot.xml": robot_xml(model, st),
        "target.xml": target_xml(model, st.target_pos, matrix_to_quat(st.target_R)),
        "actuators.xml": actuators_xml(np.asarray(home.joint_torque_limit, float)),
        "scene.xml": scene_xml(model, st),
    }
