"""drake_fold's own LCM message types.

The ``.lcm`` files are the definitions; the ``.py`` modules beside them are generated with
``lcm-gen --python *.lcm`` (run in this folder) and committed. Regenerate after editing a
definition. Drake's own types (``lcmt_iiwa_command``, ``lcmt_iiwa_status``,
``lcmt_force_torque``) come from the ``drake`` package that pydrake ships.
"""

from drake_fold.drivers.lcmtypes.lcmt_df_driver_status import lcmt_df_driver_status
from drake_fold.drivers.lcmtypes.lcmt_df_gripper_command import lcmt_df_gripper_command
from drake_fold.drivers.lcmtypes.lcmt_df_gripper_status import lcmt_df_gripper_status
from drake_fold.drivers.lcmtypes.lcmt_df_kinect_bodies import lcmt_df_kinect_bodies

__all__ = [
    "lcmt_df_driver_status",
    "lcmt_df_gripper_command",
    "lcmt_df_gripper_status",
    "lcmt_df_kinect_bodies",
]
