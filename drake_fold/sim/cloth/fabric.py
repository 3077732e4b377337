"""The cloth as a Drake LeafSystem (thin shell over :mod:`drake_fold.sim.cloth.core`).

Ports (K = number of grasps, default 2: 0 = robot gripper pinch point, 1 = operator hand;
N = number of particles):

inputs
    ``grasp_points`` (3K, W, m), ``grasp_closed`` (K, > 0.5 = closed), ``body_poses``
    (abstract ``list[RigidTransform]``, the plant's body poses; needed only for
    ``gripper_spatial_forces``). An unconnected grasp input means "all grasps open"; a
    non-finite grasp point opens that grasp.
outputs
    ``particles`` (3N, W, m), ``corners`` (12: [BR, BL, TL, TR] original corner particles, W, m),
    ``attachment_forces`` (3K: force the cloth exerts on each grasp point, W, N),
    ``grasp_held`` (K: index of the nearest held particle, −1 if none),
    ``gripper_spatial_forces`` (abstract ``list[ExternallyAppliedSpatialForce_[float]]``),
    ``truth_summary`` (5, see :func:`~drake_fold.sim.cloth.core.cloth_summary`),
    ``geometry_configuration`` (abstract ``GeometryConfigurationVector`` for SceneGraph).

State: discrete groups (x, v, grasp memory, held particles, held offsets, forces), advanced by
a periodic discrete update every ``FabricConfig.update_period`` with ``substeps`` solver steps.
"""

from __future__ import annotations

import logging

import numpy as np
from pydrake.common import MemoryFile
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    GeometryConfigurationVector,
    GeometryInstance,
    IllustrationProperties,
    InMemoryMesh,
    Mesh,
    PerceptionProperties,
    RenderLabel,
    Rgba,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem
from scipy.spatial import cKDTree

from drake_fold.config.fabric import FabricConfig
from drake_fold.sim.cloth.core import Attachments, ClothParams, ClothSolver, cloth_summary
from drake_fold.sim.cloth.geometry import (
    default_kinect_pose,
    label_corners,
    make_cloth_grid,
    rest_positions_world,
    slab_tet_mesh,
    slab_vertices,
    tet_mesh_vtk_text,
)
from drake_fold.sim.cloth.grasp import (
    GraspMemory,
    attachments_for_step,
    slip_offsets,
    update_held,
)

_log = logging.getLogger(__name__)

#: A free update that moves no particle more than this [m] puts the cloth to sleep.
SLEEP_TOLERANCE = 1e-9

#: Names of the truth_summary entries, in order.
TRUTH_SUMMARY_NAMES = ("max_penetration", "max_strain", "kinetic_energy", "max_speed",
                       "max_height")


