"""Geometry of the rectangular cloth grid: particles, springs, bending stencils, triangles.

Everything here is pure numpy and depends only on the grid size, so it is computed once per
cloth. Particle ``p = i * ny + j`` sits at grid cell ``(i, j)``: ``i`` along the cloth's x
(``nx`` particles over ``size[0]``), ``j`` along its y (``ny`` particles over ``size[1]``).

Corner labels follow the project convention (see ``docs/cloth_model.md``): seen from the
sensor, the two corners lowest in the image are the "bottom" ones; of each pair the one with
the smaller camera-frame x (the sensor's right, since Kinect C has X to the sensor's left) is
the right one. Order ``[BR, BL, TL, TR]``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from drake_fold.numerics.compiled import as_f64
from drake_fold.sim.cloth.kernels import vertex_normals_into

#: Names of the corner order used everywhere.
CORNER_NAMES = ("BR", "BL", "TL", "TR")


@dataclasses.dataclass(frozen=True)
class ClothGrid:
    """Rest geometry and connectivity of an ``nx × ny`` particle grid.

    Attributes:
        nx, ny: particles along the cloth x and y [-].
        dx, dy: rest spacing along x and y [m].
        rest_xy: (N, 2) rest positions in the cloth frame, centred at the origin [m].
        masses: (N,) lumped particle masses [kg].
        stretch_edges, shear_edges: (E, 2) particle index pairs.
        stretch_rest, shear_rest: (E,) rest lengths [m].
        stretch_weight, shear_weight: (E,) per-spring stiffness factors [-] (multiply by the
            membrane stiffness [N/m] to get the spring stiffness [N/m]).
        bend_stencils: (B, 3) particle triples (a, b, c) along grid lines, b in the middle.
        bend_weight: (B,) factor [1/m²] such that k = rigidity [N·m] · factor [N/m].
        triangles: (T, 3) counter-clockwise triangles (normal along cloth +z).
        grid_ij: (N, 2) integer grid coordinates.
    """

    nx: int
    ny: int
    dx: float
    dy: float
    rest_xy: np.ndarray
    masses: np.ndarray
    stretch_edges: np.ndarray
    stretch_rest: np.ndarray
    stretch_weight: np.ndarray
    shear_edges: np.ndarray
    shear_rest: np.ndarray
    shear_weight: np.ndarray
    bend_stencils: np.ndarray
    bend_weight: np.ndarray
    triangles: np.ndarray
    grid_ij: np.ndarray

    @property
    def num_particles(self) -> int:
        return self.nx * self.ny

    def index(self, i: int, j: int) -> int:
        """Particle index of grid cell (i, j)."""
        return i * self.ny + j

    def grid_corner_indices(self) -> np.ndarray:
        """Particle indices of the corners at grid (0,0), (0,ny-1), (nx-1,ny-1), (nx-1,0)."""
        return np.array([self.index(0, 0), self.index(0, self.ny - 1),
                         self.index(self.nx - 1, self.ny - 1), self.index(self.nx - 1, 0)])


def make_cloth_grid(size: tuple[float, float], resolution: tuple[int, int],
                    areal_density: float) -> ClothGrid:
    """Build the rest geometry of a rectangular cloth.

    Args:
        size: cloth extent along its x and y [m].
        resolution: particles along x and y (each ≥ 3) [-].
        areal_density: mass per area [kg/m²].

    Raises:
        ValueError: non-positive size/density or fewer than 3 particles along a side.
    """
    sx, sy = float(size[0]), float(size[1])
    nx, ny = int(resolution[0]), int(resolution[1])
    if nx < 3 or ny < 3:
        raise ValueError(f"resolution must be at least 3 x 3, got {nx} x {ny}")
    if not (sx > 0 and sy > 0 and areal_density > 0):
        raise ValueError(f"size and areal_density must be > 0, got {size}, {areal_density}")
    dx, dy = sx / (nx - 1), sy / (ny - 1)
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    grid_ij = np.stack([ii.ravel(), jj.ravel()], axis=1)
    rest_xy = np.stack([ii.ravel() * dx - sx / 2, jj.ravel() * dy - sy / 2], axis=1)
    wx = np.where((ii == 0) | (ii == nx - 1), 0.5, 1.0)
    wy = np.where((jj == 0) | (jj == ny - 1), 0.5, 1.0)
    masses = (areal_density * dx * dy * wx * wy).ravel()

    idx = (ii * ny + jj)
    ex = np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], axis=1)
    ey = np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], axis=1)
    # Membrane stiffness E [N/m] → spring k = E · (width it represents) / length. Edge
    # springs represent half a width.
    wx_edge = np.where((jj[:-1, :] == 0) | (jj[:-1, :] == ny - 1), 0.5, 1.0).ravel()
    wy_edge = np.where((ii[:, :-1] == 0) | (ii[:, :-1] == nx - 1), 0.5, 1.0).ravel()
    stretch_edges = np.concatenate([ex, ey])
    stretch_rest = np.concatenate([np.full(len(ex), dx), np.full(len(ey), dy)])
    stretch_weight = np.concatenate([wx_edge * dy / dx, wy_edge * dx / dy])

    d1 = np.stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel()], axis=1)
    d2 = np.stack([idx[1:, :-1].ravel(), idx[:-1, 1:].ravel()], axis=1)
    shear_edges = np.concatenate([d1, d2])
    diag = float(np.hypot(dx, dy))
    shear_rest = np.full(len(shear_edges), diag)
    # Two diagonals share one cell: each carries half of the cell's shear resistance.
    shear_weight = np.full(len(shear_edges), 0.5 * dx * dy / diag**2)

    bx = np.stack([idx[:-2, :].ravel(), idx[1:-1, :].ravel(), idx[2:, :].ravel()], axis=1)
    by = np.stack([idx[:, :-2].ravel(), idx[:, 1:-1].ravel(), idx[:, 2:].ravel()], axis=1)
    bend_stencils = np.concatenate([bx, by])
    # Discrete curvature κ ≈ |x_a − 2 x_b + x_c| / h²; energy B/2 κ² · (h · w) per stencil.
    bend_weight = np.concatenate([np.full(len(bx), dy / dx**3), np.full(len(by), dx / dy**3)])

    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    triangles = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int32)
    return ClothGrid(nx, ny, dx, dy, rest_xy, masses, stretch_edges, stretch_rest,
                     stretch_weight, shear_edges, shear_rest, shear_weight, bend_stencils,
                     bend_weight, triangles, grid_ij)


def rest_positions_world(grid: ClothGrid, X_W_cloth: RigidTransform, lift: float) -> np.ndarray:
    """(N, 3) world positions of the flat cloth, raised by ``lift`` along the cloth z [m]."""
    p_cloth = np.column_stack([grid.rest_xy, np.full(grid.num_particles, lift)])
    return (X_W_cloth.rotation().matrix() @ p_cloth.T).T + X_W_cloth.translation()


def default_kinect_pose(position: tuple[float, float, float] = (0.635, 0.0, 1.5),
                        rpy_deg: tuple[float, float, float] = (180.0, 0.0, 90.0)
                        ) -> RigidTransform:
    """X_WC of the Kinect camera frame C from a position [m] and roll-pitch-yaw [deg]."""
    return RigidTransform(RollPitchYaw(np.deg2rad(rpy_deg)), np.asarray(position, float))


def label_corners(p_W_corners: np.ndarray, X_WC: RigidTransform) -> np.ndarray:
    """Order four corner points as ``[BR, BL, TL, TR]`` seen from a camera.

    Args:
        p_W_corners: (4, 3) corner positions in W [m], any order.
        X_WC: pose of the Kinect camera frame C (X to the sensor's left, Y up, Z out).

    Returns:
        (4,) permutation ``perm`` such that ``p_W_corners[perm]`` is ``[BR, BL, TL, TR]``.

    Raises:
        ValueError: a corner is behind the camera.
    """
    p_W = np.asarray(p_W_corners, float).reshape(4, 3)
    p_C = (X_WC.inverse().rotation().matrix() @ p_W.T).T + X_WC.inverse().translation()
    if np.any(p_C[:, 2] <= 0):
        raise ValueError("a corner is behind the camera (C z <= 0)")
    # Image-up is C +Y: sort by the projective height Y/Z; the two lowest are the bottom.
    height = p_C[:, 1] / p_C[:, 2]
    order = np.argsort(height, kind="stable")
    bottom, top = order[:2], order[2:]
    br, bl = bottom[np.argsort(p_C[bottom, 0], kind="stable")]
    tr, tl = top[np.argsort(p_C[top, 0], kind="stable")]
    return np.array([br, bl, tl, tr])


def slab_tet_mesh(grid: ClothGrid, thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """A two-layer tetrahedral slab over the grid, for a deformable render geometry.

    Vertex ``p`` (bottom layer) and ``N + p`` (top layer) sit under and over particle ``p``.

    Returns:
        (2N, 3) rest vertices in the cloth frame [m] and (6·(nx−1)·(ny−1), 4) tetrahedra.
    """
    n = grid.num_particles
    h = 0.5 * thickness
    verts = np.vstack([np.column_stack([grid.rest_xy, np.full(n, -h)]),
                       np.column_stack([grid.rest_xy, np.full(n, h)])])
    ii, jj = np.meshgrid(np.arange(grid.nx - 1), np.arange(grid.ny - 1), indexing="ij")
    p00 = (ii * grid.ny + jj).ravel()
    c = [p00, p00 + grid.ny, p00 + grid.ny + 1, p00 + 1]
    c = c + [x + n for x in c]
    # Six tetrahedra around the cube diagonal c0–c6 (consistent positive orientation).
    tets = [np.stack([c[0], c[a], c[b], c[6]], 1)
            for a, b in ((1, 2), (2, 3), (3, 7), (7, 4), (4, 5), (5, 1))]
    return verts, np.concatenate(tets)


def tet_mesh_vtk_text(verts: np.ndarray, tets: np.ndarray) -> str:
    """Legacy-VTK ASCII text of a tetrahedral mesh (what Drake reads for a deformable Mesh)."""
    lines = ["# vtk DataFile Version 3.0", "drake_fold cloth", "ASCII",
             "DATASET UNSTRUCTURED_GRID", f"POINTS {len(verts)} double"]
    lines += [f"{x:.9g} {y:.9g} {z:.9g}" for x, y, z in verts]
    lines.append(f"CELLS {len(tets)} {5 * len(tets)}")
    lines += [f"4 {a} {b} {c} {d}" for a, b, c, d in tets]
    lines.append(f"CELL_TYPES {len(tets)}")
    lines += ["10"] * len(tets)
    return "\n".join(lines) + "\n"


def vertex_normals(grid: ClothGrid, x: np.ndarray) -> np.ndarray:
    """(N, 3) unit normals of the deformed cloth ``x`` (N, 3), along the cloth's +z side.

    Cross product of the grid-line tangents (central differences, one-sided at the border);
    (0, 0, 1) where that is degenerate.
    """
    out = np.empty((grid.num_particles, 3))
    vertex_normals_into(as_f64(x), grid.nx, grid.ny, out)
    return out


def slab_vertices(grid: ClothGrid, x: np.ndarray, thickness: float) -> np.ndarray:
    """(2N, 3) slab vertices for particle positions ``x`` (N, 3): ± thickness/2 along normals."""
    n = vertex_normals(grid, x) * (0.5 * thickness)
    return np.vstack([x - n, x + n])


def patch_poses(grid: ClothGrid, x: np.ndarray, stride: int) -> list[np.ndarray]:
    """4×4 poses of coarse cloth patches (one per ``stride × stride`` block of grid cells).

    Each pose has its origin at the mean of the block's four corner particles, x along the
    block's first edge and z along its normal (for animated boxes in a Meshcat recording).
    """
    poses = []
    for i0 in range(0, grid.nx - 1, stride):
        for j0 in range(0, grid.ny - 1, stride):
            i1, j1 = min(i0 + stride, grid.nx - 1), min(j0 + stride, grid.ny - 1)
            a, b = x[grid.index(i0, j0)], x[grid.index(i1, j0)]
            c, d = x[grid.index(i1, j1)], x[grid.index(i0, j1)]
            ex = (b - a) + (c - d)
            ey = (d - a) + (c - b)
            ez = np.cross(ex, ey)
            if np.linalg.norm(ez) < 1e-12 or np.linalg.norm(ex) < 1e-12:
                ex, ez = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
            ez = ez / np.linalg.norm(ez)
            ex = ex - ez * (ex @ ez)
            ex = ex / np.linalg.norm(ex)
            T = np.eye(4)
            T[:3, :3] = np.column_stack([ex, np.cross(ez, ex), ez])
            T[:3, 3] = 0.25 * (a + b + c + d)
            poses.append(T)
    return poses


def patch_sizes(grid: ClothGrid, stride: int) -> list[tuple[float, float]]:
    """Rest extents (along x, along y) [m] of the patches of :func:`patch_poses`."""
    sizes = []
    for i0 in range(0, grid.nx - 1, stride):
        for j0 in range(0, grid.ny - 1, stride):
            i1, j1 = min(i0 + stride, grid.nx - 1), min(j0 + stride, grid.ny - 1)
            sizes.append(((i1 - i0) * grid.dx, (j1 - j0) * grid.dy))
    return sizes
