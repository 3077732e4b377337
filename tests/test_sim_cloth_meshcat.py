"""Meshcat cloth view: the saved HTML replay animates the cloth (patches and corners)."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_fold.scenario import Scenario
from drake_fold.sim.cloth.fabric import fabric_from_scenario
from drake_fold.sim.cloth.geometry import make_cloth_grid, patch_poses, patch_sizes
from drake_fold.sim.cloth.meshcat import add_cloth_meshcat
from drake_fold.sim.cloth.script import ScriptedGrasps, two_fold_plans


def _animations(html: str) -> dict:
    msgpack = pytest.importorskip("msgpack")
    tracks = {}
    for payload in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        msg = msgpack.unpackb(base64.b64decode(payload), strict_map_key=False)
        if isinstance(msg, dict) and msg.get("type") == "set_animation":
            for anim in msg["animations"]:
                for tr in anim["clip"]["tracks"]:
                    tracks[(anim["path"], tr["name"])] = tr["keys"]
    return tracks


def test_patches_tile_the_flat_cloth():
    grid = make_cloth_grid((0.3, 0.5), (13, 21), 0.4)
    x = np.column_stack([grid.rest_xy, np.zeros(grid.num_particles)])
    sizes = np.array(patch_sizes(grid, 2))
    assert sizes[:, 0] @ sizes[:, 1] == pytest.approx(0.3 * 0.5)
    for T in patch_poses(grid, x, 2):
        np.testing.assert_allclose(T[:3, 2], [0, 0, 1], atol=1e-12)


def test_recorded_html_replays_the_moving_cloth():
    sc = Scenario()
    meshcat = Meshcat()
    builder = DiagramBuilder()
    fabric = builder.AddSystem(fabric_from_scenario(sc))
    plans, _ = two_fold_plans(tuple(sc.cell.fabric_center_xy), tuple(sc.fabric.size),
                              sc.cell.table_top_height, sc.fabric.thickness)
    grasps = builder.AddSystem(ScriptedGrasps(plans))
    builder.Connect(grasps.points_port, fabric.grasp_points_port)
    builder.Connect(grasps.closed_port, fabric.grasp_closed_port)
    add_cloth_meshcat(builder, fabric, meshcat, for_recording=True, publish_period=0.1)
    sim = Simulator(builder.Build())
    meshcat.StartRecording(10.0, True)
    sim.AdvanceTo(2.0)  # the far edge is lifted by then
    meshcat.StopRecording()
    meshcat.PublishRecording()
    tracks = _animations(meshcat.StaticHtml())
    n_patches = len(patch_sizes(fabric.grid, 2))
    patch_tracks = [k for k in tracks if k[0].startswith("/cloth/patches/") and
                    k[1] == ".position"]
    assert len(patch_tracks) == n_patches
    assert ("/cloth/corners/TL", ".position") in tracks
    # The far (lifted) corner rises in the replay; the near corner stays on the table.
    tl = np.array([k["value"] for k in tracks[("/cloth/corners/TL", ".position")]])
    br = np.array([k["value"] for k in tracks[("/cloth/corners/BR", ".position")]])
    assert len(tl) >= 15
    assert tl[:, 2].max() - tl[0, 2] > 0.1
    assert np.ptp(br[:, 2]) < 0.005
    # Some patch moves by more than 5 cm over the replay.
    moved = max(np.ptp(np.array([k["value"] for k in tracks[key]]), axis=0).max()
                for key in patch_tracks)
    assert moved > 0.05


def test_live_mode_draws_a_mesh():
    sc = Scenario()
    meshcat = Meshcat()
    builder = DiagramBuilder()
    fabric = builder.AddSystem(fabric_from_scenario(sc))
    add_cloth_meshcat(builder, fabric, meshcat)
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.1)
    assert meshcat.HasPath("/cloth/mesh")
    assert meshcat.HasPath("/cloth/corners/BR")
    assert not meshcat.HasPath("/cloth/patches/0")