class Fabric(LeafSystem):
    """Cloth lying on a table, with K grasp attachments (see module docstring for ports).

    Args:
        config: cloth parameters.
        X_W_cloth: pose of the cloth centre on the table top (z = table top), yaw only.
        table_height: table top z in W [m].
        table_half_extents: (hx, hy) half size of the table top along W x, y [m].
        table_center_xy: table top centre in W [m].
        gripper_body_index: plant body that receives grasp 0's force, or None.
        num_grasps: K (≥ 1).
        X_WC_label: camera (Kinect C frame) from which corners are labelled; default: the
            default overhead Kinect pose.
    """

    def __init__(self, config: FabricConfig, X_W_cloth: RigidTransform, table_height: float,
                 table_half_extents: tuple[float, float],
                 table_center_xy: tuple[float, float] = (0.72, 0.0),
                 gripper_body_index: BodyIndex | None = None, num_grasps: int = 2,
                 X_WC_label: RigidTransform | None = None):
        super().__init__()
        if num_grasps < 1:
            raise ValueError(f"num_grasps must be >= 1, got {num_grasps}")
        self.config = config
        self.grid = make_cloth_grid(config.size, config.resolution, config.areal_density)
        cx, cy = float(table_center_xy[0]), float(table_center_xy[1])
        hx, hy = float(table_half_extents[0]), float(table_half_extents[1])
        self.table_height = float(table_height)
        self.table_lo_xy, self.table_hi_xy = (cx - hx, cy - hy), (cx + hx, cy + hy)
        self.params = ClothParams(
            config.thickness, config.stretch_stiffness, config.shear_stiffness,
            config.bend_stiffness, config.damping, config.air_drag, config.friction,
            config.self_friction, config.grasp_stiffness, config.grasp_damping,
            self.table_height, self.table_lo_xy, self.table_hi_xy, config.iterations)
        self.period = float(config.update_period)
        self.solver = ClothSolver(self.grid, self.params, self.period / config.substeps)
        self.K = int(num_grasps)
        self.L = int(config.grasp_layers)
        self.gripper_body_index = gripper_body_index
        n = self.grid.num_particles
        self.x0 = rest_positions_world(self.grid, X_W_cloth, 0.5 * config.thickness)
        grid_corners = self.grid.grid_corner_indices()
        X_WC = X_WC_label if X_WC_label is not None else default_kinect_pose()
        self.corner_indices = grid_corners[label_corners(self.x0[grid_corners], X_WC)]
        self.geometry_id = None  # set once by register_cloth_geometry, before Build

        self._x = self.DeclareDiscreteState(self.x0.ravel())
        self._v = self.DeclareDiscreteState(3 * n)
        self._mem = self.DeclareDiscreteState(GraspMemory.initial(self.K).pack())
        self._held = self.DeclareDiscreteState(np.full(self.K * self.L, -1.0))
        self._offsets = self.DeclareDiscreteState(3 * self.K * self.L)
        self._forces = self.DeclareDiscreteState(6 * self.K)  # forces (3K), points (3K)
        self._asleep = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)

        self.grasp_points_port = self.DeclareVectorInputPort("grasp_points", 3 * self.K)
        self.grasp_closed_port = self.DeclareVectorInputPort("grasp_closed", self.K)
        self.body_poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        state = {self.xd_ticket()}
        self.particles_port = self.DeclareVectorOutputPort(
            "particles", 3 * n, self._calc_particles, prerequisites_of_calc=state)
        self.corners_port = self.DeclareVectorOutputPort(
            "corners", 12, self._calc_corners, prerequisites_of_calc=state)
        self.attachment_forces_port = self.DeclareVectorOutputPort(
            "attachment_forces", 3 * self.K, self._calc_forces, prerequisites_of_calc=state)
        self.grasp_held_port = self.DeclareVectorOutputPort(
            "grasp_held", self.K, self._calc_held, prerequisites_of_calc=state)
        self.gripper_spatial_forces_port = self.DeclareAbstractOutputPort(
            "gripper_spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce_[float]()]),
            self._calc_spatial_forces,
            prerequisites_of_calc={self.xd_ticket(),
                                   self.input_port_ticket(self.body_poses_port.get_index())})
        self.truth_summary_port = self.DeclareVectorOutputPort(
            "truth_summary", len(TRUTH_SUMMARY_NAMES), self._calc_summary,
            prerequisites_of_calc=state)
        self.geometry_configuration_port = self.DeclareAbstractOutputPort(
            "geometry_configuration", lambda: AbstractValue.Make(GeometryConfigurationVector()),
            self._calc_configuration, prerequisites_of_calc=state)

    # ---------------------------------------------------------------- state helpers
    def positions(self, context) -> np.ndarray:
        """(N, 3) particle positions in W [m] from this system's context."""
        return context.get_discrete_state(self._x).get_value().reshape(-1, 3)

    def velocities(self, context) -> np.ndarray:
        """(N, 3) particle velocities in W [m/s]."""
        return context.get_discrete_state(self._v).get_value().reshape(-1, 3)

    def set_positions(self, context, x: np.ndarray, v: np.ndarray | None = None) -> None:
        """Set the cloth state (e.g. a test's initial shape); x, v are (N, 3)."""
        context.SetDiscreteState(self._x, np.asarray(x, float).ravel())
        vv = np.zeros_like(x) if v is None else v
        context.SetDiscreteState(self._v, np.asarray(vv, float).ravel())
        context.SetDiscreteState(self._asleep, [0.0])

    def _read_grasps(self, context) -> tuple[np.ndarray, np.ndarray]:
        if self.grasp_points_port.HasValue(context):
            g = np.array(self.grasp_points_port.Eval(context), float).reshape(self.K, 3)
        else:
            g = np.full((self.K, 3), np.nan)
        if self.grasp_closed_port.HasValue(context):
            closed = np.array(self.grasp_closed_port.Eval(context), float) > 0.5
        else:
            closed = np.zeros(self.K, bool)
        return g, closed & np.all(np.isfinite(g), axis=1)

    # ---------------------------------------------------------------- update
    def _update(self, context, discrete_state) -> EventStatus:
        x = self.positions(context).copy()
        v = self.velocities(context).copy()
        mem = GraspMemory.unpack(context.get_discrete_state(self._mem).get_value(), self.K)
        held = context.get_discrete_state(self._held).get_value().reshape(self.K, self.L)
        offs = context.get_discrete_state(self._offsets).get_value().reshape(self.K, self.L, 3)
        g, closed = self._read_grasps(context)
        held, offs = update_held(self.grid, x, g, closed, mem.closed, held.astype(int), offs,
                                 self.config.grasp_radius, self.L)
        g_prev = np.where(mem.valid[:, None] & np.isfinite(g), mem.points, g)
        g_vel = np.where(np.isfinite(g), (g - g_prev) / self.period, 0.0)
        S = self.config.substeps
        f_sum = np.zeros((self.K, 3))
        x_start, v_start = x.copy(), v.copy()
        nothing_held = not np.any(held >= 0)
        # Sleeping (exact): a free step that moved nothing repeats itself until a grasp holds.
        asleep = nothing_held and context.get_discrete_state(self._asleep).get_value()[0] > 0.5
        for s in range(1, S + 1):
            if asleep:
                break
            g_s = g_prev + (s / S) * (g - g_prev)
            att = attachments_for_step(held, offs, g_s, g_vel)
            x, v, f = self.solver.step(x, v, att if len(att.index) else Attachments.empty())
            if len(att.index):
                np.add.at(f_sum, att.grasp, f)
                offs = slip_offsets(held, offs, x, g_s, self.config.grasp_stiffness,
                                    self.config.grasp_max_force)
        still = nothing_held and (asleep or (np.max(np.abs(x - x_start)) < SLEEP_TOLERANCE
                                             and np.max(np.abs(v)) < SLEEP_TOLERANCE / self.period))
        discrete_state.set_value(self._asleep, [1.0 if still else 0.0])
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
            _log.warning("cloth state became non-finite at t=%.3f s: kept the previous "
                         "positions and stopped the cloth", context.get_time())
            x, v, f_sum = x_start, np.zeros_like(v_start), np.zeros_like(f_sum) * S
        discrete_state.set_value(self._x, x.ravel())
        discrete_state.set_value(self._v, v.ravel())
        new_mem = GraspMemory(np.where(np.isfinite(g), g, 0.0), np.all(np.isfinite(g), axis=1),
                              closed)
        discrete_state.set_value(self._mem, new_mem.pack())
        discrete_state.set_value(self._held, held.astype(float).ravel())
        discrete_state.set_value(self._offsets, offs.ravel())
        points = np.where(np.isfinite(g), g, 0.0)
        discrete_state.set_value(self._forces, np.concatenate([(f_sum / S).ravel(),
                                                               points.ravel()]))
        return EventStatus.Succeeded()

    # ---------------------------------------------------------------- outputs
    def _calc_particles(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._x).get_value())

    def _calc_corners(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.positions(context)[self.corner_indices].ravel())

    def _force_state(self, context) -> tuple[np.ndarray, np.ndarray]:
        fp = context.get_discrete_state(self._forces).get_value()
        return fp[:3 * self.K].reshape(self.K, 3), fp[3 * self.K:].reshape(self.K, 3)

    def _calc_forces(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._force_state(context)[0].ravel())

    def _calc_held(self, context, output: BasicVector) -> None:
        held = context.get_discrete_state(self._held).get_value().reshape(self.K, self.L)
        output.SetFromVector(held[:, 0])

    def _calc_spatial_forces(self, context, output) -> None:
        forces: list = []
        held = context.get_discrete_state(self._held).get_value().reshape(self.K, self.L)
        if self.gripper_body_index is not None and held[0, 0] >= 0:
            if not self.body_poses_port.HasValue(context):
                raise RuntimeError("Fabric.body_poses must be connected to the plant's "
                                   "body_poses output when gripper_body_index is given")
            f, points = self._force_state(context)
            X_WB = self.body_poses_port.Eval(context)[int(self.gripper_body_index)]
            efs = ExternallyAppliedSpatialForce_[float]()
            efs.body_index = self.gripper_body_index
            efs.p_BoBq_B = X_WB.inverse() @ points[0]
            efs.F_Bq_W = SpatialForce(np.zeros(3), f[0])
            forces.append(efs)
        output.set_value(forces)

    def _calc_summary(self, context, output: BasicVector) -> None:
        output.SetFromVector(cloth_summary(self.grid, self.positions(context),
                                           self.velocities(context), self.table_height,
                                           self.table_lo_xy, self.table_hi_xy))

    def _calc_configuration(self, context, output) -> None:
        cfg = GeometryConfigurationVector()
        if self.geometry_id is not None:
            q = slab_vertices(self.grid, self.positions(context), self.config.thickness)
            cfg.set_value(self.geometry_id, q[self._vertex_order].ravel())
        output.set_value(cfg)

    def set_render_geometry(self, geometry_id, vertex_order: np.ndarray) -> None:
        """Record the registered deformable geometry (called by register_cloth_geometry)."""
        self.geometry_id = geometry_id
        self._vertex_order = np.asarray(vertex_order, int)


