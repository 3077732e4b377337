"""The Scenario: one dataclass that says everything about a run (sim or hardware).

Load with :func:`load_scenario` from a shipped name (``drake_fold/scenarios/<name>.yaml``) or a
path. Unknown keys and bad values raise :class:`~drake_fold.config.validation.ConfigError`
naming the key, before anything is built.
"""


import dataclasses
import math
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydrake.lcm import DrakeLcmParams
from pydrake.manipulation import IiwaDriver
from pydrake.multibody.parsing import ModelDirective, ModelDirectives
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.visualization import VisualizationConfig

from drake_fold.config.cell import ArmConfig, CellConfig, GripperConfig
from drake_fold.config.fabric import FabricConfig
from drake_fold.config.faults import FaultConfig
from drake_fold.config.operator import OperatorConfig
from drake_fold.config.sensors import CameraConfig, FtSensorConfig, KinectConfig
from drake_fold.config.task import TaskConfig
from drake_fold.config.validation import ConfigError, load_typed, spec, validate
from drake_fold.paths import scenarios_dir

#: Allowed MultibodyPlant step of the cell [s] (the 4 ms control period is the usual one).
TIME_STEP_RANGE = (1e-5, 0.01)
CONTACT_MODELS = ("point", "hydroelastic", "hydroelastic_with_fallback")
DISCRETE_APPROXIMATIONS = ("lagged", "sap", "similar", "tamsi")


def _default_directives() -> list:
    from drake_fold.model_directives import default_directives

    return default_directives()


#: The Scenario's fields that are Drake config structs, and their types.
DRAKE_CONFIG_FIELDS = {"plant_config": MultibodyPlantConfig,
                       "simulator_config": SimulatorConfig,
                       "visualization": VisualizationConfig}
#: The Scenario's maps of Drake config structs, and their value types.
DRAKE_CONFIG_MAPS = {"lcm_buses": DrakeLcmParams, "model_drivers": IiwaDriver}
#: The IiwaDriver control modes the controller can drive (it commands joint positions).
DRIVER_CONTROL_MODES = ("position_only",)


