"""The robot's models as Drake model directives: the arm welded to the world, the F/T sensor
to its flange, the gripper to the sensor (``Scenario.directives``).

:func:`default_directives` is the cell as shipped. :func:`apply_directives` adds them to a
plant in order: an ``add_model`` of a ``package://drake_fold_models/...`` file is parsed from
the file's text (:func:`add_model`: Drake's SDFormat reader builds its schema again for every
*file*, ≈ 35 ms each, not for a string), other files by URL; an ``add_weld`` is ``plant.WeldFrames`` (Drake's own joint name
``<parent>_welds_to_<child>``), an ``add_frame`` a ``FixedOffsetFrame``. Other directive kinds
are refused at load (``ProcessModelDirectives`` aborts the process on some single directives,
so it is not used one by one). The table and the Kinect stay in ``cell:`` (their poses are
cell geometry the controller reads).

This is model assembly below the station: the Scenario checks its directives with it at load
(:func:`check_directives`), and the station builds its plant with it.
"""

from __future__ import annotations

import functools

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import (
    ModelDirective,
    ModelDirectives,
    Parser,
)
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drake_fold.config.errors import ConfigError
from drake_fold.kinematics import LWR4, ArmSpec, forward_kinematics
from drake_fold.paths import MODELS_PACKAGE, models_dir


def make_parser(plant: MultibodyPlant) -> Parser:
    """A Parser that resolves ``package://drake_fold_models`` offline."""
    parser = Parser(plant)
    pm = parser.package_map()
    if not pm.Contains(MODELS_PACKAGE):
        pm.Add(MODELS_PACKAGE, str(models_dir()))
    return parser


@functools.cache
def _model_text(relative_path: str) -> str:
    return (models_dir() / relative_path).read_text()


def add_model(parser: Parser, relative_path: str) -> ModelInstanceIndex:
    """Parse one model of ``models/`` (e.g. ``"lwr/lwr.sdf"``) into the parser's plant.

    The file is read once per process and parsed from its text: Drake's SDFormat reader builds
    its whole schema again for every file it loads (≈ 35 ms each on the benchmark machine), but
    not for a string (0.2–2 ms for these models). The models use no relative URIs, so nothing
    resolves differently; a parse error names the model's path.
    """
    try:
        return parser.AddModelsFromString(_model_text(relative_path), "sdf")[0]
    except RuntimeError as e:
        raise RuntimeError(f"models/{relative_path}: {e}") from e

#: The shipped robot: LWR, ATI Gamma and Reflex One, as model directives.
DEFAULT_DIRECTIVES_YAML = f"""
directives:
- add_model: {{name: lwr, file: "package://{MODELS_PACKAGE}/lwr/lwr.sdf"}}
- add_weld: {{parent: world, child: "lwr::lwr_link_0"}}
- add_model: {{name: ati_gamma, file: "package://{MODELS_PACKAGE}/ati_gamma/ati_gamma.sdf"}}
- add_weld: {{parent: "lwr::lwr_flange", child: "ati_gamma::ft_sensor_body"}}
- add_model: {{name: reflex, file: "package://{MODELS_PACKAGE}/reflex/reflex.sdf"}}
- add_weld: {{parent: "ati_gamma::ft_sensor", child: "reflex::reflex_palm"}}
"""

#: Model instance names the station and the controller look up (besides the arm's,
#: :attr:`drake_fold.kinematics.ArmSpec.model`).
FT_MODEL_NAME = "ati_gamma"
GRIPPER_MODEL_NAME = "reflex"
#: Largest flange position error [m] and rotation error [-] (matrix entries) between the arm's
#: model and its DH table at the check's sample joints.
KINEMATICS_TOLERANCE = 1e-9


def _check_arm_kinematics(plant: MultibodyPlant, ctx, flange, joints, arm: ArmSpec) -> None:
    """ConfigError unless the model's flange, relative to its base, is where ``arm``'s DH
    table puts it at a few fixed joint vectors (seeded)."""
    base = plant.GetFrameByName(arm.base_frame, flange.model_instance())
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = rng.uniform(-1.0, 1.0, 7) * arm.q_max * 0.9
        for joint, qi in zip(joints, q, strict=True):
            joint.set_angle(ctx, float(qi))
        X = flange.CalcPose(ctx, base).GetAsMatrix4()
        X_dh = forward_kinematics(q, arm)
        err = float(np.max(np.abs(X - X_dh)))
        if not err <= KINEMATICS_TOLERANCE:
            raise ConfigError(f"directives: model {arm.model!r} does not move its flange as "
                              f"arm.model {arm.name!r} ({arm.title}) says (differs by "
                              f"{err:.3g} at q = {np.round(q, 3).tolist()} rad): set arm.model "
                              "to the arm the directives add")
    for joint in joints:
        joint.set_angle(ctx, 0.0)


def default_directives() -> list[ModelDirective]:
    """The shipped robot's directives (a new list)."""
    return list(yaml_load_typed(schema=ModelDirectives, data=DEFAULT_DIRECTIVES_YAML).directives)


def _ours(url: str) -> str | None:
    """The path inside ``models/`` of a ``package://drake_fold_models/...`` URL, else None."""
    prefix = f"package://{MODELS_PACKAGE}/"
    return url[len(prefix):] if url.startswith(prefix) else None


