"""Pure-numpy kinematics of the cell's 7-joint arms from their standard DH tables.

An :class:`ArmSpec` is one arm: its DH table, joint limits and the names of its model's
frames and joints. :data:`LWR4` (the KUKA LWR IV+, the default cell's arm) and :data:`IIWA14`
(the KUKA LBR iiwa 14 R820) have the same joint layout (alternating z/y axes, spherical shoulder
and wrist) and differ in their link lengths and limits. Each spec is the reference its model in
``models/`` is generated from and tested against, and a fast forward-kinematics/Jacobian for the
numeric cores that must not depend on a MultibodyPlant.

DH convention (standard, Craig's "distal"): ``T_{i-1,i} = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.
The base frame is ``<prefix>_link_0`` (= world ``W`` in the shipped cells), the last frame is
the flange ``<prefix>_flange``. The module-level tables (``DH_D``, ``Q_MAX``, …) are
:data:`LWR4`'s, for the LWR-only drivers and emulators.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_fold.numerics import compiled as _compiled

NUM_JOINTS = 7

#: DH twists alpha_i [rad] of both arms (KUKA's joint sign convention).
_KUKA_ALPHA = (math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2,
               0.0)


@dataclasses.dataclass(frozen=True, eq=False)
class ArmSpec:
    """One 7-joint arm: its kinematics, limits and model names.

    Attributes:
        name: the key of :data:`ARMS` (the Scenario's ``arm:``).
        model: the arm's model instance name in the directives (e.g. ``"lwr"``).
        prefix: its links, joints and flange are ``<prefix>_link_i``, ``<prefix>_joint_i``
            (i = 1..7) and ``<prefix>_flange``; the base is ``<prefix>_link_0``.
        title: what the arm is, for messages and reports.
        dh_d: DH link offsets d_i [m] (7).
        dh_alpha: DH twists alpha_i [rad] (7), each a multiple of π/2.
        q_max_deg: joint position limits ±q_max [deg] (7).
        v_max_deg: joint velocity limits [deg/s] (7).
        effort_max: joint torque limits [N·m] (7).
        source: where the numbers come from.
    """

    name: str
    model: str
    prefix: str
    title: str
    dh_d: tuple[float, ...]
    dh_alpha: tuple[float, ...]
    q_max_deg: tuple[float, ...]
    v_max_deg: tuple[float, ...]
    effort_max: tuple[float, ...]
    source: str

    def __post_init__(self) -> None:
        for key in ("dh_d", "dh_alpha", "q_max_deg", "v_max_deg", "effort_max"):
            if len(getattr(self, key)) != NUM_JOINTS:
                raise ValueError(f"ArmSpec {self.name}: {key} needs {NUM_JOINTS} values")
        for a in self.dh_alpha:
            if abs(math.cos(a) - round(math.cos(a))) > 1e-12:
                raise ValueError(f"ArmSpec {self.name}: dh_alpha must be multiples of pi/2")
        put = object.__setattr__
        put(self, "d", np.array(self.dh_d, dtype=float))
        put(self, "alpha", np.array(self.dh_alpha, dtype=float))
        # exact cosines and sines of the π/2 multiples (what the compiled chain uses)
        put(self, "cos_alpha", np.array([float(round(math.cos(a))) for a in self.dh_alpha]))
        put(self, "sin_alpha", np.array([float(round(math.sin(a))) for a in self.dh_alpha]))
        # the compiled chain's argument (3×7): d, cos(alpha), sin(alpha)
        put(self, "dh_rows", np.ascontiguousarray(np.vstack([self.d, self.cos_alpha,
                                                             self.sin_alpha])))
        put(self, "q_max", np.deg2rad(self.q_max_deg))
        put(self, "q_min", -np.deg2rad(self.q_max_deg))
        put(self, "v_max", np.deg2rad(self.v_max_deg))
        for a in ("d", "alpha", "cos_alpha", "sin_alpha", "q_max", "q_min", "v_max"):
            getattr(self, a).flags.writeable = False

    @property
    def joint_names(self) -> list[str]:
        """The model's arm joints, base to flange."""
        return [f"{self.prefix}_joint_{i}" for i in range(1, NUM_JOINTS + 1)]

    @property
    def base_frame(self) -> str:
        """The model's base link (DH frame 0)."""
        return f"{self.prefix}_link_0"

    @property
    def flange_frame(self) -> str:
        """The model's flange frame (DH frame 7)."""
        return f"{self.prefix}_flange"

    def link(self, i: int) -> str:
        """The model's link ``i`` (0 = base … 7)."""
        return f"{self.prefix}_link_{i}"

    def __repr__(self) -> str:
        return f"ArmSpec({self.name!r})"

    def __reduce__(self):
        return (arm_spec, (self.name,))


#: The KUKA LWR IV+ (the default cell).
LWR4 = ArmSpec(
    name="lwr4", model="lwr", prefix="lwr", title="KUKA LWR IV+",
    dh_d=(0.3105, 0.0, 0.4, 0.0, 0.39, 0.0, 0.078), dh_alpha=_KUKA_ALPHA,
    q_max_deg=(170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0),
    v_max_deg=(110.0, 110.0, 128.0, 128.0, 204.0, 184.0, 184.0),
    effort_max=(176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0),
    source="KUKA LWR 4+ specification (link lengths, axis data)",
)

#: The KUKA LBR iiwa 14 R820.
IIWA14 = ArmSpec(
    name="iiwa14", model="iiwa", prefix="iiwa", title="KUKA LBR iiwa 14 R820",
    dh_d=(0.36, 0.0, 0.42, 0.0, 0.40, 0.0, 0.126), dh_alpha=_KUKA_ALPHA,
    q_max_deg=(170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0),
    v_max_deg=(85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0),
    effort_max=(320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0),
    source="KUKA LBR iiwa 7 R800 / 14 R820 specification (dimensions, axis data)",
)

#: The arms a Scenario's ``arm:`` may name.
ARMS: dict[str, ArmSpec] = {a.name: a for a in (LWR4, IIWA14)}


def arm_spec(name: str) -> ArmSpec:
    """The :class:`ArmSpec` called ``name`` (a key of :data:`ARMS`).

    Raises:
        ValueError: no such arm (the message lists the known ones).
    """
    try:
        return ARMS[name]
    except KeyError:
        raise ValueError(f"unknown arm {name!r}; known: {sorted(ARMS)}") from None


#: LWR4's DH link offsets d_i [m].
DH_D = LWR4.d
#: LWR4's DH twists alpha_i [rad].
DH_ALPHA = LWR4.alpha
#: DH link lengths a_i [m] (all zero for both arms).
DH_A = np.zeros(7)
#: LWR4's joint position limits [rad].
Q_MAX = LWR4.q_max
Q_MIN = LWR4.q_min
#: LWR4's joint velocity limits [rad/s].
V_MAX = LWR4.v_max
#: LWR4's joint torque limits [N·m].
EFFORT_MAX = np.array(LWR4.effort_max)


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Homogeneous transform (4×4) of one standard-DH link [m, rad]."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def link_frames(q: np.ndarray, arm: ArmSpec = LWR4) -> list[np.ndarray]:
    """Poses X_0i (4×4) of the DH frames 0..7 in the base frame, for joints q [rad]."""
    q = np.asarray(q, dtype=float).reshape(NUM_JOINTS)
    frames = [np.eye(4)]
    for i in range(NUM_JOINTS):
        frames.append(frames[-1] @ dh_transform(q[i], arm.d[i], 0.0, arm.alpha[i]))
    return frames


def forward_kinematics(q: np.ndarray, arm: ArmSpec = LWR4) -> np.ndarray:
    """Flange pose X_0F (4×4) in the base frame for joints q [rad]; translation in metres."""
    return link_frames(q, arm)[-1]


def memoized(memo: dict, size: int, q, compute):
    """``compute(q)`` for joints ``q`` (or any short tuple of numbers), from ``memo`` (keyed by
    the bytes of ``q`` as a float array) when there; the memo keeps the last ``size`` results
    (the oldest is dropped first)."""
    key = np.asarray(q, dtype=float).tobytes()
    hit = memo.get(key)
    if hit is None:
        hit = compute(q)
        if len(memo) >= size:
            del memo[next(iter(memo))]
        memo[key] = hit
    return hit


def flange_pose(q, arm: ArmSpec = LWR4) -> tuple[np.ndarray, np.ndarray]:
    """Flange rotation R_0F (3×3) and origin p_0F (3) [m] for joints q [rad] (the compiled
    chain; equal to :func:`forward_kinematics`); new arrays."""
    R, p, _ = chain_arrays(q, arm)
    return R, p


def geometric_jacobian(q: np.ndarray, arm: ArmSpec = LWR4) -> np.ndarray:
    """Spatial Jacobian (6×7) of the flange origin, rows [ω; v], expressed in the base frame.

    ``[ω_0F; v_0F] = J(q) q̇`` with ω in rad/s and v in m/s.
    """
    frames = link_frames(q, arm)
    p_end = frames[-1][:3, 3]
    J = np.zeros((6, NUM_JOINTS))
    for i in range(NUM_JOINTS):
        z = frames[i][:3, 2]
        p = frames[i][:3, 3]
        J[:3, i] = z
        J[3:, i] = np.cross(z, p_end - p)
    return J

#: Frame ``ft_sensor`` (measurement origin of the ATI Gamma) in the flange frame [m]: the
#: sensor is 33.3 mm tall and mounted coaxially, same orientation as the flange.
P_F_SENSOR = np.array([0.0, 0.0, 0.0333])
#: Frame ``gripper_grasp_point`` (the pinch point, 1 cm inside the tip of the fixed finger 3,
#: which slides under the cloth corner) in the flange frame [m]; same orientation as the
#: flange (z out of the palm).
P_F_GRASP = np.array([0.0, 0.0, 0.2263])


def grasp_point_pose(q: np.ndarray, arm: ArmSpec = LWR4) -> np.ndarray:
    """Pose X_0G (4×4) of the gripper grasp point in the base frame for joints q [rad]."""
    X = forward_kinematics(q, arm).copy()
    X[:3, 3] = X[:3, 3] + X[:3, :3] @ P_F_GRASP
    return X


def grasp_point_jacobian(q: np.ndarray, arm: ArmSpec = LWR4) -> np.ndarray:
    """Spatial Jacobian (6×7, rows [ω; v], base frame) of the gripper grasp point."""
    J = geometric_jacobian(q, arm)
    R = forward_kinematics(q, arm)[:3, :3]
    r = R @ P_F_GRASP
    J_out = J.copy()
    J_out[3:, :] = J[3:, :] + np.cross(J[:3, :].T, r).T
    return J_out

#: :data:`P_F_GRASP` as the compiled kernels take it.
GRASP_OFFSET = np.ascontiguousarray(P_F_GRASP, dtype=float)


def chain_arrays(q: np.ndarray, arm: ArmSpec = LWR4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compiled DH chain of ``arm`` (:func:`drake_fold.numerics.compiled.chain_arrays`).

    Returns:
        ``(R (3×3) flange rotation, p (3) flange origin [m], axes (7×6))``; row i of ``axes``
        is DH frame i's base-frame z axis and origin [m] (what the Jacobian's column i needs).
    """
    return _compiled.chain_arrays(q, arm.dh_rows)


def grasp_kinematics_arrays(q: np.ndarray, arm: ArmSpec = LWR4
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grasp-point rotation R_WG (3×3), origin p_WG (3) [m] and Jacobian J (6×7, rows
    [ω; v] in W) for joints ``q`` (7) [rad] of ``arm`` (compiled); new arrays each call."""
    return _compiled.grasp_kinematics_arrays(q, arm.dh_rows, GRASP_OFFSET)
