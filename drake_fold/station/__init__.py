"""Station builders: one for the simulated cell, one for the real hardware, same port names."""

from __future__ import annotations

from pydrake.geometry import Meshcat
from pydrake.systems.framework import Diagram

from drake_fold.scenario import Scenario


def make_station(scenario: Scenario, meshcat: Meshcat | None = None) -> Diagram:
    """Build the station the Scenario asks for (``station: sim`` or ``hardware``).

    Both export the port names listed in :mod:`drake_fold.ports`.
    """
    if scenario.station == "sim":
        from drake_fold.station.sim_station import make_sim_station

        return make_sim_station(scenario, meshcat)
    from drake_fold.station import hardware_station

    return hardware_station.make_hardware_station_from_scenario(scenario)
