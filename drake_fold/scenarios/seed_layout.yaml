# The seed cell's own layout (seed-system-facts.md sections 8.2-8.3): the 0.3 m x 0.5 m sheet
# centred 0.635 m in front of the robot base, the table top 0.20 m above the base plane (the
# seed's table top at 770 mm, its robot base at 570 mm). A straight-down gripper does not reach
# the sheet's far corners here; the fold plans tilt the tool within the preset's
# reach.tool_cone_deg (controllers/README.md). Every key is documented in drake_fold/config/*.py.
name: seed_layout
station: sim
plant_config:
  time_step: 0.004
control_period: 0.004
seed: 0
controller: default
cell:
  fabric_center_xy: [0.635, 0.0]
  kinect_position: [0.635, 0.0, 1.5]  # overhead, above the sheet's centre
operator:
  # across the table (its far edge is at x = 1.02 m), facing the robot
  standing_position: [1.22, 0.0, -0.70]  # the floor is 0.70 m below the robot base plane
