"""Generator of the SDFormat models in ``models/`` (run: ``python -m drake_fold.model_gen``).

Each arm's kinematics come from its DH table in :mod:`drake_fold.kinematics` (an
:class:`~drake_fold.kinematics.ArmSpec`), so the model and the pure-numpy kinematics cannot
drift apart (a test regenerates the files and compares).

Link frames: ``<prefix>_link_i`` (i = 1..7) is DH frame ``i-1`` rotated by ``q_i`` about its z
axis, so every joint turns about the z axis of its child link and, at q = 0, link ``i+1`` sits
at ``Tz(d_i)·Rx(alpha_i)`` in link ``i``. The flange is ``Tz(d_7)`` in link 7.

Masses: each datasheet's total (LWR IV+ 16 kg, iiwa 14 R820 29.5 kg), split over the links
roughly by their size (a plausible estimate, not identified values); inertias are those of
solid cylinders of the link shapes. Gripper: the Reflex One's 0.8 kg; F/T: the Gamma's
0.255 kg, Ø75.4 × 33.3 mm.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from drake_fold import kinematics as kin

#: Link masses [kg] (link 0 = base), total 16 kg (KUKA LWR 4+ datasheet).
LWR_MASSES = [1.6, 2.7, 2.7, 2.7, 2.7, 1.7, 1.6, 0.3]
LWR_RADIUS = 0.065  # link radius [m]
#: Link masses [kg] (link 0 = base), total 29.5 kg (KUKA LBR iiwa 14 R820 datasheet).
IIWA14_MASSES = [5.0, 5.0, 5.0, 4.0, 4.0, 2.5, 2.5, 1.5]
IIWA14_RADIUS = 0.075  # link radius [m]


@dataclasses.dataclass(frozen=True)
class ArmLook:
    """How an arm's generated model is shaped (not its kinematics).

    Attributes:
        masses: link masses, base first (8) [kg].
        radius: link radius [m].
        base_height: height of the base pedestal (link 0) [m].
        housing: length of a joint housing towards the next joint [m].
        colors: RGBA of the odd and even links [-].
    """

    masses: tuple[float, ...]
    radius: float
    base_height: float
    housing: float
    colors: tuple[tuple[float, ...], tuple[float, ...]]


_ORANGE, _GREY = (1.0, 0.45, 0.05, 1.0), (0.35, 0.35, 0.38, 1.0)
_WHITE = (0.92, 0.92, 0.9, 1.0)
#: The looks of :data:`drake_fold.kinematics.ARMS`, by arm name.
ARM_LOOKS = {
    "lwr4": ArmLook(tuple(LWR_MASSES), LWR_RADIUS, 0.11, 0.16, (_ORANGE, _GREY)),
    "iiwa14": ArmLook(tuple(IIWA14_MASSES), IIWA14_RADIUS, 0.1575, 0.18, (_WHITE, _ORANGE)),
}

#: Reflex-like gripper geometry [m].
PALM_SIZE = (0.10, 0.11, 0.09)  # x, y, z (z along the approach direction)
PALM_MASS = 0.55
FINGER_PROXIMAL = 0.06
FINGER_DISTAL = 0.045
FINGER_BASE_X = 0.038  # fingers 1/2 at +x, finger 3 at -x
FINGER_BASE_Y = 0.028  # fingers 1/2 at ±y
PROXIMAL_MASS = 0.05
DISTAL_MASS = 0.03
SWIVEL_MASS = 0.01
#: motor → joint coupling of a finger: proximal = K_PROX·f, distal = K_DIST·f [rad/rad].
K_PROX = 0.4
K_DIST = 0.3

FT_RADIUS = 0.0377
FT_HEIGHT = 0.0333
FT_MASS = 0.255


def _fmt(v) -> str:
    return " ".join(f"{x:.12g}" for x in v)


def _cyl_inertia(m: float, r: float, h: float) -> tuple[float, float, float]:
    ixx = m * (3 * r * r + h * h) / 12.0
    return ixx, ixx, 0.5 * m * r * r


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (m * (sy * sy + sz * sz) / 12, m * (sx * sx + sz * sz) / 12, m * (sx * sx + sy * sy) / 12)


def _inertial(m: float, com, diag, rpy=(0, 0, 0)) -> str:
    return (
        f"      <inertial>\n        <pose>{_fmt(com)} {_fmt(rpy)}</pose>\n"
        f"        <mass>{m:.9g}</mass>\n        <inertia><ixx>{diag[0]:.9g}</ixx><iyy>{diag[1]:.9g}"
        f"</iyy><izz>{diag[2]:.9g}</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>\n"
        f"      </inertial>\n"
    )


def _shape(kind: str, name: str, pose, geom: str, color=None) -> str:
    mat = ""
    if color is not None and kind == "visual":
        mat = f"        <material><diffuse>{_fmt(color)}</diffuse></material>\n"
    return (
        f"      <{kind} name=\"{name}\">\n        <pose>{_fmt(pose)}</pose>\n"
        f"        <geometry>{geom}</geometry>\n{mat}      </{kind}>\n"
    )


def _cylinder(r: float, h: float) -> str:
    return f"<cylinder><radius>{r:.9g}</radius><length>{h:.9g}</length></cylinder>"


def _sphere(r: float) -> str:
    return f"<sphere><radius>{r:.9g}</radius></sphere>"


def _box(size) -> str:
    return f"<box><size>{_fmt(size)}</size></box>"


def _rpy_of_z_to(direction: np.ndarray) -> tuple[float, float, float]:
    """Roll-pitch-yaw that turns +z onto a unit direction among ±x, ±y, ±z."""
    d = np.round(direction).astype(int).tolist()
    table = {
        (0, 0, 1): (0, 0, 0), (0, 0, -1): (math.pi, 0, 0),
        (0, 1, 0): (-math.pi / 2, 0, 0), (0, -1, 0): (math.pi / 2, 0, 0),
        (1, 0, 0): (0, math.pi / 2, 0), (-1, 0, 0): (0, -math.pi / 2, 0),
    }
    return table[tuple(d)]


def lwr_sdf() -> str:
    """SDFormat text of the KUKA LWR IV+ (model ``lwr``)."""
    return arm_sdf(kin.LWR4)


def iiwa14_sdf() -> str:
    """SDFormat text of the KUKA LBR iiwa 14 R820 (model ``iiwa``)."""
    return arm_sdf(kin.IIWA14)


def arm_sdf(arm: kin.ArmSpec) -> str:
    """SDFormat text of a 7-joint arm from its DH table and limits (model ``arm.model``;
    shape from :data:`ARM_LOOKS`)."""
    look = ARM_LOOKS[arm.name]
    orange, grey = look.colors
    r = look.radius
    masses = look.masses
    out = [f'<?xml version="1.0"?>\n<sdf version="1.9">\n  <model name="{arm.model}">\n']
    # Base link: a pedestal cylinder from z = 0 to base_height.
    h0 = look.base_height
    out.append(f'    <link name="{arm.link(0)}">\n')
    out.append(_inertial(masses[0], (0, 0, h0 / 2), _cyl_inertia(masses[0], r + 0.01, h0)))
    out.append(_shape("visual", "v_base", (0, 0, h0 / 2, 0, 0, 0), _cylinder(r + 0.01, h0), grey))
    out.append(_shape("collision", "c_base", (0, 0, h0 / 2, 0, 0, 0), _cylinder(r + 0.01, h0)))
    out.append("    </link>\n")
    for i in range(7):
        link = arm.link(i + 1)
        parent = arm.link(i)
        m = masses[i + 1]
        d, alpha = arm.d[i], arm.alpha[i]
        # Pose of this link in its parent at q = 0: parent's Tz(d_{i-1}) Rx(alpha_{i-1}).
        pose = (0, 0, 0, 0, 0, 0) if i == 0 else (0, 0, arm.d[i - 1], arm.alpha[i - 1], 0, 0)
        out.append(f'    <link name="{link}">\n      <pose relative_to="{parent}">{_fmt(pose)}</pose>\n')
        color = orange if i % 2 == 0 else grey
        if d > 0:
            z0 = h0 if i == 0 else (0.0 if i == 6 else look.housing)
            h = d - z0
            com = (0, 0, z0 + h / 2)
            out.append(_inertial(m, com, _cyl_inertia(m, r, h)))
            out.append(_shape("visual", "v", (*com, 0, 0, 0), _cylinder(r if i < 6 else 0.04, h), color))
            if i < 6:
                out.append(_shape("visual", "v_joint", (0, 0, d, 0, 0, 0), _sphere(r), color))
                out.append(_shape("collision", "c", (*com, 0, 0, 0), _cylinder(r, h)))
        else:
            # Joint housing towards the next link's z axis (which is Rx(alpha) z in this frame).
            direction = np.array([0.0, -math.sin(alpha), math.cos(alpha)])
            h = look.housing
            rpy = _rpy_of_z_to(direction)
            com = tuple(direction * h / 2)
            out.append(_inertial(m, com, _cyl_inertia(m, r, h), rpy))
            out.append(_shape("visual", "v", (*com, *rpy), _cylinder(r, h), color))
            out.append(_shape("collision", "c", (*com, *rpy), _cylinder(r, h)))
        out.append("    </link>\n")
        lim = arm.q_max[i]
        out.append(
            f'    <joint name="{arm.joint_names[i]}" type="revolute">\n'
            f"      <parent>{parent}</parent>\n      <child>{link}</child>\n"
            f"      <axis>\n        <xyz>0 0 1</xyz>\n        <limit>\n"
            f"          <lower>{-lim:.12g}</lower>\n          <upper>{lim:.12g}</upper>\n"
            f"          <effort>{arm.effort_max[i]:.9g}</effort>\n"
            f"          <velocity>{arm.v_max[i]:.12g}</velocity>\n        </limit>\n"
            f"        <dynamics><damping>0.5</damping></dynamics>\n      </axis>\n    </joint>\n"
        )
    out.append(
        f'    <frame name="{arm.flange_frame}" attached_to="{arm.link(7)}">\n'
        f"      <pose>0 0 {arm.d[6]:.9g} 0 0 0</pose>\n    </frame>\n"
    )
    out.append("  </model>\n</sdf>\n")
    return "".join(out)


def ati_gamma_sdf() -> str:
    """SDFormat text of the ATI Gamma F/T sensor (model ``ati_gamma``).

    The body's origin is its mounting face on the flange; frame ``ft_sensor`` is its tool face
    (the measurement origin used by :mod:`drake_fold.station`), 33.3 mm further along z.
    """
    h = FT_HEIGHT
    return (
        '<?xml version="1.0"?>\n<sdf version="1.9">\n  <model name="ati_gamma">\n'
        '    <link name="ft_sensor_body">\n'
        + _inertial(FT_MASS, (0, 0, h / 2), _cyl_inertia(FT_MASS, FT_RADIUS, h))
        + _shape("visual", "v", (0, 0, h / 2, 0, 0, 0), _cylinder(FT_RADIUS, h), (0.75, 0.75, 0.78, 1))
        + "    </link>\n"
        f'    <frame name="ft_sensor" attached_to="ft_sensor_body">\n      <pose>0 0 {h:.9g} 0 0 0</pose>\n'
        "    </frame>\n  </model>\n</sdf>\n"
    )


def _finger(idx: int, x: float, y: float, flex_sign: float, swivel: bool) -> str:
    """Links and joints of one finger; flex turns the tip towards the palm centre."""
    blue = (0.15, 0.25, 0.6, 1.0)
    pad = (0.1, 0.1, 0.1, 1.0)
    top = PALM_SIZE[2]
    out = []
    base = "reflex_palm"
    if swivel:
        out.append(
            f'    <link name="reflex_swivel_{idx}">\n      <pose relative_to="reflex_palm">{x} {y} {top} 0 0 0</pose>\n'
            + _inertial(SWIVEL_MASS, (0, 0, 0), (1e-6, 1e-6, 1e-6))
            + "    </link>\n"
            f'    <joint name="reflex_preshape_{idx}" type="revolute">\n      <parent>reflex_palm</parent>\n'
            f"      <child>reflex_swivel_{idx}</child>\n      <axis>\n        <xyz>0 0 {1 if y > 0 else -1}</xyz>\n"
            "        <limit><lower>0</lower><upper>1.75</upper><effort>2</effort><velocity>6</velocity></limit>\n"
            "        <dynamics><damping>0.01</damping></dynamics>\n      </axis>\n    </joint>\n"
        )
        base = f"reflex_swivel_{idx}"
        prox_pose = "0 0 0 0 0 0"
    else:
        prox_pose = f"{x} {y} {top} 0 0 0"
    L1, L2 = FINGER_PROXIMAL, FINGER_DISTAL
    w = 0.022
    out.append(
        f'    <link name="reflex_proximal_{idx}">\n      <pose relative_to="{base}">{prox_pose}</pose>\n'
        + _inertial(PROXIMAL_MASS, (0, 0, L1 / 2), _box_inertia(PROXIMAL_MASS, 0.015, w, L1))
        + _shape("visual", "v", (0, 0, L1 / 2, 0, 0, 0), _box((0.015, w, L1)), blue)
        + _shape("collision", "pad", (-flex_sign * 0.004, 0, L1 / 2, 0, 0, 0), _box((0.012, w, L1 * 0.9)))
        + "    </link>\n"
        f'    <joint name="reflex_proximal_joint_{idx}" type="revolute">\n      <parent>{base}</parent>\n'
        f"      <child>reflex_proximal_{idx}</child>\n      <axis>\n        <xyz>0 {flex_sign:g} 0</xyz>\n"
        f"        <limit><lower>0</lower><upper>{3.75 * K_PROX:.6g}</upper><effort>3</effort>"
        "<velocity>6</velocity></limit>\n        <dynamics><damping>0.01</damping></dynamics>\n"
        "      </axis>\n    </joint>\n"
        f'    <link name="reflex_distal_{idx}">\n      <pose relative_to="reflex_proximal_{idx}">0 0 {L1} 0 0 0</pose>\n'
        + _inertial(DISTAL_MASS, (0, 0, L2 / 2), _box_inertia(DISTAL_MASS, 0.013, w, L2))
        + _shape("visual", "v", (0, 0, L2 / 2, 0, 0, 0), _box((0.013, w, L2)), blue)
        + _shape("visual", "v_pad", (0, 0, L2, 0, 0, 0), _sphere(0.009), pad)
        + _shape("collision", "pad", (0, 0, L2 / 2, 0, 0, 0), _box((0.011, w, L2 * 0.9)))
        + _shape("collision", "tip", (0, 0, L2, 0, 0, 0), _sphere(0.008))
        + "    </link>\n"
        f'    <joint name="reflex_distal_joint_{idx}" type="revolute">\n      <parent>reflex_proximal_{idx}</parent>\n'
        f"      <child>reflex_distal_{idx}</child>\n      <axis>\n        <xyz>0 {flex_sign:g} 0</xyz>\n"
        f"        <limit><lower>0</lower><upper>{3.75 * K_DIST:.6g}</upper><effort>2</effort>"
        "<velocity>6</velocity></limit>\n        <dynamics><damping>0.01</damping></dynamics>\n"
        "      </axis>\n    </joint>\n"
    )
    return "".join(out)


def reflex_sdf() -> str:
    """SDFormat text of the Reflex One-like gripper (model ``reflex``).

    Palm origin = its mounting face (on the F/T tool face), z along the approach direction.
    Fingers 1 and 2 sit at +x and swivel about the palm normal (preshape); finger 3 (fixed,
    the "thumb") sits at -x. ``gripper_grasp_point`` is between the fingertips.
    """
    sx, sy, sz = PALM_SIZE
    grasp_z = kin.P_F_GRASP[2] - kin.P_F_SENSOR[2]
    out = [
        '<?xml version="1.0"?>\n<sdf version="1.9">\n  <model name="reflex">\n',
        '    <link name="reflex_palm">\n',
        _inertial(PALM_MASS, (0, 0, sz / 2), _box_inertia(PALM_MASS, sx, sy, sz)),
        _shape("visual", "v", (0, 0, sz / 2, 0, 0, 0), _box((sx, sy, sz)), (0.2, 0.2, 0.22, 1)),
        _shape("collision", "c", (0, 0, sz / 2, 0, 0, 0), _box((sx, sy, sz))),
        "    </link>\n",
        _finger(1, FINGER_BASE_X, FINGER_BASE_Y, -1.0, True),
        _finger(2, FINGER_BASE_X, -FINGER_BASE_Y, -1.0, True),
        _finger(3, -FINGER_BASE_X, 0.0, 1.0, False),
        f'    <frame name="gripper_grasp_point" attached_to="reflex_palm">\n'
        f"      <pose>0 0 {grasp_z:.9g} 0 0 0</pose>\n    </frame>\n",
        "  </model>\n</sdf>\n",
    ]
    return "".join(out)


def kinect_sdf() -> str:
    """SDFormat text of the Kinect v2 body (model ``kinect``); origin = camera frame origin."""
    return (
        '<?xml version="1.0"?>\n<sdf version="1.9">\n  <model name="kinect">\n'
        '    <link name="kinect_body">\n'
        + _inertial(1.4, (0, 0, 0), _box_inertia(1.4, 0.25, 0.066, 0.067))
        # In the camera frame C: X left, Y up, Z out; the bar is 0.25 m wide along X.
        + _shape("visual", "v", (0, 0, -0.035, 0, 0, 0), _box((0.25, 0.066, 0.067)), (0.05, 0.05, 0.05, 1))
        + "    </link>\n  </model>\n</sdf>\n"
    )


def table_sdf(size_x: float = 1.0, size_y: float = 1.0, thickness: float = 0.04) -> str:
    """SDFormat text of a unit table top (model ``table``); origin = top surface centre."""
    return (
        '<?xml version="1.0"?>\n<sdf version="1.9">\n  <model name="table">\n'
        '    <link name="table_top">\n'
        + _inertial(20.0, (0, 0, -thickness / 2), _box_inertia(20.0, size_x, size_y, thickness))
        + _shape("visual", "v", (0, 0, -thickness / 2, 0, 0, 0), _box((size_x, size_y, thickness)),
                 (0.55, 0.42, 0.3, 1))
        + _shape("collision", "c", (0, 0, -thickness / 2, 0, 0, 0), _box((size_x, size_y, thickness)))
        + "    </link>\n  </model>\n</sdf>\n"
    )


GENERATED = {
    "lwr/lwr.sdf": lwr_sdf,
    "iiwa14/iiwa14.sdf": iiwa14_sdf,
    "ati_gamma/ati_gamma.sdf": ati_gamma_sdf,
    "reflex/reflex.sdf": reflex_sdf,
    "cell/kinect.sdf": kinect_sdf,
    "cell/table.sdf": lambda: table_sdf(0.8, 1.2, 0.04),
}


def write_models(root: Path) -> list[Path]:
    """Write every generated model under ``root`` (the repository's ``models/``)."""
    written = []
    for rel, fn in GENERATED.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(fn())
        written.append(p)
    return written


if __name__ == "__main__":
    here = Path(__file__).resolve().parents[1] / "models"
    for p in write_models(here):
        print("wrote", p)
