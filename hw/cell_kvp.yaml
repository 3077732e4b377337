# The lab cell with the KUKA over KukaVarProxy (what the original cell used), the serial ATI
# Gamma, the Reflex One behind rosbridge and the Kinect v2 bridge on the Windows host.
# Every key is documented in drake_fold/config/hardware.py (units in each field's doc).
# Addresses are the original cell's; change them to your network.
name: cell_kvp
lcm_url: "udpm://239.255.76.67:7667?ttl=1"
status_wait: 10.0
kuka:
  link: kvp
  host: 192.168.1.10          # KRC2 running KUKAVARPROXY (TCP 7000) and hw/kuka/df_stream.src
  kvp_port: 7000
  kvp_period: 0.02            # one write+write+read cycle every 20 ms
  command_expiry: 0.1
  velocity_scale: 0.3
  max_step: 0.02
ati:
  link: serial
  serial_port: /dev/ttyUSB0
  baudrate: 38400
  mode: ascii
  counts_per_force: 20.0      # Gamma SI-65-5 of the original cell: check your calibration
  counts_per_torque: 333.33
reflex:
  host: 192.168.56.2          # the ROS machine running rosbridge_server (port 9090)
  port: 9090
  calibrate_on_start: false
kinect:
  source: bridge              # hw/kinect/kinect_bridge.py on the Windows host
