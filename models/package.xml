<?xml version="1.0"?>
<package format="2">
  <name>drake_fold_models</name>
  <version>0.1.0</version>
  <description>Robot and scene models of the drake_fold cell: KUKA LWR IV+, ATI Gamma F/T sensor,
    a Reflex One-like three-finger gripper, the table and the Kinect v2. Primitive geometry,
    written for this project (no third-party meshes).</description>
  <maintainer email="drake-fold@example.org">drake_fold developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