@dataclasses.dataclass
class Scenario:
    """Top-level configuration of a drake_fold run."""

    name: str = spec("two_folds", doc="scenario name (for reports)")
    station: str = spec("sim", choices=("sim", "hardware"), doc="which station to build")
    plant_config: MultibodyPlantConfig = spec(
        factory=lambda: MultibodyPlantConfig(time_step=0.004, contact_model="point",
                                             discrete_contact_approximation="lagged"),
        doc="Drake's MultibodyPlantConfig of the simulated cell: time_step [s] (a command the "
            "controller computes at a tick is first applied one step later; "
            f"{TIME_STEP_RANGE[0]:g}..{TIME_STEP_RANGE[1]:g} s), contact_model "
            "(point; hydroelastic*), discrete_contact_approximation (lagged; sap, similar, "
            "tamsi)")
    simulator_config: SimulatorConfig = spec(
        factory=SimulatorConfig,
        doc="Drake's SimulatorConfig (target_realtime_rate 0 = as fast as possible; "
            "simulate --realtime sets it to 1)")
    directives: list[ModelDirective] = spec(
        factory=lambda: _default_directives(),
        doc="Drake model directives that place the robot: the arm (model 'lwr'; another "
            "arm.model's own) welded to the world, the F/T sensor ('ati_gamma') to its flange, the gripper ('reflex') to the "
            "sensor's ft_sensor frame; the table and the Kinect are cell: keys")
    visualization: VisualizationConfig = spec(
        factory=lambda: VisualizationConfig(publish_period=1.0 / 30.0, publish_proximity=False,
                                            publish_contacts=False, publish_inertia=False),
        doc="Drake's VisualizationConfig of the live Meshcat view (simulate --meshcat): "
            "publish_period [s] and which layers to show")
    control_period: float = spec(0.004, lo=0.0005, hi=1.0,
                                doc="controller tick [s] (the station differences commands over it; "
                                    "the simulation sets it from the controller preset)")
    seed: int = spec(0, lo=0, doc="random seed of the simulated operator and sensors")
    duration_limit: float = spec(120.0, lo=0.1, hi=3600.0, doc="stop the run after this [s]")
    controller: str = spec("default", doc="preset name in controllers/ or a YAML path")
    lcm_buses: dict[str, DrakeLcmParams] = spec(
        factory=lambda: {"default": DrakeLcmParams(lcm_url="memq://")},
        doc="Drake's LCM buses by name (DrakeLcmParams: lcm_url); the hardware station's "
            "arm driver names its bus (model_drivers), a hardware config's lcm_url overrides")
    model_drivers: dict[str, IiwaDriver] = spec(
        factory=lambda: {"lwr": IiwaDriver(control_mode="position_only", lcm_bus="default")},
        doc="Drake's IiwaDriver of the arm, keyed by its model instance in directives: "
            "control_mode (position_only: the controller commands joint positions) and "
            "lcm_bus (a key of lcm_buses) of the hardware station's IIWA-protocol arm link")
    cell: CellConfig = spec(factory=CellConfig)
    arm: ArmConfig = spec(factory=ArmConfig)
    gripper: GripperConfig = spec(factory=GripperConfig)
    fabric: FabricConfig = spec(factory=FabricConfig)
    operator: OperatorConfig = spec(factory=OperatorConfig)
    kinect: KinectConfig = spec(factory=KinectConfig)
    camera: CameraConfig = spec(factory=CameraConfig)
    ft_sensor: FtSensorConfig = spec(factory=FtSensorConfig)
    task: TaskConfig = spec(factory=TaskConfig)
    faults: list[FaultConfig] = spec(factory=list,
                                     doc="injected faults (drake_fold.config.faults; empty: none)")

    def __getstate__(self) -> dict:
        """Picklable state (worker processes get Scenarios): Drake's config structs, which
        do not pickle, travel as their YAML."""
        from pydrake.common.yaml import yaml_dump_typed

        state = dict(self.__dict__)
        for name in DRAKE_CONFIG_FIELDS:
            state[name] = yaml_dump_typed(state[name])
        state["directives"] = yaml_dump_typed(ModelDirectives(directives=state["directives"]))
        for name in DRAKE_CONFIG_MAPS:
            state[name] = {k: yaml_dump_typed(v) for k, v in state[name].items()}
        return state

    def __setstate__(self, state: dict) -> None:
        from pydrake.common.yaml import yaml_load_typed

        state = dict(state)
        for name, schema in DRAKE_CONFIG_FIELDS.items():
            state[name] = yaml_load_typed(schema=schema, data=state[name])
        state["directives"] = list(yaml_load_typed(schema=ModelDirectives,
                                                   data=state["directives"]).directives)
        for name, schema in DRAKE_CONFIG_MAPS.items():
            state[name] = {k: yaml_load_typed(schema=schema, data=v)
                           for k, v in state[name].items()}
        self.__dict__.update(state)

    #: Keys of older scenario files and where they went (a ConfigError says so).
    MOVED_KEYS: ClassVar[dict[str, str]] = {
        "time_step": "plant_config.time_step (Drake's MultibodyPlantConfig)",
        "lcm_url": "lcm_buses.default.lcm_url (Drake's DrakeLcmParams)"}

    def check(self) -> None:
        """Drake's config structs hold usable values; the cloth lies on the table, clear of
        the robot base and in the Kinect's view."""
        check_drake_configs(self)
        # Built into a scratch plant, so that a missing model, file or frame fails at load
        # (the station's builder is the one place that knows how; a few ms per load).
        from drake_fold.model_directives import check_directives

        check_directives(self.directives, self.arm.spec)
        check_drivers(self)
        xy = cloth_corners_xy(self)
        c = self.cell
        lo = np.asarray(c.table_center_xy) - 0.5 * np.asarray(c.table_size)
        hi = np.asarray(c.table_center_xy) + 0.5 * np.asarray(c.table_size)
        for p in xy:
            if np.any(p < lo - 1e-9) or np.any(p > hi + 1e-9):
                raise ConfigError(
                    f"cell.fabric_center_xy: the {self.fabric.size[0]:g} x {self.fabric.size[1]:g}"
                    f" m cloth does not fit on the table: its corner ({p[0]:.3f}, {p[1]:.3f}) m "
                    f"is outside x {lo[0]:.3f}..{hi[0]:.3f}, y {lo[1]:.3f}..{hi[1]:.3f} m")
        gap = _distance_to_polygon(np.zeros(2), xy)
        if gap < BASE_CLEARANCE:
            raise ConfigError(f"cell.fabric_center_xy: the cloth comes {gap:.3f} m from the robot "
                              f"base's axis (at least {BASE_CLEARANCE} m: it would lie on the base)")
        R = _rpy_matrix(np.deg2rad(c.kinect_rpy_deg))
        half = np.deg2rad(self.kinect.field_of_view_deg) / 2.0
        near, far = self.kinect.depth_range
        z = c.table_top_height
        for p in xy:
            q = R.T @ (np.array([p[0], p[1], z]) - np.asarray(c.kinect_position))
            inside = near <= q[2] <= far and abs(q[0]) <= np.tan(half[0]) * q[2] and abs(
                q[1]) <= np.tan(half[1]) * q[2]
            if not inside:
                raise ConfigError(f"cell.kinect_position: the cloth corner ({p[0]:.3f}, "
                                  f"{p[1]:.3f}) m is outside the Kinect's view (field of view "
                                  f"{self.kinect.field_of_view_deg}°, depth {near}..{far} m)")
        park = self.task.park_position
        if park and park[2] < c.table_top_height + PARK_CLEARANCE:
            raise ConfigError(f"task.park_position: z = {park[2]:.3f} m is less than "
                              f"{PARK_CLEARANCE} m above the table top "
                              f"({c.table_top_height:.3f} m)")


