"""ROS for the Turtlebot3: one small transport interface and what runs on it.

* :mod:`.transport`: :class:`Transport` (connect, publisher, subscribe, now_s, shutdown) and
  its errors — what the robot's sensors and actuator talk to, whichever ROS it is;
* :mod:`.ros1`: :class:`Ros1Transport` over rospy;
* :mod:`.ros2`: :class:`Ros2Transport` over rclpy;
* :mod:`.loader`: rospy, rclpy and message classes imported lazily (one ROS per process);
* :mod:`.platform`: the ``ros`` platform (``version`` 1 or 2; ``ros1``, and ``ros2`` as a
  config option) — the run's node and its paced clock;
* :mod:`.master`: a local ``rosmaster --core`` on 127.0.0.1 (tests, bench setups).

Importing this package imports no ROS module; docs/ros.md has the setups and the recipe.
"""

from __future__ import annotations

from .platform import Ros1Platform, Ros1PlatformConfig, RosPlatform, RosPlatformConfig
from .ros1 import Ros1Settings, Ros1Transport
from .ros2 import Ros2Settings, Ros2Transport
from .transport import ClockStalledError, MasterUnreachableError, Transport

__all__ = ["ClockStalledError", "MasterUnreachableError", "Ros1Platform", "Ros1PlatformConfig",
           "Ros1Settings", "Ros1Transport", "Ros2Settings", "Ros2Transport", "RosPlatform",
           "RosPlatformConfig", "Transport"]
