"""The cell simulation around the station's physics: sensors models, cloth, operator.

:func:`add_cell_simulation` extends a sim station under construction; it is where the cloth,
the scripted operator and the simulated Kinect / RGB-D / F/T models are wired in.
"""

from __future__ import annotations

from pydrake.geometry import Meshcat

from drake_fold.scenario import Scenario


def add_cell_simulation(parts, scenario: Scenario, meshcat: Meshcat | None = None) -> None:
    """Wire the simulated sensors (and, when present, cloth and operator) into the station.

    Currently: ``ft.wrench_measured`` is the physical weld reading (no sensor noise yet).
    """
    ft = parts.builder.GetSubsystemByName("ft.physical")
    parts.builder.ExportOutput(ft.get_output_port(), "ft.wrench_measured")
