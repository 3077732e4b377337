"""Kinect v2 → LCM bridge for the Windows host (Kinect for Windows SDK 2.0 + pykinect2).

Publishes every new body frame as ``lcmt_df_kinect_bodies`` on ``KINECT_BODIES`` (camera
space, metres; tracking and hand states as the SDK reports them), so the controller host runs
the same diagram as in simulation. Needs on Windows: the SDK, Python with ``pykinect2``,
``numpy``, ``lcm`` and this repository (only ``drake_fold.drivers.lcmtypes`` is imported,
pure Python). pykinect2 calls ``time.clock()``, removed in Python 3.8: on 3.8+ this script
restores it as ``time.perf_counter`` before importing pykinect2.

Usage: ``python hw/kinect/kinect_bridge.py --lcm-url "udpm://239.255.76.67:7667?ttl=1"``
Untested here (no Kinect or Windows in CI); the message layout is tested on the Linux side.
"""

from __future__ import annotations

import argparse
import time

if not hasattr(time, "clock"):  # pykinect2 uses time.clock (removed in Python 3.8)
    time.clock = time.perf_counter

import lcm  # noqa: E402

from drake_fold.drivers.lcmtypes.lcmt_df_kinect_bodies import lcmt_df_kinect_bodies  # noqa: E402

NUM_JOINTS = 25


def body_message(bodies, relative_time_100ns: int) -> lcmt_df_kinect_bodies:
    """``lcmt_df_kinect_bodies`` of pykinect2's body list (tracked bodies only)."""
    msg = lcmt_df_kinect_bodies()
    msg.utime = int(time.time() * 1e6)
    msg.timestamp = relative_time_100ns * 1e-7  # the SDK's RelativeTime is in 100 ns ticks
    tracked = [b for b in bodies if b.is_tracked]
    msg.num_bodies = len(tracked)
    for b in tracked:
        msg.body_id.append(int(b.tracking_id) & 0x7FFFFFFFFFFFFFFF)
        msg.position.append([[b.joints[j].Position.x, b.joints[j].Position.y,
                              b.joints[j].Position.z] for j in range(NUM_JOINTS)])
        msg.tracking.append([int(b.joints[j].TrackingState) for j in range(NUM_JOINTS)])
        msg.hand_left.append(int(b.hand_left_state))
        msg.hand_right.append(int(b.hand_right_state))
        msg.hand_left_confidence.append(int(b.hand_left_confidence))
        msg.hand_right_confidence.append(int(b.hand_right_confidence))
    return msg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lcm-url", default="udpm://239.255.76.67:7667?ttl=1")
    parser.add_argument("--channel", default="KINECT_BODIES")
    args = parser.parse_args()
    from pykinect2 import PyKinectRuntime, PyKinectV2

    kinect = PyKinectRuntime.PyKinectRuntime(PyKinectV2.FrameSourceTypes_Body)
    lc = lcm.LCM(args.lcm_url)
    sent, t0 = 0, time.time()
    print(f"publishing Kinect bodies on {args.channel} ({args.lcm_url}); Ctrl-C to stop")
    try:
        while True:
            if kinect.has_new_body_frame():
                frame = kinect.get_last_body_frame()
                lc.publish(args.channel, body_message(frame.bodies, frame.relative_time)
                           .encode())
                sent += 1
                if sent % 300 == 0:
                    print(f"{sent} frames, {sent / (time.time() - t0):.1f} Hz")
            else:
                time.sleep(0.002)
    except KeyboardInterrupt:
        pass
    finally:
        kinect.close()


if __name__ == "__main__":
    main()