#: Denim-like blue of the rendered cloth (RGBA).
CLOTH_RGBA = (0.16, 0.27, 0.55, 1.0)
#: Render label of the cloth in label images.
CLOTH_RENDER_LABEL = 77


def register_cloth_geometry(fabric: Fabric, scene_graph, illustration: bool = False,
                            rgba: tuple[float, float, float, float] = CLOTH_RGBA):
    """Register the cloth as a deformable render geometry that follows the particles.

    A two-layer tetrahedral slab (the cloth's thickness) is registered with
    ``SceneGraph.RegisterDeformableGeometry``; the fabric's ``geometry_configuration`` output
    gives its vertices every time SceneGraph is queried, so cameras (RenderEngineVtk) see the
    cloth in its current shape. Connect ``fabric.geometry_configuration_port`` to
    ``scene_graph.get_source_configuration_port(source_id)`` (``add_fabric`` does).

    Args:
        fabric: the cloth system (not yet in a built diagram).
        scene_graph: the SceneGraph of the diagram.
        illustration: also give it the illustration role (Meshcat via MeshcatVisualizer).
        rgba: diffuse colour.

    Returns:
        The SourceId of the cloth's geometry source.
    """
    verts, tets = slab_tet_mesh(fabric.grid, fabric.config.thickness)
    verts_W = slab_vertices(fabric.grid, fabric.x0, fabric.config.thickness)
    text = tet_mesh_vtk_text(verts_W, tets)
    mesh = Mesh(InMemoryMesh(mesh_file=MemoryFile(text, ".vtk", "drake_fold_cloth.vtk")))
    source_id = scene_graph.RegisterSource("drake_fold_cloth")
    instance = GeometryInstance(RigidTransform(), mesh, "cloth")
    perception = PerceptionProperties()
    perception.AddProperty("phong", "diffuse", Rgba(*rgba))
    perception.AddProperty("label", "id", RenderLabel(CLOTH_RENDER_LABEL))
    instance.set_perception_properties(perception)
    if illustration:
        props = IllustrationProperties()
        props.AddProperty("phong", "diffuse", Rgba(*rgba))
        instance.set_illustration_properties(props)
    gid = scene_graph.RegisterDeformableGeometry(source_id, scene_graph.world_frame_id(),
                                                 instance, max(fabric.grid.dx, fabric.grid.dy))
    ref = scene_graph.model_inspector().GetReferenceMesh(gid)
    ref_v = np.array([ref.vertex(i) for i in range(ref.num_vertices())])
    dist, order = cKDTree(verts_W).query(ref_v)
    if len(ref_v) != len(verts_W) or np.max(dist) > 1e-6:
        raise RuntimeError("the registered cloth mesh does not match the generated slab")
    fabric.set_render_geometry(gid, order)
    return source_id


