# A KUKA LBR iiwa 14 through drake-iiwa-driver (scenario iiwa14_cell): the arm on the driver's
# own IIWA_COMMAND / IIWA_STATUS channels, our KUKA driver off, so nothing of ours runs between
# the hardware station and the arm. Start drake-iiwa-driver first: it aborts on a command within
# its 0.25 s start guard. The F/T sensor, gripper and Kinect keep their drivers (cell_fri.yaml).
name: iiwa14
lcm_url: "udpm://239.255.76.67:7667?ttl=1"
status_wait: 10.0
channels:
  lwr_command: IIWA_COMMAND
  lwr_status: IIWA_STATUS
kuka:
  enabled: false
ati:
  link: netft
  host: 192.168.1.1
  rdt_port: 49152
  counts_per_force: 1000000.0  # Net F/T: read "Counts per Force/Torque" from its web page
  counts_per_torque: 1000000.0
reflex:
  host: 192.168.56.2
  port: 9090
kinect:
  source: bridge
