"""Simulated sensor configuration: Kinect bodies, RGB-D camera, ATI F/T (owned by ``sim``)."""


import dataclasses

from drake_fold.config.validation import spec


@dataclasses.dataclass
class KinectConfig:
    """Kinect v2 body stream model."""

    rate: float = spec(30.0, lo=1.0, hi=120.0, doc="body frame rate [Hz]")
    latency: float = spec(0.06, lo=0.0, hi=1.0, doc="capture-to-output latency [s]")
    jitter_std: float = spec(0.006, lo=0.0, hi=0.2, doc="per-joint white jitter std per axis [m]")
    spike_rate: float = spec(0.01, lo=0.0, hi=1.0, doc="probability a frame starts a spike [-]")
    spike_magnitude: list[float] = spec(factory=lambda: [0.05, 0.30], lo=0.0, hi=2.0,
                                        doc="spike size range [m]")
    spike_frames: list[int] = spec(factory=lambda: [1, 3], lo=1, hi=30, doc="spike length range [frames]")
    hand_state_flip_rate: float = spec(0.01, lo=0.0, hi=1.0, doc="probability of a wrong hand state [-]")
    occlusion: bool = spec(True, doc="mark joints Inferred/NotTracked when occluded")
    second_person: bool = spec(False, doc="a second person stands in view")


@dataclasses.dataclass
class CameraConfig:
    """Simulated Kinect colour/depth camera (VTK renderer)."""

    enabled: bool = spec(False, doc="render colour and depth images")
    rate: float = spec(30.0, lo=0.1, hi=60.0, doc="colour/depth frame rate [Hz]")
    width: int = spec(1920, lo=16, hi=4096, doc="colour width [px]")
    height: int = spec(1080, lo=16, hi=4096, doc="colour height [px]")
    fx: float = spec(1060.0, lo=1.0, doc="colour focal length x [px]")
    fy: float = spec(1060.0, lo=1.0, doc="colour focal length y [px]")
    cx: float = spec(960.0, lo=0.0, doc="colour principal point x [px]")
    cy: float = spec(540.0, lo=0.0, doc="colour principal point y [px]")
    scale: float = spec(0.25, lo=0.05, hi=1.0, doc="render scale (1 = full Kinect resolution) [-]")


@dataclasses.dataclass
class FtSensorConfig:
    """Simulated ATI Gamma reading."""

    rate: float = spec(500.0, lo=100.0, hi=7000.0, doc="sample rate [Hz]")
    force_noise_std: list[float] = spec(factory=lambda: [0.05, 0.05, 0.05], lo=0.0, hi=10.0,
                                        doc="force noise std per axis [N]")
    torque_noise_std: list[float] = spec(factory=lambda: [0.003, 0.003, 0.003], lo=0.0, hi=1.0,
                                         doc="torque noise std per axis [N·m]")
    bias: list[float] = spec(factory=lambda: [0.0] * 6, lo=-100.0, hi=100.0,
                             doc="constant bias [fx fy fz tx ty tz] [N, N·m]")
    counts_per_force: float = spec(20.0, lo=0.0, lo_open=True, doc="quantisation [counts/N]")
    counts_per_torque: float = spec(333.33, lo=0.0, lo_open=True, doc="quantisation [counts/N·m]")