def check_drake_configs(s: Scenario) -> None:
    """The Scenario's Drake config structs hold values the cell can run with (ConfigError
    naming the key)."""
    pc = s.plant_config
    lo, hi = TIME_STEP_RANGE
    if not (isinstance(pc.time_step, float) and lo <= pc.time_step <= hi):
        raise ConfigError(f"plant_config.time_step: must be {lo:g}..{hi:g} s (the cell is a "
                          f"discrete plant), got {pc.time_step!r}")
    if pc.contact_model not in CONTACT_MODELS:
        raise ConfigError(f"plant_config.contact_model: must be one of {list(CONTACT_MODELS)}, "
                          f"got {pc.contact_model!r}")
    if pc.discrete_contact_approximation not in DISCRETE_APPROXIMATIONS:
        raise ConfigError(f"plant_config.discrete_contact_approximation: must be one of "
                          f"{list(DISCRETE_APPROXIMATIONS)}, got "
                          f"{pc.discrete_contact_approximation!r}")
    rate = s.simulator_config.target_realtime_rate
    if not (math.isfinite(rate) and rate >= 0.0):
        raise ConfigError(f"simulator_config.target_realtime_rate: must be >= 0, got {rate!r}")
    period = s.visualization.publish_period
    if not (math.isfinite(period) and period > 0.0):
        raise ConfigError(f"visualization.publish_period: must be > 0 s, got {period!r}")


