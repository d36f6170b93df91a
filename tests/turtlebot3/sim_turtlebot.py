"""A simulated Turtlebot3 as a ROS node of its own (a subprocess; rospy runs one node a process,
and a process runs one ROS).

``python sim_turtlebot.py [--ros 1|2] [--ns NS] [--clock RATE] [--pose X Y YAW]``: a
:class:`~oslkit_plugins.turtlebot3.sim_base.SimulatedBase` integrating the latest ``/cmd_vel``
(within the Burger's limits) and publishing ``/odom`` at 30 Hz. ``--clock RATE`` also publishes
``/clock`` at RATE × wall time and runs the robot on that clock (ROS 1: sets ``/use_sim_time``;
ROS 2: this node's ``use_sim_time`` parameter).

``--ros 1`` (default) finds the master in ``ROS_MASTER_URI``; ``--ros 2`` joins the domain in
``ROS_DOMAIN_ID`` with the discovery range the environment gives (the tests: localhost only).

stdout: ``READY`` once connected, then one JSON line per Twist received
(``{"v": …, "w": …, "t": …, "wall": …}``: ``t`` on the robot's clock, ``wall`` this machine's
wall time) and ``{"odom": …}`` for each command obeyed. stdin: ``odom off`` /
``odom on`` stop and restart odometry (the actuator's watchdog tests).
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time

from oslkit_plugins.turtlebot3.ros import Ros1Settings, Ros1Transport, Ros2Settings, Ros2Transport
from oslkit_plugins.turtlebot3.ros.transport import Transport
from oslkit_plugins.turtlebot3.sim_base import SimulatedBase


class SimClock:
    """A simulated clock running at ``rate`` × wall time, published on ``/clock``."""

    def __init__(self, transport: Transport, rate: float) -> None:
        self.transport, self.rate, self.t0 = transport, rate, time.monotonic()
        self.pub = transport.publisher("/clock", "rosgraph_msgs/Clock", queue_size=1)
        self.Clock = transport.message("rosgraph_msgs/Clock")
        threading.Thread(target=self._run, daemon=True).start()

    def now_s(self) -> float:
        return 1.0 + (time.monotonic() - self.t0) * self.rate

    def _run(self) -> None:
        while True:
            msg = self.Clock()
            msg.clock = self.transport.stamp_at(self.now_s())
            self.pub.publish(msg)
            time.sleep(0.002)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--clock", type=float, default=0.0, help="publish /clock at this rate")
    parser.add_argument("--pose", type=float, nargs=3, default=(0.0, 0.0, 0.0))
    parser.add_argument("--ns", default="", help="the robot's namespace (/NS/cmd_vel, /NS/odom)")
    parser.add_argument("--ros", type=int, choices=(1, 2), default=1, help="ROS 1 or ROS 2")
    args = parser.parse_args()
    transport: Transport
    if args.ros == 2:
        transport = Ros2Transport(Ros2Settings(node_name="sim_turtlebot3",
                                               use_sim_time=bool(args.clock)),
                                  by="the simulated Turtlebot3")
    else:
        transport = Ros1Transport(Ros1Settings(node_name="sim_turtlebot3",
                                               use_sim_time=bool(args.clock) or None),
                                  by="the simulated Turtlebot3")
    transport.connect()
    clock = SimClock(transport, args.clock).now_s if args.clock else None
    lock = threading.Lock()

    def said(v: float, w: float) -> None:
        with lock:
            # "wall": when it arrived on this machine's wall clock (the latency benchmark's
            # veto → zero Twist on /clock, where "t" is sim time)
            print(json.dumps({"v": v, "w": w, "t": transport.now_s(), "wall": time.time()}),
                  flush=True)

    base = SimulatedBase(transport, args.ns, pose=tuple(args.pose), clock=clock, on_twist=said).start()
    print("READY", flush=True)
    for line in sys.stdin:
        words = line.split()
        if words[:1] == ["odom"]:
            base.odom_on = words[1:] == ["on"]
            with lock:
                print(json.dumps({"odom": base.odom_on}), flush=True)
    base.stop()
    transport.shutdown()


if __name__ == "__main__":
    main()
