"""Data files of the cell simulation (Kinect v2 colour intrinsics; see LICENSE_kinect_v2_intrinsics.md)."""
