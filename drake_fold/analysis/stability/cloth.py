"""Effective tension stiffness of a held cloth edge, derived from the mass-spring cloth model.

The loop the stability analysis studies closes through the cloth: the person holds one corner,
the robot the adjacent corner of the same edge, and the F/T sensor feels the edge tension. For
small stretches around a taut state the cloth acts as a linear spring between the two gripped
particles. Its stiffness follows from the cloth model of :class:`~drake_fold.config.fabric.
FabricConfig` (a grid of particles joined by structural, shear and skip-one bend springs):

* assemble the planar truss stiffness matrix ``K = Σ k_s n nᵀ`` of the flat sheet (small
  strain, no pretension, free of the table),
* load the two gripped corner particles with equal and opposite unit forces along the edge
  (a self-equilibrated load ``g``),
* the compliance is ``gᵀ K⁺ g`` (``K⁺`` the pseudo-inverse, the sheet's three planar rigid
  motions being unloaded), so ``k_edge = 1 / (gᵀ K⁺ g)``.

Only the springs near the edge carry load, so ``k_edge`` lies between the edge row alone
(``k_stretch / (n − 1)``, springs in series) and the whole width in parallel. After the first
fold the sheet is doubled, so the second fold's held edge is about twice as stiff.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from drake_fold.config.fabric import FabricConfig


@dataclasses.dataclass(frozen=True)
class ClothStiffnessRange:
    """Tension stiffness of the held edges of one cloth [N/m].

    Attributes:
        edge_x: the edge along the cloth's x (length ``size[0]``), single layer.
        edge_y: the edge along the cloth's y (length ``size[1]``), single layer.
        minimum: the softest held edge over both folds (single layer).
        maximum: the stiffest held edge over both folds (folded sheet, two layers).
        nominal: the value used for the per-preset table: the stiffest (worst-case) edge.
    """

    edge_x: float
    edge_y: float
    minimum: float
    maximum: float
    nominal: float


def _grid_springs(nx: int, ny: int, dx: float, dy: float, k_stretch: float, k_shear: float,
                  k_bend: float) -> list[tuple[int, int, float, np.ndarray]]:
    """Springs of an ``nx × ny`` particle grid: (i, j, stiffness [N/m], unit vector i→j)."""
    springs = []

    def idx(ix: int, iy: int) -> int:
        return ix * ny + iy

    def add(ix: int, iy: int, jx: int, jy: int, k: float) -> None:
        if k <= 0.0 or not (0 <= jx < nx and 0 <= jy < ny):
            return
        d = np.array([(jx - ix) * dx, (jy - iy) * dy])
        springs.append((idx(ix, iy), idx(jx, jy), k, d / np.linalg.norm(d)))

    for ix in range(nx):
        for iy in range(ny):
            add(ix, iy, ix + 1, iy, k_stretch)
            add(ix, iy, ix, iy + 1, k_stretch)
            add(ix, iy, ix + 1, iy + 1, k_shear)
            add(ix, iy, ix + 1, iy - 1, k_shear)
            add(ix, iy, ix + 2, iy, k_bend)
            add(ix, iy, ix, iy + 2, k_bend)
    return springs


def edge_tension_stiffness(size: tuple[float, float], resolution: tuple[int, int],
                           k_stretch: float, k_shear: float, k_bend: float,
                           along: str = "x") -> float:
    """Stiffness between the two corner particles of one cloth edge [N/m].

    Args:
        size: cloth extent along x and y [m].
        resolution: particles along x and y [-].
        k_stretch, k_shear, k_bend: spring stiffnesses of the cloth model [N/m].
        along: ``"x"`` for the edge along x (corners (0,0) and (nx−1,0)), ``"y"`` for the
            edge along y.

    Returns:
        The small-strain tension stiffness of that edge pulled at its two corners [N/m].

    Raises:
        ValueError: bad edge name or a sheet that does not resist the load.
    """
    return _edge_stiffness_cached(float(size[0]), float(size[1]), int(resolution[0]),
                                  int(resolution[1]), float(k_stretch), float(k_shear),
                                  float(k_bend), along)


@functools.lru_cache(maxsize=64)
def _edge_stiffness_cached(sx: float, sy: float, nx: int, ny: int, k_stretch: float,
                           k_shear: float, k_bend: float, along: str) -> float:
    if along not in ("x", "y"):
        raise ValueError(f"along must be 'x' or 'y', got {along!r}")
    if nx < 2 or ny < 2 or sx <= 0 or sy <= 0 or k_stretch <= 0:
        raise ValueError("cloth needs >= 2 particles per side, positive size and stretch stiffness")
    dx, dy = sx / (nx - 1), sy / (ny - 1)
    n = nx * ny
    K = np.zeros((2 * n, 2 * n))
    for i, j, k, u in _grid_springs(nx, ny, dx, dy, k_stretch, k_shear, k_bend):
        block = k * np.outer(u, u)
        for a, b, s in ((i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)):
            K[2 * a:2 * a + 2, 2 * b:2 * b + 2] += s * block
    a = 0
    if along == "x":
        b, axis = (nx - 1) * ny, 0
    else:
        b, axis = ny - 1, 1
    g = np.zeros(2 * n)
    g[2 * a + axis], g[2 * b + axis] = -1.0, 1.0
    u, *_ = np.linalg.lstsq(K, g, rcond=1e-10)
    if np.linalg.norm(K @ u - g) > 1e-6 * np.linalg.norm(g):
        raise ValueError("the cloth network does not resist a pull along this edge (mechanism)")
    compliance = float(g @ u)
    return 1.0 / compliance


def sim_edge_tension_stiffness(fabric: FabricConfig, along: str) -> float:
    """Held-edge stiffness of the simulated cloth (``drake_fold.sim.cloth.geometry``) [N/m].

    Uses the simulation's own spring network (per-spring stiffness = weight × the membrane
    stretch/shear stiffness, resolution independent; bending acts out of plane and carries no
    in-plane load), then adds the two grasp attachment springs in series:
    ``1/k = 1/k_cloth + 2/k_grasp``.
    """
    from drake_fold.sim.cloth.geometry import make_cloth_grid

    grid = make_cloth_grid(tuple(fabric.size), tuple(fabric.resolution), fabric.areal_density)
    n = grid.num_particles
    K = np.zeros((2 * n, 2 * n))
    xy = np.asarray(grid.rest_xy, dtype=float)[:, :2]
    edges = [(grid.stretch_edges, grid.stretch_weight * fabric.stretch_stiffness),
             (grid.shear_edges, grid.shear_weight * fabric.shear_stiffness)]
    for pairs, ks in edges:
        for (i, j), k in zip(np.asarray(pairs), np.asarray(ks), strict=True):
            d = xy[j] - xy[i]
            u = d / np.linalg.norm(d)
            block = k * np.outer(u, u)
            for a, b, sgn in ((i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)):
                K[2 * a:2 * a + 2, 2 * b:2 * b + 2] += sgn * block
    a = grid.index(0, 0)
    b, axis = (grid.index(grid.nx - 1, 0), 0) if along == "x" else (grid.index(0, grid.ny - 1), 1)
    g = np.zeros(2 * n)
    g[2 * a + axis], g[2 * b + axis] = -1.0, 1.0
    u, *_ = np.linalg.lstsq(K, g, rcond=1e-10)
    k_cloth = 1.0 / float(g @ u)
    grasp = getattr(fabric, "grasp_stiffness", 0.0)
    return 1.0 / (1.0 / k_cloth + (2.0 / grasp if grasp > 0 else 0.0))


def cloth_stiffness_range(fabric: FabricConfig | None = None) -> ClothStiffnessRange:
    """Held-edge stiffness range of a cloth over the two folds.

    Uses the simulation's cloth network when it is available
    (:func:`sim_edge_tension_stiffness`), else the classic structural/shear/bend spring grid
    of :func:`edge_tension_stiffness` with the config's stiffnesses per spring.

    Args:
        fabric: the cloth model (default: the default :class:`FabricConfig`).

    Returns:
        The range; ``maximum`` and ``nominal`` are the stiffer edge with the sheet folded in
        two (two layers in parallel), ``minimum`` the softer edge, single layer.
    """
    fabric = fabric or FabricConfig()
    try:
        kx = sim_edge_tension_stiffness(fabric, "x")
        ky = sim_edge_tension_stiffness(fabric, "y")
    except (ImportError, AttributeError):
        args = (tuple(fabric.size), tuple(fabric.resolution), fabric.stretch_stiffness,
                fabric.shear_stiffness, fabric.bend_stiffness)
        kx = edge_tension_stiffness(*args, along="x")
        ky = edge_tension_stiffness(*args, along="y")
    lo, hi = min(kx, ky), 2.0 * max(kx, ky)
    return ClothStiffnessRange(edge_x=kx, edge_y=ky, minimum=lo, maximum=hi, nominal=hi)


def sim_carry_stiffness(scenario, lift: float = 0.15, progress: float = 0.5,
                        step: float = 0.01, settle: float = 3.0) -> np.ndarray:
    """Force on the robot's corner per metre it moves along the fold axis, from the simulated
    cloth alone (:class:`~drake_fold.sim.cloth.fabric.Fabric` driven by scripted grasps) [N/m].

    Fold 1 along the cloth's y edge: both corners of the far edge (x = centre + size/2) are
    carried along the operator's fold path (``lift`` [m]) to ``progress`` of the fold and held
    for ``settle`` [s]; then the robot's corner is moved ``±step`` [m] along the fold axis
    (−W x) and held ``settle`` again. Returns ``(F(+step) − F(−step)) / (2 step)``, the
    attachment force on the robot's corner (3, W) per metre. The edge stays at its rest length,
    so this is the carry stiffness without pretension.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from drake_fold.sim.cloth.fabric import fabric_from_scenario
    from drake_fold.sim.cloth.script import GraspPlan, ScriptedGrasps, hold
    from drake_fold.sim.operator.core import fold_path, min_jerk

    inset = 0.008  # pinch point inside the corner [m]
    z = scenario.cell.table_top_height + 0.5 * scenario.fabric.thickness
    cx, _ = scenario.cell.fabric_center_xy
    sx, sy = scenario.fabric.size
    t_up, t_move = 3.0, 0.2

    def plan(y: float, delta: float) -> GraspPlan:
        a = np.array([cx + sx / 2 - inset, y, z])
        d = np.array([cx - sx / 2 + inset, y, z + 0.01])
        mid = fold_path(a, d, progress, lift, 0.0)
        moved = mid + np.array([-delta, 0.0, 0.0])
        t1 = 0.5 + t_up + settle
        return GraspPlan(segments=[
            (0.0, 0.5, hold(a)),
            (0.5, 0.5 + t_up, lambda s: fold_path(a, d, float(min_jerk(s)) * progress, lift,
                                                  0.0)),
            (0.5 + t_up, t1, hold(mid)),
            (t1, t1 + t_move, lambda s: mid + (moved - mid) * float(min_jerk(s))),
            (t1 + t_move, t1 + t_move + settle, hold(moved))], closed=[(0.3, 1e3)])

    forces = []
    for delta in (step, -step):
        b = DiagramBuilder()
        fabric = b.AddSystem(fabric_from_scenario(scenario))
        grasps = b.AddSystem(ScriptedGrasps([plan(-sy / 2 + inset, delta),
                                             plan(sy / 2 - inset, 0.0)]))
        b.Connect(grasps.points_port, fabric.grasp_points_port)
        b.Connect(grasps.closed_port, fabric.grasp_closed_port)
        sim = Simulator(b.Build())
        sim.AdvanceTo(0.5 + t_up + 2.0 * settle + t_move)
        ctx = fabric.GetMyContextFromRoot(sim.get_context())
        forces.append(np.array(fabric.attachment_forces_port.Eval(ctx)[:3]))
    return (forces[0] - forces[1]) / (2.0 * step)


