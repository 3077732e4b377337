# two_folds with the cloth corners detected in the simulated Kinect's colour + depth images
# (drake_fold/perception/corner_detector.py) instead of the layout constant. The camera renders
# on demand, so the detector's rate (camera.rate) is also the render rate. Every key is
# documented in drake_fold/config/*.py (units in each field's doc).
name: two_folds_camera
station: sim
plant_config:
  time_step: 0.004
control_period: 0.004
seed: 0
controller: default
operator:
  # across the table (its far edge is at x = 1.02 m), facing the robot
  standing_position: [1.22, 0.0, -0.70]  # the floor is 0.70 m below the robot base plane
camera:
  enabled: true
  rate: 2.0      # detections per second [Hz]
  scale: 0.25    # 480 x 270 px render
task:
  corners_from: camera
