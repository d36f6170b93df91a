"""The ament_python package ``oslkit_hardware`` (ROS 2): the sensor node as the executable
``oslkit_sensor_node`` and its launch file. ``colcon build --symlink-install`` keeps the
installed node pointing at this checkout, where it finds oslkit's protocols folder."""

from setuptools import setup

PACKAGE = "oslkit_hardware"

setup(
    name=PACKAGE,
    version="0.1.0",
    py_modules=["oslkit_sensor_node"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/launch", ["oslkit_sensors.launch.py"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="oslkit",
    maintainer_email="oslkit@example.invalid",
    description="oslkit's robot-side sensor node: WindSonic and MQ-3 on serial, a dead-man",
    license="MIT",
    entry_points={"console_scripts": ["oslkit_sensor_node = oslkit_sensor_node:main"]},
)
