# Only for a catkin workspace: the node is a script and there are no messages to generate.
cmake_minimum_required(VERSION 3.0.2)
project(oslkit_hardware)
find_package(catkin REQUIRED)
catkin_package()
catkin_install_python(PROGRAMS oslkit_sensor_node.py
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(FILES oslkit_sensors.launch DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
