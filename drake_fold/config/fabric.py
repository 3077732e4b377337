"""Cloth model configuration (owned by the cell-simulation code in ``drake_fold/sim``)."""


import dataclasses

from drake_fold.config.validation import ConfigError, spec


@dataclasses.dataclass
class FabricConfig:
    """A rectangular cloth lying flat on the table at the start.

    The cloth frame has x along W x and y along W y when ``CellConfig.fabric_yaw_deg`` is 0;
    the original cell's sheet is 0.3 m along x (towards the person) and 0.5 m along y.
    """

    size: list[float] = spec(factory=lambda: [0.3, 0.5], lo=0.02, hi=3.0,
                             doc="cloth extent along its x and y [m]")
    resolution: list[int] = spec(factory=lambda: [13, 21], lo=3, hi=200,
                                 doc="particles along x and y [-]")
    areal_density: float = spec(0.4, lo=0.0, lo_open=True, doc="mass per area [kg/m²] (denim ≈ 0.4)")
    thickness: float = spec(0.002, lo=0.0, lo_open=True, hi=0.05, doc="cloth thickness [m]")
    stretch_stiffness: float = spec(800.0, lo=0.0, lo_open=True, doc="structural spring stiffness [N/m]")
    shear_stiffness: float = spec(200.0, lo=0.0, doc="shear spring stiffness [N/m]")
    bend_stiffness: float = spec(0.5, lo=0.0, doc="bending spring stiffness [N/m]")
    damping: float = spec(0.5, lo=0.0, doc="spring damping [N·s/m]")
    air_drag: float = spec(0.02, lo=0.0, doc="velocity damping per particle [N·s/m]")
    friction: float = spec(0.6, lo=0.0, hi=3.0, doc="Coulomb friction with the table [-]")
    update_period: float = spec(0.002, lo=1e-5, hi=0.05, doc="cloth integration step [s]")
    substeps: int = spec(4, lo=1, hi=100, doc="solver substeps per update [-]")

    def check(self) -> None:
        if len(self.size) != 2 or len(self.resolution) != 2:
            raise ConfigError("size/resolution: expected 2 numbers each")