@dataclasses.dataclass(frozen=True)
class CarryOperatingPoint:
    """The held edge while the robot's corner trails the person's along the fold axis.

    Attributes:
        stiffness: force on the robot's corner along the fold axis per metre of extra trail
            ``dF/dδ`` [N/m].
        trail: how far the robot's corner trails the person's along the fold axis, δ [m].
        tension: the edge tension T [N].
    """

    stiffness: float
    trail: float
    tension: float


def carry_stiffness(edge_stiffness: float, edge_length: float, force: float
                    ) -> CarryOperatingPoint:
    """The fold-axis stiffness of a held edge that pulls the robot's corner with ``force`` [N].

    The two held corners sit ``L₀ = edge_length`` apart across the fold axis; the robot's
    corner trails the person's by ``δ`` along it, so the edge (a spring of ``edge_stiffness``
    ``k`` [N/m], taut beyond ``L₀``) is ``ℓ = √(δ² + L₀²)`` long and pulls with
    ``T = k (ℓ − L₀)``. Its fold-axis part ``F(δ) = T δ / ℓ`` balances ``force`` at the operating
    trail ``δ₀``, and about it

    ``dF/dδ = k (δ/ℓ)² + (T/ℓ) (L₀/ℓ)²``

    (the stretch seen along the fold axis, plus the tension's geometric stiffness). A force
    ≤ 0 leaves the edge slack: stiffness 0.
    """
    k, L0, f = float(edge_stiffness), float(edge_length), float(force)
    if not (k > 0.0 and L0 > 0.0):
        raise ValueError(f"edge stiffness and length must be > 0, got {k}, {L0}")
    if not f > 0.0:
        return CarryOperatingPoint(0.0, 0.0, 0.0)

    def pull(d: float) -> float:
        ell = math.hypot(d, L0)
        return k * (ell - L0) * d / ell

    lo, hi = 0.0, L0
    while pull(hi) < f:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if pull(mid) < f else (lo, mid)
    d = 0.5 * (lo + hi)
    ell = math.hypot(d, L0)
    tension = k * (ell - L0)
    return CarryOperatingPoint(k * (d / ell) ** 2 + tension / ell * (L0 / ell) ** 2, d, tension)
