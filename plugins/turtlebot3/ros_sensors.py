"""The real sensors read from ROS topics: ``mq3_ros`` and ``windsonic_ros``.

They read what the robot-side node (``hardware/ros1/oslkit_sensor_node.py``) publishes from the
robot's serial devices, through the run's platform's transport (``platform=ros1`` or
``platform=ros2``; no connection of their own): the latest message on each topic and its age on the ROS clock. The
conversions are ``mq3_serial``'s and ``windsonic_serial``'s (:mod:`.readings`), so the channels
are the same:

* ``mq3_ros``: ``geometry_msgs/Vector3Stamped`` on ``topic`` (``/oslkit/gas``): x = ADC counts,
  y = the reader's sequence number; counts → concentration through the calibration file;
* ``windsonic_ros``: ``geometry_msgs/Vector3Stamped`` on ``topic`` (``/oslkit/wind``): the air's
  velocity in the WindSonic's frame (REP 103: x toward the North mark, y to its left; NaN when
  calm), turned back into the instrument's speed and direction
  (:mod:`.protocols.wind_vector`) and then into the arena's frame with the robot's heading, the
  mounting offset and its own motion removed.

A reading's age is the ROS clock now minus the message's header stamp (when the node read the
frame; robot and PC clocks must agree, e.g. through chrony), or minus when it arrived here with
``use_header_stamp=false``.

With a run folder and ``record_frames`` on, every message is also appended to
``run_dir/frames/mq3.csv`` / ``windsonic.csv`` with its arrival time and header stamp
(:mod:`.frame_log`; docs/hardware.md, "Raw frames").
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, Optional

from oslkit.errors import ConfigError, ServiceError

from .protocols.wind_vector import reading_from_vector
from .readings import MQ3Reading, MQ3ReadingConfig, WindSonicReading, WindSonicReadingConfig

__all__ = ["MQ3RosConfig", "MQ3RosSensor", "WindSonicRosConfig", "WindSonicRosSensor"]

log = logging.getLogger(__name__)

#: the message type both topics carry (no custom messages: none need a catkin build)
MESSAGE_TYPE = "geometry_msgs/Vector3Stamped"
#: how to start the robot-side node and watch a topic, by ROS version
_NODE_HINT = {1: "roslaunch hardware/ros1/oslkit_sensors.launch",
              2: "ros2 launch oslkit_hardware oslkit_sensors.launch.py"}
_HZ_HINT = {1: "rostopic hz", 2: "ros2 topic hz"}


class GasReading(NamedTuple):
    """An MQ-3 reading from ``/oslkit/gas``."""

    adc_counts: float
    seq: int


class WindReading(NamedTuple):
    """A WindSonic reading from ``/oslkit/wind``, back in the instrument's terms."""

    speed_mps: float
    direction_deg: Optional[float]


def _check_topic(config: Any) -> None:
    if not config.topic:
        raise ValueError("topic must name a ROS topic such as /oslkit/wind")


@dataclass
class MQ3RosConfig(MQ3ReadingConfig):
    """The MQ-3 reading the robot-side node publishes."""

    #: the node's ~gas_topic
    topic: str = "/oslkit/gas"
    #: age from the message's header stamp (the robot's clock); false: from its arrival here
    use_header_stamp: bool = True

    def __post_init__(self) -> None:
        _check_topic(self)
        super().__post_init__()


@dataclass
class WindSonicRosConfig(WindSonicReadingConfig):
    """The WindSonic reading the robot-side node publishes."""

    #: the node's ~wind_topic
    topic: str = "/oslkit/wind"
    #: age from the message's header stamp (the robot's clock); false: from its arrival here
    use_header_stamp: bool = True

    def __post_init__(self) -> None:
        _check_topic(self)
        super().__post_init__()