def fabric_from_scenario(scenario, gripper_body_index: BodyIndex | None = None) -> Fabric:
    """A Fabric placed as the Scenario's cell says (table, cloth pose, Kinect pose)."""
    cell = scenario.cell
    X_W_cloth = RigidTransform(RollPitchYaw(0.0, 0.0, np.deg2rad(cell.fabric_yaw_deg)),
                               [cell.fabric_center_xy[0], cell.fabric_center_xy[1],
                                cell.table_top_height])
    return Fabric(scenario.fabric, X_W_cloth, cell.table_top_height,
                  (0.5 * cell.table_size[0], 0.5 * cell.table_size[1]),
                  tuple(cell.table_center_xy), gripper_body_index,
                  X_WC_label=default_kinect_pose(tuple(cell.kinect_position),
                                                 tuple(cell.kinect_rpy_deg)))


def add_fabric(builder, plant, scene_graph, scenario, gripper_body_name: str | None) -> Fabric:
    """Add the cloth to a diagram: system, plant force coupling, render geometry.

    Connects ``gripper_spatial_forces`` to ``plant.get_applied_spatial_force_input_port()`` and
    ``plant.get_body_poses_output_port()`` to ``body_poses`` when the plant has a body named
    ``gripper_body_name``; registers the deformable render geometry (perception role) and
    connects ``geometry_configuration`` to SceneGraph. The grasp inputs are left for the caller.

    Args:
        builder: DiagramBuilder; plant: MultibodyPlant (finalized) or None;
        scene_graph: SceneGraph or None (no render geometry); scenario: Scenario;
        gripper_body_name: plant body that receives grasp 0's force, or None.
    """
    body_index = None
    if plant is not None and gripper_body_name and plant.HasBodyNamed(gripper_body_name):
        body_index = plant.GetBodyByName(gripper_body_name).index()
    elif gripper_body_name:
        _log.warning("plant has no body %r: the cloth's force is not applied to the plant",
                     gripper_body_name)
    fabric = builder.AddSystem(fabric_from_scenario(scenario, body_index))
    fabric.set_name("fabric")
    if body_index is not None:
        builder.Connect(fabric.gripper_spatial_forces_port,
                        plant.get_applied_spatial_force_input_port())
        builder.Connect(plant.get_body_poses_output_port(), fabric.body_poses_port)
    if scene_graph is not None:
        source_id = register_cloth_geometry(fabric, scene_graph)
        builder.Connect(fabric.geometry_configuration_port,
                        scene_graph.get_source_configuration_port(source_id))
    return fabric
