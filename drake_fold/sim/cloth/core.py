"""Pure numpy cloth solver: projective dynamics with table contact, layer separation, grasps.

One step of size h minimises the implicit-Euler objective (Bouaziz et al. 2014, "Projective
Dynamics")::

    1/(2h²) |x − y|²_M + Σ_springs k/2 |(x_b − x_a) − p_e|² + ½ xᵀ Q x
        + 1/(2h) (x − x_n)ᵀ C (x − x_n) + Σ_held (k_g/2 |x_i − g_i|² + c_g/(2h) |x_i − x_n,i − h ġ_i|²)

with y = x_n + h v_n + h² g. The local step projects every stretch/shear spring onto its rest
length (p_e), the global step solves one constant SPD system (the same matrix for x, y and z;
refactored only when the set of held particles changes). Bending is the quadratic
(isometric, flat-rest) energy on second differences along grid lines, so it lives entirely in
the constant matrix Q. After the solve, table contact with Coulomb friction and the vertical
separation of stacked layers are enforced as position projections (PBD style), and the
velocity is (x − x_n) / h. See ``docs/cloth_model.md``.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from drake_fold.numerics.compiled import as_f64
from drake_fold.sim.cloth.contact import separate_layers, table_contact
from drake_fold.sim.cloth.geometry import ClothGrid
from drake_fold.sim.cloth.kernels import (
    banded_cholesky_factor,
    spring_energy_change,
    spring_projection_solve,
)

GRAVITY = np.array([0.0, 0.0, -9.81])

#: Safety clamp of particle speeds [m/s] (far above anything a fold produces).
MAX_SPEED = 5.0

#: A particle whose layer push raises its springs' energy by more than this [J] is not pushed
#: (a push of a layer lying on another changes it by < 1e-5 J; a tangle's by ~1e-2 J).
PUSH_ENERGY_LIMIT = 1e-4


@dataclasses.dataclass(frozen=True)
class ClothParams:
    """Physical parameters of the solver (SI units; see ``FabricConfig`` for meanings)."""

    thickness: float
    stretch_stiffness: float
    shear_stiffness: float
    bend_rigidity: float
    damping: float
    air_drag: float
    friction: float
    self_friction: float
    grasp_stiffness: float
    grasp_damping: float
    table_height: float
    table_lo_xy: tuple[float, float]
    table_hi_xy: tuple[float, float]
    iterations: int


@dataclasses.dataclass
class Attachments:
    """Held particles for one step (H entries; a particle may appear in several grasps).

    Attributes:
        index: (H,) particle indices.
        target: (H, 3) positions the particles are pulled to [m].
        target_velocity: (H, 3) velocities of those targets [m/s].
        grasp: (H,) grasp index k of each entry.
    """

    index: np.ndarray
    target: np.ndarray
    target_velocity: np.ndarray
    grasp: np.ndarray

    @staticmethod
    def empty() -> Attachments:
        return Attachments(np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, int))


def _edge_matrix(edges: np.ndarray, n: int) -> sp.csr_matrix:
    """(E, N) matrix with +1 at edge end b and −1 at edge start a."""
    e = len(edges)
    rows = np.repeat(np.arange(e), 2)
    cols = edges[:, [1, 0]].ravel()
    vals = np.tile([1.0, -1.0], e)
    return sp.csr_matrix((vals, (rows, cols)), shape=(e, n))


class ClothSolver:
    """Implicit cloth stepper for one grid and parameter set (immutable after construction).

    The only cache is a memo of the matrix factorisation per set of held particles, a pure
    function of its key.
    """

    def __init__(self, grid: ClothGrid, params: ClothParams, h: float):
        if not h > 0:
            raise ValueError(f"step must be > 0, got {h}")
        self.grid, self.params, self.h = grid, params, float(h)
        n = grid.num_particles
        edges = np.concatenate([grid.stretch_edges, grid.shear_edges])
        self.rest = np.concatenate([grid.stretch_rest, grid.shear_rest])
        w = np.concatenate([grid.stretch_weight * params.stretch_stiffness,
                            grid.shear_weight * params.shear_stiffness])
        keep = w > 0
        edges, self.rest, w = edges[keep], self.rest[keep], w[keep]
        self.edges, self.w = np.ascontiguousarray(edges, np.int64), w
        Le = _edge_matrix(edges, n)
        K = Le.T @ sp.diags(w) @ Le
        S = grid.bend_stencils
        nb = len(S)
        D2 = sp.csr_matrix((np.tile([1.0, -2.0, 1.0], nb),
                            (np.repeat(np.arange(nb), 3), S.ravel())), shape=(nb, n))
        Q = D2.T @ sp.diags(grid.bend_weight * params.bend_rigidity) @ D2
        Ls = _edge_matrix(grid.stretch_edges, n)
        self.C = (Ls.T @ Ls * params.damping).tocsr()
        m = grid.masses
        self.mass_term = m / h**2 + params.air_drag * m / h
        self.drag_term = params.air_drag * m / h
        self.A0 = (sp.diags(self.mass_term) + K + Q + self.C / h).tocsc()
        self.k_att = params.grasp_stiffness + params.grasp_damping / h
        # Reverse Cuthill-McKee order: the factor's band is ~2 x the shorter grid side wide.
        self.order = reverse_cuthill_mckee(self.A0.tocsr(), symmetric_mode=True).astype(np.int64)
        rank = np.empty_like(self.order)
        rank[self.order] = np.arange(n)
        rows, cols = self.A0.nonzero()
        self.bandwidth = int(np.max(np.abs(rank[rows] - rank[cols]), initial=0))
        self._factor = lru_cache(maxsize=64)(self._make_factor)

    def _make_factor(self, held: tuple[int, ...]) -> np.ndarray:
        """Upper band Cholesky factor of A0 + k_att·diag(held) in the order ``self.order``,
        (N, bw + 1): LAPACK's band storage transposed (see ``banded_cholesky_solve_into``)."""
        diag = np.zeros(self.grid.num_particles)
        np.add.at(diag, np.asarray(held, int), self.k_att)
        A = (self.A0 + sp.diags(diag)).tocsr()[self.order][:, self.order].tocoo()
        bw = self.bandwidth
        band = np.zeros((A.shape[0], bw + 1))
        upper = A.col >= A.row
        band[A.col[upper], bw + A.row[upper] - A.col[upper]] = A.data[upper]
        return banded_cholesky_factor(band)

    def step(self, x_n: np.ndarray, v_n: np.ndarray, att: Attachments
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance one step.

        Args:
            x_n, v_n: (N, 3) positions [m] and velocities [m/s].
            att: held particles and their targets at the end of the step.

        Returns:
            x, v: (N, 3) new positions and velocities; f: (H, 3) force each held particle
            exerts on its grasp point [N] (spring-damper force, pulling the grasp towards
            the particle).
        """
        p, h = self.params, self.h
        x_n, v_n = as_f64(x_n), as_f64(v_n)
        y = x_n + h * v_n + h * h * GRAVITY
        b0 = (self.grid.masses / h**2)[:, None] * y + self.drag_term[:, None] * x_n \
            + (self.C @ x_n) / h
        if len(att.index):
            rhs_att = p.grasp_stiffness * att.target + (p.grasp_damping / h) * (
                x_n[att.index] + h * att.target_velocity)
            np.add.at(b0, att.index, rhs_att)
        factor = self._factor(tuple(sorted(int(i) for i in att.index)))
        x = np.empty_like(y)
        spring_projection_solve(y, b0, self.edges, self.rest, self.w, factor, self.order,
                                p.iterations, x)
        v_free = (x - x_n) / h
        x, hit_first = table_contact(x, x_n, p.table_height, p.thickness, p.table_lo_xy,
                                     p.table_hi_xy, p.friction)
        group = np.full(self.grid.num_particles, -1)
        group[att.index] = att.grasp
        v_support = (x - x_n) / h
        v_support[hit_first, 2] = 0.0
        x_sep, v_layers, load = separate_layers(self.grid, x, x_n, v_free, p.thickness,
                                                p.self_friction, group, v_support=v_support)
        # Layer pushes that stretch the cloth (a tangle fighting its springs) are undone: they
        # would pump energy into the cloth step after step.
        de = spring_energy_change(x, x_sep, self.edges, self.rest, self.w)
        keep = de <= PUSH_ENERGY_LIMIT
        x = np.where(keep[:, None], x_sep, x)
        v_layers[~keep, 2] = v_support[~keep, 2]
        load = np.where(keep, load, 0.0)
        # Friction with the table of particles under other layers also carries their weight.
        x, on_table = table_contact(x, x_n, p.table_height, p.thickness, p.table_lo_xy,
                                    p.table_hi_xy, p.friction, extra_normal=load)
        # Velocities: tangential from the projected positions (friction), normal from the
        # inelastic layer contact; contacts with the table stop the particle vertically.
        v = (x - x_n) / h
        v[:, 2] = v_layers[:, 2]
        v[on_table | hit_first, 2] = 0.0
        speed = np.sqrt(np.einsum("ij,ij->i", v, v))
        v *= np.minimum(1.0, MAX_SPEED / np.maximum(speed, 1e-12))[:, None]
        f = np.zeros((len(att.index), 3))
        if len(att.index):
            f = p.grasp_stiffness * (x[att.index] - att.target) + p.grasp_damping * (
                v[att.index] - att.target_velocity)
        return x, v, f


def select_held(grid: ClothGrid, x: np.ndarray, p_grasp: np.ndarray, radius: float,
                max_layers: int) -> np.ndarray:
    """Particles a closing grasp at ``p_grasp`` holds: the nearest within ``radius``, then the
    nearest of each other stacked layer (grid distance ≥ 3 from all chosen, within radius).

    Returns:
        (≤ max_layers,) particle indices, nearest first; empty if none is within reach.
    """
    dist = np.linalg.norm(x - p_grasp, axis=1)
    chosen: list[int] = []
    for i in np.argsort(dist):
        if dist[i] > radius or len(chosen) >= max_layers:
            break
        if all(np.max(np.abs(grid.grid_ij[i] - grid.grid_ij[c])) >= 3 for c in chosen):
            chosen.append(int(i))
    return np.array(chosen, dtype=int)


def cloth_summary(grid: ClothGrid, x: np.ndarray, v: np.ndarray, table_height: float,
                  table_lo_xy: tuple[float, float], table_hi_xy: tuple[float, float]
                  ) -> np.ndarray:
    """Ground-truth summary ``[max_penetration, max_strain, kinetic_energy, max_speed,
    max_height]``.

    max_penetration: deepest particle below the table top (particles over the table) [m], ≥ 0;
    max_strain: largest relative stretch of a stretch spring [-] (negative if all compressed);
    kinetic_energy [J]; max_speed [m/s]; max_height: highest particle above the table top [m].
    """
    over = ((x[:, 0] >= table_lo_xy[0]) & (x[:, 0] <= table_hi_xy[0])
            & (x[:, 1] >= table_lo_xy[1]) & (x[:, 1] <= table_hi_xy[1]))
    pen = float(np.max(np.where(over, table_height - x[:, 2], 0.0), initial=0.0))
    e = grid.stretch_edges
    strain = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1) / grid.stretch_rest - 1.0
    speed2 = np.sum(v * v, axis=1)
    ke = 0.5 * float(grid.masses @ speed2)
    return np.array([max(pen, 0.0), float(strain.max()), ke, float(np.sqrt(speed2.max())),
                     float(x[:, 2].max() - table_height)])
