"""Hardware configuration: LCM channels and one section per device driver.

Loaded from ``hw/*.yaml`` with :func:`load_hardware_config` (unknown keys and bad values fail
naming the key). Angles in the YAML are radians unless a key says ``_deg``.
"""


import dataclasses
from pathlib import Path

from drake_fold.config.validation import ConfigError, load_typed, spec


@dataclasses.dataclass
class ChannelsConfig:
    """LCM channel names."""

    lwr_command: str = spec("LWR_COMMAND", doc="lcmt_iiwa_command, station → kuka driver")
    lwr_status: str = spec("LWR_STATUS", doc="lcmt_iiwa_status, kuka driver → station")
    ft: str = spec("FT_WRENCH", doc="lcmt_force_torque, ati driver → station [N, N·m]")
    gripper_command: str = spec("REFLEX_COMMAND", doc="lcmt_df_gripper_command")
    gripper_status: str = spec("REFLEX_STATUS", doc="lcmt_df_gripper_status")
    kinect: str = spec("KINECT_BODIES", doc="lcmt_df_kinect_bodies")
    driver_status: str = spec("DRIVER_STATUS", doc="lcmt_df_driver_status of every driver")

    def check(self) -> None:
        """Every channel is a non-empty name of its own (a clash would cross two message
        types on one channel)."""
        seen: dict[str, str] = {}
        for f in dataclasses.fields(self):
            name = getattr(self, f.name)
            if not name.strip():
                raise ConfigError(f"{f.name}: empty channel name")
            if name in seen:
                raise ConfigError(f"{f.name}: channel {name!r} is already {seen[name]}'s")
            seen[name] = f.name


@dataclasses.dataclass
class KukaConfig:
    """KUKA LWR IV+ on a KRC2: KukaVarProxy (kvp) or FRI 1.x (fri)."""

    enabled: bool = spec(True, doc="run this driver")
    link: str = spec("kvp", choices=("kvp", "fri"), doc="which link to the KRC")
    host: str = spec("192.168.1.10", doc="KRC address (KukaVarProxy server)")
    kvp_port: int = spec(7000, lo=1, hi=65535, doc="KukaVarProxy TCP port")
    kvp_period: float = spec(0.02, lo=0.001, hi=1.0, doc="KukaVarProxy write/read cycle [s]")
    fri_bind: str = spec("0.0.0.0", doc="local address the FRI socket binds")
    fri_port: int = spec(49938, lo=1, hi=65535, doc="local FRI UDP port (KRC dlrrc.ini FRISOCK)")
    io_timeout: float = spec(0.2, lo=0.001, hi=10.0, doc="one request/packet timeout [s]")
    reconnect_period: float = spec(0.5, lo=0.01, hi=30.0, doc="wait between reconnects [s]")
    keepalive_period: float = spec(1.0, lo=0.05, hi=25.0, doc="PING when idle this long [s]")
    command_expiry: float = spec(0.05, lo=0.005, hi=5.0,
                                 doc="older LCM command → hold [s] (50 ms as drake-iiwa-driver)")
    velocity_scale: float = spec(0.5, lo=0.01, hi=1.0, doc="fraction of datasheet joint speed")
    max_step: float = spec(0.05, lo=1e-4, hi=0.5, doc="largest target change per cycle [rad]")
    joint_margin: float = spec(0.02, lo=0.0, hi=0.5, doc="stay this far inside joint limits [rad]")
    status_period: float = spec(0.005, lo=0.001, hi=1.0, doc="lcmt_iiwa_status period (fri) [s]")


@dataclasses.dataclass
class AtiConfig:
    """ATI Gamma: serial F/T controller or Net F/T (RDT over UDP)."""

    enabled: bool = spec(True, doc="run this driver")
    link: str = spec("serial", choices=("serial", "netft"), doc="which interface")
    serial_port: str = spec("/dev/ttyUSB0", doc="pyserial URL or device (loop://, /dev/pts/N)")
    baudrate: int = spec(38400, lo=1200, hi=921600, doc="serial baud rate [bit/s]")
    mode: str = spec("ascii", choices=("ascii", "binary"), doc="serial record format")
    host: str = spec("192.168.1.1", doc="Net F/T address")
    rdt_port: int = spec(49152, lo=1, hi=65535, doc="Net F/T RDT UDP port")
    counts_per_force: float = spec(20.0, lo=0.0, lo_open=True,
                                   doc="from the sensor's calibration [counts/N]")
    counts_per_torque: float = spec(333.33, lo=0.0, lo_open=True,
                                    doc="from the sensor's calibration [counts/N·m]")
    axis_signs: list[float] = spec(factory=lambda: [1.0] * 6, lo=-1.0, hi=1.0,
                                   doc="per-axis sign applied after conversion [-]")
    io_timeout: float = spec(0.5, lo=0.001, hi=10.0, doc="no record for this long → fault [s]")
    reconnect_period: float = spec(0.5, lo=0.01, hi=30.0, doc="wait between restarts [s]")
    max_jump_counts: int = spec(2000, lo=1, hi=65535,
                                doc="binary framing: largest plausible change between two "
                                    "records on any axis [counts]")
    max_counts: int = spec(8000, lo=1, hi=32767,
                           doc="binary framing: larger |counts| on any axis are a lost record "
                               "boundary (above the sensor's range) [counts]")

    def check(self) -> None:
        if len(self.axis_signs) != 6 or any(s not in (-1.0, 1.0) for s in self.axis_signs):
            raise ConfigError(f"axis_signs: expected six values of +1 or -1, got {self.axis_signs}")