class _TopicSource:
    """The ROS half of a ROS sensor (a mixin before :class:`~.readings.MQ3Reading` or
    :class:`~.readings.WindSonicReading`): a subscription through the platform's transport,
    made when the first batch starts (the platform connects before it)."""

    #: the ``platform`` option the contract check builds this sensor with
    contract_slots = {"platform": "ros1"}
    config: Any
    device: str
    by: str
    platform: Any
    clock: Any

    def __init__(self, config: Any, context) -> None:
        super().__init__(config, context)  # type: ignore[call-arg]
        transport = getattr(self.platform, "transport", None)
        if transport is None:
            have = getattr(self.platform, "name", None) or type(self.platform).__name__
            raise ConfigError(f"{self.by} reads the ROS topic {config.topic} and needs a ROS "
                              f"platform: add platform=ros1 (this run has platform={have}), or "
                              f"platform=ros2 on ROS 2")
        self.transport = transport
        self._lock = threading.Condition()
        self._reading: Any = None
        self._stamp: Optional[float] = None
        self._subscription: Any = None

    @classmethod
    def contract_example(cls, workdir: Path) -> dict:
        return {"first_frame_timeout_s": 0.0}

    @property
    def where(self) -> str:
        return f"topic {self.config.topic}"

    def _convert(self, msg: Any) -> Any:
        raise NotImplementedError

    def _message_fields(self, msg: Any, reading: Any) -> tuple:
        """A message's device columns in the frame file (:mod:`.frame_log`)."""
        raise NotImplementedError

    def _on_message(self, msg: Any) -> None:
        reading = self._convert(msg)
        header_stamp = self.transport.seconds(msg.header.stamp)  # rospy or ROS 2 Time
        arrived = self.clock()
        stamp = header_stamp if self.config.use_header_stamp else arrived
        with self._lock:
            self._reading, self._stamp = reading, stamp
            self._lock.notify_all()
        self._record_frame(arrived, header_stamp,  # type: ignore[attr-defined]
                           self._message_fields(msg, reading))

    def _subscribe(self) -> None:
        """Subscribe once the transport is connected (before: readings stay NaN)."""
        if self._subscription is not None or not self.transport.connected:
            return
        if self.transport.uses_sim_time and self.transport.now_s() == 0.0:
            # ROS time is 0 until the first /clock, which ROS 2's discovery may bring after
            # the node's topics: wait for it, so that every frame's arrival time is on it
            self.transport.sleep_until(1e-9, stall_s=getattr(
                getattr(self.platform, "config", None), "clock_timeout_s", 5.0))
        self._open_frames()  # type: ignore[attr-defined]
        self._subscription = self.transport.subscribe(self.config.topic, MESSAGE_TYPE,
                                                      self._on_message)
        log.info("%s: reading %s (%s)", self.device, self.config.topic, MESSAGE_TYPE)
        timeout_s = self.config.first_frame_timeout_s
        ros = getattr(self.transport, "ros_version", 1)
        if timeout_s > 0:
            with self._lock:
                if not self._lock.wait_for(lambda: self._stamp is not None, timeout_s):
                    raise ServiceError(
                        f"{self.by}: no {MESSAGE_TYPE} message on {self.config.topic} within "
                        f"{timeout_s:g} s; is the robot-side node running ({_NODE_HINT[ros]}) "
                        f"and the {self.device} plugged in? ({_HZ_HINT[ros]} "
                        f"{self.config.topic}; hardware/README.md)")

    def reset(self, batch_size: int) -> None:
        super().reset(batch_size)  # type: ignore[misc]
        self._subscribe()  # after: messages of the first-message wait belong to this batch
        self.wait_for_fresh()  # a trial starts only with a working sensor

    def _fetch(self) -> tuple[Any, Optional[float]]:
        self._subscribe()
        with self._lock:
            return self._reading, self._stamp

    def close(self) -> None:
        sub, self._subscription = self._subscription, None
        if sub is not None:
            sub.close()
        super().close()  # type: ignore[misc]


class MQ3RosSensor(_TopicSource, MQ3Reading):
    """The MQ-3 from the robot-side node's gas topic: counts → concentration through the
    calibration (channels: :class:`~.readings.MQ3Reading`)."""

    Config = MQ3RosConfig
    option = "mq3_ros"

    def _convert(self, msg: Any) -> GasReading:
        return GasReading(float(msg.vector.x), int(msg.vector.y))

    def _message_fields(self, msg: Any, reading: GasReading) -> tuple:
        return reading.seq, reading.adc_counts, None  # the node publishes valid frames only


class WindSonicRosSensor(_TopicSource, WindSonicReading):
    """The WindSonic from the robot-side node's wind topic, turned into the arena's frame
    (channels: :class:`~.readings.WindSonicReading`)."""

    Config = WindSonicRosConfig
    option = "windsonic_ros"

    def _convert(self, msg: Any) -> WindReading:
        return WindReading(*reading_from_vector(float(msg.vector.x), float(msg.vector.y)))

    def _message_fields(self, msg: Any, reading: WindReading) -> tuple:
        # the instrument's speed, units and status stay on the robot (valid frames only)
        return (reading.direction_deg, reading.speed_mps, float(msg.vector.x),
                float(msg.vector.y), None, None, None)
