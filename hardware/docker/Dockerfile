# syntax=docker/dockerfile:1
#
# oslkit on the PC side of a Turtlebot3 session: ROS 1 from Debian bookworm's packages, socat,
# and oslkit with every extra (CPU torch), in the image's CPython 3.11 — the setup docs/ros.md
# tests (Debian's rospy used from a Python 3.11 that is not Debian's own).
#
# UNTESTED: there was no container runtime on the development machine, so this image has never
# been built; tests/turtlebot3/test_container_recipe.py only checks this file's text (its ROS
# package list is .ci/run's). hardware/docker/README.md says how to build and run it.
#
#   docker build -f hardware/docker/Dockerfile -t oslkit-pc .          # from the repository root
#   docker run --rm --network host -e ROS_MASTER_URI=http://<robot>:11311 -e ROS_IP=<this PC> \
#       oslkit-pc                                                      # = hardware check
FROM python:3.11-bookworm

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# ROS 1 (the packages of .ci/run's ROS1_DEBS, in Debian's /usr/lib/python3/dist-packages, which
# oslkit appends to sys.path itself when a ROS component is built) and socat (pseudo-terminals
# for bench tests). Debian's versions are what the suite is tested with: not pinned.
# hadolint ignore=DL3008
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        python3-rospy \
        python3-rosmaster \
        python3-roslaunch \
        rosout \
        python3-geometry-msgs \
        python3-nav-msgs \
        python3-std-msgs \
        python3-rosgraph-msgs \
        python3-diagnostic-msgs \
        socat \
    && rm -rf /var/lib/apt/lists/*

ENV PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1 \
    PYTHONUNBUFFERED=1 \
    LITELLM_LOCAL_MODEL_COST_MAP=True

WORKDIR /opt/oslkit

# torch first, pinned: this version's wheel is the CPU build (README); a layer of its own, so
# that changing oslkit's sources does not download it again
RUN pip install torch==2.13.0

COPY . .
# and a check that Debian's rospy imports into this Python (one sentence if it does not)
RUN pip install -e '.[all,hardware]' \
    && python -c "from oslkit_plugins.turtlebot3.ros.loader import load_rospy; load_rospy('the image')"

# ROS 1: the master is the robot's; set these when the container starts (-e, compose.yaml):
#   ROS_MASTER_URI=http://<robot>:11311   ROS_IP=<this PC's LAN address>
# and run it on the host's network (--network host): the robot's nodes connect back to this PC's
# address for every topic (TCPROS), which a bridged container's address is not.
ENV ROS_MASTER_URI=http://localhost:11311

# runs write their outputs (Hydra's outputs/…) under the working directory: mount it
WORKDIR /runs
ENTRYPOINT ["python", "-m", "oslkit"]
CMD ["hardware", "check"]