@dataclasses.dataclass
class ReflexConfig:
    """Reflex One through rosbridge."""

    enabled: bool = spec(True, doc="run this driver")
    host: str = spec("192.168.56.2", doc="rosbridge host (the ROS machine)")
    port: int = spec(9090, lo=1, hi=65535, doc="rosbridge WebSocket port")
    command_period: float = spec(0.05, lo=0.01, hi=1.0, doc="PoseCommand publish period [s]")
    command_expiry: float = spec(0.5, lo=0.01, hi=10.0, doc="older LCM command → stop sending [s]")
    calibrate_on_start: bool = spec(False, doc="call /reflex_one/calibrate_fingers at start")
    io_timeout: float = spec(1.0, lo=0.05, hi=30.0, doc="no hand_state for this long → fault [s]")
    reconnect_period: float = spec(1.0, lo=0.05, hi=30.0, doc="wait between reconnects [s]")
    tactile: bool = spec(False, doc="the hand has tactile sensing that fills hand_state's "
                                    "contact flags (the Reflex One's driver leaves them unset: "
                                    "false → gripper.contact is NaN, not reported)")
    command_type: str = spec("reflex_msgs/PoseCommand",
                             doc="ROS type of command_position (older reflex-ros-pkg builds: "
                                 "reflex_one_msgs/PoseCommand)")
    state_type: str = spec("reflex_msgs/Hand",
                           doc="ROS type of hand_state (older builds: reflex_one_msgs/Hand)")


@dataclasses.dataclass
class KinectConfig:
    """Kinect v2 bodies: the Windows bridge publishes them; or play a recording back."""

    enabled: bool = spec(True, doc="run this driver (playback) / expect the bridge")
    source: str = spec("bridge", choices=("bridge", "playback"),
                       doc="bridge = hw/kinect/kinect_bridge.py on the Windows host")
    recording: str = spec("", doc="playback file (.skeleton NTU or KERAAL .txt)")
    rate_scale: float = spec(1.0, lo=0.01, hi=100.0, doc="playback speed factor [-]")
    loop: bool = spec(True, doc="restart the recording at its end")


@dataclasses.dataclass
class ExpiryConfig:
    """How old a driver's message may be before the hardware station stops trusting it
    (the message's ``utime`` against the host wall clock): older → NaN outputs."""

    arm_status: float = spec(0.1, lo=0.001, hi=10.0,
                             doc="lcmt_iiwa_status older → lwr.* NaN, lwr.status_stale 1 [s]")
    wrench: float = spec(0.1, lo=0.001, hi=10.0,
                         doc="lcmt_force_torque older → ft.wrench_measured NaN [s]")
    gripper_status: float = spec(0.5, lo=0.001, hi=10.0,
                                 doc="lcmt_df_gripper_status older → gripper.* NaN [s]")
    driver_status: float = spec(2.0, lo=0.01, hi=60.0,
                                doc="a kuka DRIVER_STATUS fault older than this is ignored [s]")


@dataclasses.dataclass
class HardwareConfig:
    """Everything the hardware station and the drivers need."""

    name: str = spec("cell", doc="configuration name (for reports)")
    lcm_url: str = spec("udpm://239.255.76.67:7667?ttl=0", doc="LCM URL shared by all processes")
    channels: ChannelsConfig = spec(factory=ChannelsConfig)
    kuka: KukaConfig = spec(factory=KukaConfig)
    ati: AtiConfig = spec(factory=AtiConfig)
    reflex: ReflexConfig = spec(factory=ReflexConfig)
    kinect: KinectConfig = spec(factory=KinectConfig)
    expiry: ExpiryConfig = spec(factory=ExpiryConfig)
    status_wait: float = spec(5.0, lo=0.0, hi=120.0,
                              doc="station start waits this long for the first arm status [s]")


def load_hardware_config(path: str | Path) -> HardwareConfig:
    """Load and validate a hardware YAML (``hw/*.yaml``)."""
    return load_typed(HardwareConfig, path=path)


def hardware_config_from_text(text: str) -> HardwareConfig:
    """Load and validate hardware YAML text."""
    return load_typed(HardwareConfig, text=text)