def check_drivers(s: Scenario) -> None:
    """The LCM buses and the arm's driver config are usable (ConfigError naming the key): one
    IiwaDriver, keyed by the arm's model instance, on a bus of ``lcm_buses``."""
    for name, bus in s.lcm_buses.items():
        if not bus.lcm_url.strip():
            raise ConfigError(f"lcm_buses.{name}.lcm_url: empty URL")
    arm = s.arm.spec
    models = {d.add_model.name for d in s.directives if d.add_model is not None}
    for name, driver in s.model_drivers.items():
        key = f"model_drivers.{name}"
        if name not in models:
            raise ConfigError(f"{key}: no model instance {name!r} in directives (models: "
                              f"{sorted(models)})")
        if name != arm.model:
            raise ConfigError(f"{key}: an IiwaDriver drives the arm, model {arm.model!r} "
                              f"(arm.model {arm.name!r}), not {name!r}")
        if driver.control_mode not in DRIVER_CONTROL_MODES:
            raise ConfigError(f"{key}.control_mode: {driver.control_mode!r} is not supported "
                              f"(the controller commands joint positions: "
                              f"{', '.join(DRIVER_CONTROL_MODES)})")
        if driver.lcm_bus not in s.lcm_buses:
            raise ConfigError(f"{key}.lcm_bus: no bus {driver.lcm_bus!r} in lcm_buses "
                              f"(buses: {sorted(s.lcm_buses)})")
        if driver.hand_model_name and driver.hand_model_name not in models:
            raise ConfigError(f"{key}.hand_model_name: no model instance "
                              f"{driver.hand_model_name!r} in directives")
    if s.station == "hardware" and arm.model not in s.model_drivers:
        raise ConfigError(f"model_drivers: the hardware station needs an IiwaDriver for the "
                          f"arm {arm.model!r}")


def arm_driver(s: Scenario) -> tuple[IiwaDriver, str]:
    """The arm's IiwaDriver config and its bus's LCM URL (the defaults when none is set)."""
    driver = s.model_drivers.get(s.arm.spec.model,
                                 IiwaDriver(control_mode="position_only", lcm_bus="default"))
    bus = s.lcm_buses.get(driver.lcm_bus, DrakeLcmParams(lcm_url="memq://"))
    return driver, bus.lcm_url


#: The cloth must stay this far from the robot base's axis in the table plane [m] (the LWR's
#: base and first links).
BASE_CLEARANCE = 0.15

#: The park position's grasp point must be this far above the table top [m] (the fingers hang
#: below it; the cloth and the person's hands lie on it).
PARK_CLEARANCE = 0.15


def cloth_corners_xy(scenario: Scenario) -> np.ndarray:
    """(4, 2) the cloth's corners as laid out in the table plane [m], around the outline."""
    c = scenario.cell
    sx, sy = scenario.fabric.size
    yaw = np.deg2rad(c.fabric_yaw_deg)
    R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    local = 0.5 * np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]])
    return local @ R.T + np.asarray(c.fabric_center_xy, dtype=float)


def _distance_to_polygon(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance [m] from ``p`` to a convex polygon (0 inside)."""
    n = len(poly)

    def side(k: int) -> float:  # z of (edge k) × (p − its start)
        e, d = poly[(k + 1) % n] - poly[k], p - poly[k]
        return float(e[0] * d[1] - e[1] * d[0])

    inside = all(side(k) >= 0 for k in range(n)) or all(side(k) <= 0 for k in range(n))
    if inside:
        return 0.0
    d = []
    for k in range(n):
        a, b = poly[k], poly[(k + 1) % n]
        t = float(np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
        d.append(float(np.linalg.norm(p - (a + t * (b - a)))))
    return min(d)


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll) (Drake's RollPitchYaw convention)."""
    r, p, y = (float(v) for v in rpy)
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def shipped_scenarios() -> list[str]:
    """Names of the scenarios that ship inside the package."""
    return sorted(p.stem for p in scenarios_dir().glob("*.yaml"))


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """Path of a shipped scenario name or of a YAML file.

    Raises:
        ConfigError: neither a file nor a shipped name.
    """
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise ConfigError(f"scenario file not found: {p}")
        return p
    shipped = scenarios_dir() / f"{name_or_path}.yaml"
    if not shipped.is_file():
        raise ConfigError(
            f"unknown scenario {name_or_path!r}: not a file, and not one of {shipped_scenarios()}")
    return shipped


def load_scenario(name_or_path: str | Path = "two_folds") -> Scenario:
    """Load and validate a Scenario from a shipped name or a YAML path."""
    return load_typed(Scenario, path=resolve_scenario_path(name_or_path))


def scenario_from_text(text: str) -> Scenario:
    """Load and validate a Scenario from YAML text."""
    return load_typed(Scenario, text=text)


def check_scenario(scenario: Scenario) -> None:
    """Validate a Scenario built or modified in code (raises ConfigError)."""
    validate(scenario)
