"""A ROS 1 master of one's own on the loopback interface (tests, benchmarks, a bench setup).

``LocalMaster`` runs Debian's ``rosmaster --core`` on a free port of 127.0.0.1 (``ROS_IP`` and
``ROS_HOSTNAME`` set to 127.0.0.1, so it binds there and advertises that address) and stops it
on exit::

    with LocalMaster() as master:
        env = master.env()   # ROS_MASTER_URI, ROS_IP, ROS_HOSTNAME, ROS_HOME for child nodes

:func:`shared_master` is one per process, for what must share rospy's one node per process.
"""

from __future__ import annotations

import atexit
import logging
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from oslkit.extras import MissingDependencyError
from oslkit.net import LOOPBACK, free_port

from .loader import APT_INSTALL
from .ros1 import master_online

__all__ = ["LocalMaster", "free_port", "shared_master"]

log = logging.getLogger(__name__)

class LocalMaster:
    """``rosmaster --core -p <port>`` on 127.0.0.1, as a child process."""

    def __init__(self, port: int | None = None, *, ros_home: Path | None = None,
                 start_timeout_s: float = 20.0) -> None:
        self.port = port or free_port()
        self.uri = f"http://{LOOPBACK}:{self.port}"
        self.ros_home = Path(ros_home) if ros_home else Path(tempfile.mkdtemp(prefix="ros-home-"))
        self.start_timeout_s = start_timeout_s
        self.process: subprocess.Popen[bytes] | None = None

    def env(self, base: dict[str, str] | None = None) -> dict[str, str]:
        """``base`` (default: this environment) with this master's ROS variables."""
        env = dict(os.environ if base is None else base)
        env.update(ROS_MASTER_URI=self.uri, ROS_IP=LOOPBACK, ROS_HOSTNAME=LOOPBACK,
                   ROS_HOME=str(self.ros_home))
        return env

    def start(self) -> "LocalMaster":
        exe = shutil.which("rosmaster")
        if exe is None:
            raise MissingDependencyError(f"a local ROS master needs rosmaster, which is not "
                                         f"installed: {APT_INSTALL}")
        self.ros_home.mkdir(parents=True, exist_ok=True)
        log_file = open(self.ros_home / "rosmaster.log", "wb")
        self.process = subprocess.Popen([exe, "--core", "-p", str(self.port)], env=self.env(),
                                        stdout=log_file, stderr=subprocess.STDOUT)
        log_file.close()
        deadline = time.monotonic() + self.start_timeout_s
        while not master_online(self.uri, timeout_s=0.5):
            if self.process.poll() is not None or time.monotonic() > deadline:
                output = (self.ros_home / "rosmaster.log").read_text(errors="replace")[-2000:]
                self.stop()
                raise RuntimeError(f"rosmaster on {self.uri} did not start: {output}")
            time.sleep(0.05)
        log.info("rosmaster (pid %d) answers at %s", self.process.pid, self.uri)
        return self

    def stop(self) -> None:
        """Stop the master (harmless twice)."""
        proc, self.process = self.process, None
        if proc is None or proc.poll() is not None:
            return
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)

    def __enter__(self) -> "LocalMaster":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()


_shared: LocalMaster | None = None


def shared_master() -> LocalMaster:
    """This process's own local master, started on first use and stopped when the process
    exits. rospy binds a process's one node to one master for good, so everything in a process
    that needs a throwaway master (the ros1 platform's contract check, the tests' fixture)
    shares this one."""
    global _shared
    if _shared is None or _shared.process is None or _shared.process.poll() is not None:
        _shared = LocalMaster().start()
        atexit.register(_shared.stop)
    return _shared
