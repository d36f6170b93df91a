"""ROS 1 nodes that the transport tests start as subprocesses (rospy runs one node per process).

``python ros1_nodes.py echo``: subscribes ``/cmd_vel`` (geometry_msgs/Twist) and answers each
Twist with a nav_msgs/Odometry on ``/odom`` carrying it (frame ``odom``, child
``base_footprint``), all through :class:`Ros1Transport`.

``python ros1_nodes.py clock DT_S STEPS CLOCK_TIMEOUT_S``: a ``ros1`` platform with
``use_sim_time``; runs ``wait_for_step`` for steps 0…STEPS-1 and prints one JSON line per step
(``step``, ``time_s``, ``now_s``), or ``{"stalled": message}`` when ``/clock`` stops.

Both read the master from ``ROS_MASTER_URI`` and print ``READY`` once connected.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from oslkit.interfaces import BuildContext
from oslkit_plugins.turtlebot3.ros import (ClockStalledError, Ros1Platform, Ros1PlatformConfig,
                                           Ros1Settings, Ros1Transport)


def echo() -> None:
    transport = Ros1Transport(Ros1Settings(node_name="echo_node", use_sim_time=False),
                              by="echo node")
    transport.connect()
    Odometry = transport.message("nav_msgs/Odometry")
    odom = transport.publisher("/odom", Odometry)

    def on_twist(twist) -> None:
        msg = Odometry()
        msg.header.stamp = transport.stamp()
        msg.header.frame_id = "odom"
        msg.child_frame_id = "base_footprint"
        msg.twist.twist = twist
        msg.pose.pose.orientation.w = 1.0
        odom.publish(msg)

    transport.subscribe("/cmd_vel", "geometry_msgs/Twist", on_twist)
    print("READY", flush=True)
    while True:
        time.sleep(0.1)


def clock(dt_s: float, steps: int, clock_timeout_s: float) -> None:
    config = Ros1PlatformConfig(node_name="clock_node", use_sim_time=True,
                                clock_timeout_s=clock_timeout_s)
    platform = Ros1Platform(config, BuildContext(slot="platform", rng=np.random.default_rng(0),
                                                 dt_s=dt_s))
    with platform:
        print("READY", flush=True)
        try:
            for step in range(steps):
                platform.wait_for_step(step)
                print(json.dumps({"step": step, "time_s": platform.time_s(step),
                                  "now_s": platform.transport.now_s()}), flush=True)
        except ClockStalledError as exc:
            print(json.dumps({"stalled": str(exc)}), flush=True)


if __name__ == "__main__":
    mode, args = sys.argv[1], sys.argv[2:]
    if mode == "echo":
        echo()
    else:
        clock(float(args[0]), int(args[1]), float(args[2]))
