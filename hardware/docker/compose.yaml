# oslkit on the PC, next to a Turtlebot3 that runs its own ROS 1 master (UNTESTED: no container
# runtime on the development machine; see README.md here).
#
#   ROBOT=192.168.0.20 PC_IP=192.168.0.10 docker compose -f hardware/docker/compose.yaml run --rm oslkit
#   ... run --rm oslkit platform=ros1 actuator=turtlebot3 sensor@sensors.chemical=mq3_ros \
#         sensor@sensors.anemometer=windsonic_ros world=map plume_source=none
services:
  oslkit:
    build:
      context: ../..
      dockerfile: hardware/docker/Dockerfile
    image: oslkit-pc
    # ROS 1: the robot's nodes connect back to the address this PC advertises (ROS_IP) for every
    # topic; on a bridged network that address is the container's, which the robot cannot reach
    network_mode: host
    environment:
      ROS_MASTER_URI: "http://${ROBOT:?set ROBOT to the robot's address}:11311"
      ROS_IP: "${PC_IP:?set PC_IP to this PC's LAN address}"
    volumes:
      - ${HOME}/oslkit-runs:/runs   # run outputs and calibration files, on the host
    # bench mode (sensors on this PC's USB): pass the devices through
    # devices:
    #   - /dev/oslkit-mq3
    #   - /dev/oslkit-windsonic
