"""The Scenario: one dataclass that says everything about a run (sim or hardware).

Load with :func:`load_scenario` from a shipped name (``drake_fold/scenarios/<name>.yaml``) or a
path. Unknown keys and bad values raise :class:`~drake_fold.config.validation.ConfigError`
naming the key, before anything is built.
"""


import dataclasses
from pathlib import Path

from drake_fold.config.cell import ArmConfig, CellConfig, GripperConfig
from drake_fold.config.fabric import FabricConfig
from drake_fold.config.faults import FaultConfig
from drake_fold.config.operator import OperatorConfig
from drake_fold.config.sensors import CameraConfig, FtSensorConfig, KinectConfig
from drake_fold.config.task import TaskConfig
from drake_fold.config.validation import ConfigError, load_typed, spec, validate
from drake_fold.paths import scenarios_dir


@dataclasses.dataclass
class Scenario:
    """Top-level configuration of a drake_fold run."""

    name: str = spec("two_folds", doc="scenario name (for reports)")
    station: str = spec("sim", choices=("sim", "hardware"), doc="which station to build")
    time_step: float = spec(0.002, lo=1e-5, hi=0.01, doc="MultibodyPlant discrete step [s]")
    control_period: float = spec(0.004, lo=0.0005, hi=1.0,
                                doc="controller tick [s] (the station differences commands over it; "
                                    "the simulation sets it from the controller preset)")
    seed: int = spec(0, lo=0, doc="random seed of the simulated operator and sensors")
    duration_limit: float = spec(120.0, lo=0.1, hi=3600.0, doc="stop the run after this [s]")
    controller: str = spec("default", doc="preset name in controllers/ or a YAML path")
    lcm_url: str = spec("memq://", doc="LCM URL for the hardware station")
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