def _frame(plant: MultibodyPlant, scoped: str):
    if scoped == "world":
        return plant.world_frame()
    model, _, name = scoped.rpartition("::")
    if not model:
        raise ConfigError(f"frame {scoped!r}: give it as model::frame (or world)")
    return plant.GetFrameByName(name, plant.GetModelInstanceByName(model))


def without_gripper(directives: list[ModelDirective]) -> list[ModelDirective]:
    """The directives less the gripper model and the welds to it."""
    out = []
    for d in directives:
        if d.add_model is not None and d.add_model.name == GRIPPER_MODEL_NAME:
            continue
        if d.add_weld is not None and d.add_weld.child.startswith(f"{GRIPPER_MODEL_NAME}::"):
            continue
        out.append(d)
    return out


def _weld(plant: MultibodyPlant, d) -> None:
    w = d.add_weld
    X = RigidTransform()
    if w.X_PC is not None:
        if w.X_PC.base_frame not in (None, "", w.parent):
            raise ConfigError("add_weld.X_PC.base_frame: only the parent frame is supported")
        X = w.X_PC.GetDeterministicValue()
    plant.WeldFrames(_frame(plant, w.parent), _frame(plant, w.child), X)


def _frame_directive(plant: MultibodyPlant, d) -> None:
    from pydrake.multibody.tree import FixedOffsetFrame

    f = d.add_frame
    base = f.X_PF.base_frame
    if not base:
        raise ConfigError("add_frame.X_PF.base_frame: required (model::frame or world)")
    parent = _frame(plant, base)
    model, _, name = f.name.rpartition("::")
    inst = plant.GetModelInstanceByName(model) if model else parent.model_instance()
    plant.AddFrame(FixedOffsetFrame(name, parent, f.X_PF.GetDeterministicValue(), inst))


def apply_directives(plant: MultibodyPlant, parser: Parser,
                     directives: list[ModelDirective]) -> None:
    """Add ``directives`` to an un-finalised plant in order (module docstring). Supported:
    ``add_model`` (no default positions), ``add_weld`` (``X_PC`` relative to the parent) and
    ``add_frame``.

    Raises:
        ConfigError: naming ``directives[i]`` and what is wrong: another kind of directive, a
            missing model, file or frame.
    """

    for i, d in enumerate(directives):
        try:
            if d.add_model is not None:
                m = d.add_model
                if m.default_joint_positions or m.default_free_body_pose:
                    raise ConfigError("add_model: default_joint_positions and "
                                      "default_free_body_pose are not supported")
                rel = _ours(m.file)
                if rel is not None:
                    if not (models_dir() / rel).is_file():
                        raise ConfigError(f"no such model file {m.file!r}")
                    inst = add_model(parser, rel)
                else:
                    inst = parser.AddModelsFromUrl(m.file)[0]
                plant.RenameModelInstance(inst, m.name)
            elif d.add_weld is not None:
                _weld(plant, d)
            elif d.add_frame is not None:
                _frame_directive(plant, d)
            else:
                raise ConfigError("only add_model, add_weld and add_frame are supported")
        except ConfigError as e:
            raise ConfigError(f"directives[{i}]: {e}") from None
        except RuntimeError as e:
            raise ConfigError(f"directives[{i}]: {str(e).splitlines()[0]}") from None


def check_directives(directives: list[ModelDirective], arm: ArmSpec = LWR4) -> None:
    """Build the directives into a scratch plant (ConfigError naming the directive at fault)
    and check that the models the station needs are there: the arm ``arm.model`` with its base
    at the world origin and joints that move its flange as ``arm``'s DH table says, and the F/T
    sensor ``ati_gamma``."""
    plant = MultibodyPlant(0.0)
    apply_directives(plant, make_parser(plant), directives)
    for name in (arm.model, FT_MODEL_NAME):
        if not plant.HasModelInstanceNamed(name):
            raise ConfigError(f"directives: no model instance named {name!r} (the station "
                              f"needs the arm {arm.model!r} of arm.model {arm.name!r} and the "
                              f"F/T sensor {FT_MODEL_NAME!r})")
    try:
        plant.Finalize()
    except RuntimeError as e:
        raise ConfigError(f"directives: {str(e).splitlines()[0]}") from None
    instance = plant.GetModelInstanceByName(arm.model)
    try:
        base = plant.GetFrameByName(arm.base_frame, instance)
        flange = plant.GetFrameByName(arm.flange_frame, instance)
        joints = [plant.GetJointByName(n, instance) for n in arm.joint_names]
    except RuntimeError as e:
        raise ConfigError(f"directives: model {arm.model!r} is not the arm {arm.name!r}: "
                          f"{str(e).splitlines()[0]}") from None
    ctx = plant.CreateDefaultContext()
    _check_arm_kinematics(plant, ctx, flange, joints, arm)
    X_WB = base.CalcPoseInWorld(ctx)
    if not X_WB.IsNearlyEqualTo(RigidTransform(), 1e-9):
        raise ConfigError(f"directives: the arm's base {arm.base_frame} must be welded at the "
                          "world origin (the controller's kinematics and the cell: keys are in "
                          "the arm's base frame); place the table, the cloth and the Kinect with "
                          "cell: keys instead")
