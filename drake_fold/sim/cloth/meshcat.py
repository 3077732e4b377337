"""Meshcat view of the cloth: a live triangle mesh or recordable patches, plus corner markers.

Meshcat recordings (``StartRecording`` / ``PublishRecording`` / ``StaticHtml``) animate only
transforms and properties, not mesh vertices. So the visualiser has two modes:

* live (default): the cloth is a triangle mesh (``SetTriangleMesh``) re-sent at every publish;
* ``for_recording=True``: the cloth is drawn as thin boxes, one per ``patch_stride ×
  patch_stride`` block of grid cells, whose transforms are set with ``time_in_recording``, so a
  saved HTML replay shows the cloth moving (no mesh is drawn, so the replay has no static
  ghost of the last shape).

In both modes four spheres mark the corners [BR, BL, TL, TR] (red, green, blue, yellow) and
are recorded too.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_fold.sim.cloth.geometry import CORNER_NAMES, ClothGrid, patch_poses, patch_sizes

#: Colours of the corner markers in [BR, BL, TL, TR] order.
CORNER_RGBA = ((0.9, 0.1, 0.1, 1.0), (0.1, 0.8, 0.1, 1.0), (0.1, 0.3, 0.95, 1.0),
               (0.95, 0.85, 0.1, 1.0))


class ClothMeshcatVisualizer(LeafSystem):
    """Draws the cloth in Meshcat from the Fabric's ``particles`` and ``corners`` outputs.

    Inputs: ``particles`` (3N, W, m), ``corners`` (12, W, m). No outputs; periodic publish.

    Args:
        meshcat: the Meshcat instance.
        grid: the cloth grid (``fabric.grid``).
        thickness: cloth thickness [m] (patch box height).
        publish_period: [s].
        path: Meshcat path prefix.
        for_recording: draw recordable patches instead of the live mesh (see module doc).
        patch_stride: grid cells per patch side (recording mode).
        rgba: cloth colour.
        corner_radius: marker sphere radius [m].
    """

    def __init__(self, meshcat: Meshcat, grid: ClothGrid, thickness: float = 0.002,
                 publish_period: float = 1.0 / 30.0, path: str = "/cloth",
                 for_recording: bool = False, patch_stride: int = 2,
                 rgba: tuple[float, float, float, float] = (0.16, 0.27, 0.55, 1.0),
                 corner_radius: float = 0.012):
        super().__init__()
        if patch_stride < 1:
            raise ValueError(f"patch_stride must be >= 1, got {patch_stride}")
        self.meshcat, self.grid, self.path = meshcat, grid, path.rstrip("/")
        self.thickness = float(thickness)
        self.for_recording = bool(for_recording)
        self.patch_stride = int(patch_stride)
        self.rgba = Rgba(*rgba)
        self.corner_radius = float(corner_radius)
        self.faces = np.ascontiguousarray(grid.triangles.T.astype(np.int32))
        self.particles_port = self.DeclareVectorInputPort("particles", 3 * grid.num_particles)
        self.corners_port = self.DeclareVectorInputPort("corners", 12)
        self.DeclareInitializationPublishEvent(self._setup)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._publish)

    def _patch_path(self, k: int) -> str:
        return f"{self.path}/patches/{k}"

    def _setup(self, context) -> None:
        """Create the marker and patch objects (Meshcat animations cannot create objects)."""
        for name, rgba in zip(CORNER_NAMES, CORNER_RGBA, strict=True):
            self.meshcat.SetObject(f"{self.path}/corners/{name}", Sphere(self.corner_radius),
                                   Rgba(*rgba))
        if self.for_recording:
            for k, (sx, sy) in enumerate(patch_sizes(self.grid, self.patch_stride)):
                self.meshcat.SetObject(self._patch_path(k),
                                       Box(sx, sy, max(self.thickness, 1e-3)), self.rgba)
        self._publish(context)

    def _publish(self, context) -> None:
        t = context.get_time()
        x = np.asarray(self.particles_port.Eval(context), float).reshape(-1, 3)
        corners = np.asarray(self.corners_port.Eval(context), float).reshape(4, 3)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(corners))):
            return  # nothing sensible to draw; keep the last picture
        for name, p in zip(CORNER_NAMES, corners, strict=True):
            self.meshcat.SetTransform(f"{self.path}/corners/{name}", RigidTransform(p),
                                      time_in_recording=t)
        if self.for_recording:
            for k, T in enumerate(patch_poses(self.grid, x, self.patch_stride)):
                X = RigidTransform(RotationMatrix(T[:3, :3]), T[:3, 3])
                self.meshcat.SetTransform(self._patch_path(k), X, time_in_recording=t)
        else:
            self.meshcat.SetTriangleMesh(f"{self.path}/mesh", np.ascontiguousarray(x.T),
                                         self.faces, self.rgba)


def add_cloth_meshcat(builder, fabric, meshcat: Meshcat, **kwargs) -> ClothMeshcatVisualizer:
    """Add a ClothMeshcatVisualizer fed by ``fabric`` (kwargs go to its constructor)."""
    kwargs.setdefault("thickness", fabric.config.thickness)
    vis = builder.AddSystem(ClothMeshcatVisualizer(meshcat, fabric.grid, **kwargs))
    vis.set_name("cloth_meshcat")
    builder.Connect(fabric.particles_port, vis.particles_port)
    builder.Connect(fabric.corners_port, vis.corners_port)
    return vis
