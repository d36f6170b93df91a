"""ROS for the Turtlebot3: one small transport interface and what runs on it.

* :mod:`.transport`: :class:`Transport` (connect, publisher, subscribe, now_s, shutdown) and
  its errors — what the robot's sensors and actuator talk to, whichever ROS it is;
* :mod:`.ros1`: :class:`Ros1Transport` over rospy;
* :mod:`.loader`: rospy and message classes imported lazily from Debian's ROS 1 packages;
* :mod:`.platform`: the ``ros1`` platform (the run's node and its paced clock);
* :mod:`.master`: a local ``rosmaster --core`` on 127.0.0.1 (tests, bench setups).

Importing this package imports no ROS module; docs/ros.md has the setups and the recipe.
"""

from __future__ import annotations

from .platform import Ros1Platform, Ros1PlatformConfig
from .ros1 import Ros1Settings, Ros1Transport
from .transport import ClockStalledError, MasterUnreachableError, Transport

__all__ = ["ClockStalledError", "MasterUnreachableError", "Ros1Platform", "Ros1PlatformConfig",
           "Ros1Settings", "Ros1Transport", "Transport"]
