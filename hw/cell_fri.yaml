# The lab cell with the KUKA over FRI 1.x (the fast path): the KRC sends to this PC's UDP
# port (dlrrc.ini FRIHOST/FRISOCK, or friSetup in KRL), and a Net F/T box instead of serial.
name: cell_fri
lcm_url: "udpm://239.255.76.67:7667?ttl=1"
status_wait: 10.0
kuka:
  link: fri
  fri_bind: 0.0.0.0
  fri_port: 49938
  command_expiry: 0.05
  velocity_scale: 0.3
  max_step: 0.002             # per FRI cycle (1 ms): far below the KRC's own step check
  status_period: 0.005        # lcmt_iiwa_status at 200 Hz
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
