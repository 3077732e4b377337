"""A top view of where a cloth corner can be grasped, carried and released (``reach.png``).

For each point of a grid over the table top, the corner poses of
:func:`~drake_fold.control.reach_poses.plan_poses` that stay at the corner — the grasp, the
travel and pre-grasp poses above it, the load check's lift and the release height — are solved
with :class:`~drake_fold.control.reach.ReachModel` (the tool within the preset's cone), for a
corner whose inward bisector points along each of the four diagonals (a cloth square to the
table). A point is *reachable* when every pose is feasible for every diagonal, *partly* when for
some, else *out of reach*. Layouts (:func:`layout_verdict`) are judged the same way at their
actual corners and their once-folded corners.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from drake_fold.control.reach_poses import ToolPose, corner_poses
from drake_fold.scenario import cloth_corners_xy

#: The four corner headings of a cloth square to the table (inward bisectors) [rad].
DIAGONALS = tuple(math.radians(a) for a in (45.0, 135.0, 225.0, 315.0))


def point_verdict(model, p_W, grasp_cfg, release_height: float,
                  headings=DIAGONALS) -> int:
    """How many of ``headings`` a corner at ``p_W`` can be handled with (0 … len): its lowest
    and highest pose (grasp and travel; the others lie between them) are feasible."""
    n = 0
    for yaw in headings:
        poses = corner_poses(p_W, yaw, grasp_cfg)[:2]
        if all(model.solve(p, shortfall=False).feasible for p in poses):
            n += 1
    return n


def reach_grid(model, scenario, step: float = 0.05, progress: bool = True
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xs, ys, counts): per grid point of the table top, the diagonals it serves (0 … 4)."""
    c = scenario.cell
    z = c.table_top_height + scenario.fabric.thickness
    half = 0.5 * np.asarray(c.table_size)
    xs = np.arange(c.table_center_xy[0] - half[0] + 0.5 * step, c.table_center_xy[0] + half[0],
                   step)
    ys = np.arange(c.table_center_xy[1] - half[1] + 0.5 * step, c.table_center_xy[1] + half[1],
                   step)
    counts = np.zeros((len(ys), len(xs)), int)
    t0 = time.perf_counter()
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            counts[i, j] = point_verdict(model, (x, y, z), scenario.task.grasp,
                                         scenario.task.release_height)
        if progress:
            print(f"\rreach map: row {i + 1}/{len(ys)}, {time.perf_counter() - t0:5.1f} s",
                  end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return xs, ys, counts


def layout_points(scenario) -> list[tuple[np.ndarray, float]]:
    """The corners a fold of this layout may ask the robot to handle, with their inward
    headings [m, rad]: the cloth's four corners and the mid-points of its four edges (the
    once-folded cloth's crease corners, whichever way fold 1 goes)."""
    o = cloth_corners_xy(scenario)
    centre = o.mean(axis=0)
    pts = [(p, math.atan2(*(centre - p)[::-1])) for p in o]
    for k in range(4):
        m = 0.5 * (o[k] + o[(k + 1) % 4])
        pts.append((m, math.atan2(*(centre - m)[::-1])))
    return pts


def layout_verdict(model, scenario) -> tuple[bool, str]:
    """Whether every corner a fold of this layout may need is reachable, and the first that
    is not (with its shortfall)."""
    z = scenario.cell.table_top_height + scenario.fabric.thickness
    for p, yaw in layout_points(scenario):
        c = scenario.task.grasp
        place = ToolPose("place", (p[0], p[1], z + c.touch_height + scenario.task.release_height),
                         yaw)
        for pose in (*corner_poses((p[0], p[1], z), yaw, c), place):
            r = model.solve(pose)
            if not r.feasible:
                by = (f"by {100 * r.shortfall_m:.1f} cm" if math.isfinite(r.shortfall_m)
                      else "(no pose within the constraints found near it)")
                return False, (f"{pose.name} at ({p[0]:.3f}, {p[1]:.3f}) m, heading "
                               f"{math.degrees(yaw):.0f}°, out of reach {by}")
    return True, "every corner and edge mid-point reachable"


def plot_reach_map(xs, ys, counts, scenario, outlines: dict, path: Path) -> Path:
    """Write ``reach.png``: the grid's classes, the table, the robot base and ``outlines``
    (name → (4, 2) cloth corners) [m]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    c = scenario.cell
    step_x = xs[1] - xs[0] if len(xs) > 1 else 0.04
    step_y = ys[1] - ys[0] if len(ys) > 1 else 0.04
    classes = np.where(counts == len(DIAGONALS), 2, np.where(counts > 0, 1, 0))
    fig, ax = plt.subplots(figsize=(7.5, 8.5))
    # W x points away from the robot (up in the picture), W y to the left
    extent = (ys[-1] + 0.5 * step_y, ys[0] - 0.5 * step_y, xs[0] - 0.5 * step_x,
              xs[-1] + 0.5 * step_x)
    cmap = ListedColormap(["#f4c7c3", "#fce8b2", "#b7e1cd"])
    ax.imshow(classes.T, origin="lower", extent=extent, cmap=cmap, vmin=0, vmax=2,
              interpolation="nearest", aspect="equal")
    half = 0.5 * np.asarray(c.table_size)
    tx, ty = c.table_center_xy
    ax.plot([ty - half[1], ty + half[1], ty + half[1], ty - half[1], ty - half[1]],
            [tx - half[0], tx - half[0], tx + half[0], tx + half[0], tx - half[0]], "k-", lw=1)
    ax.add_patch(plt.Circle((0.0, 0.0), 0.08, color="0.4"))
    ax.annotate("robot base", (0.0, 0.0), (0.0, 0.1), ha="center", fontsize=8)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    same: dict[tuple, list[str]] = {}
    for name, o in outlines.items():  # one outline per layout, with every scenario using it
        same.setdefault(tuple(np.round(np.asarray(o), 4).ravel()), []).append(name)
    outlines = {", ".join(names): np.asarray(key).reshape(-1, 2) for key, names in same.items()}
    for k, (name, o) in enumerate(outlines.items()):
        loop = np.vstack([o, o[:1]])
        ax.plot(loop[:, 1], loop[:, 0], "-", lw=2, color=colours[k % len(colours)], label=name)
    from matplotlib.patches import Patch

    handles = ax.get_legend_handles_labels()[0] + [
        Patch(color="#b7e1cd", label="every corner heading"),
        Patch(color="#fce8b2", label="some headings"),
        Patch(color="#f4c7c3", label="out of reach")]
    ax.legend(handles=handles, loc="lower right", fontsize=8)
    ax.set_xlim(ty + half[1] + 0.05, min(-0.15, ty - half[1] - 0.05))
    ax.set_ylim(-0.15, tx + half[0] + 0.05)
    ax.set_xlabel("W y [m]")
    ax.set_ylabel("W x [m]")
    ax.set_title(f"Where a corner can be grasped, carried and released\n(tool within "
                 f"{model_cone(scenario)}° of vertical, table clearance, joint margins)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def model_cone(scenario) -> str:
    """The cone half-angle of the scenario's controller preset [deg], for titles."""
    from drake_fold.control.presets import load_preset

    return f"{load_preset(scenario.controller).reach.tool_cone_deg:g}"
