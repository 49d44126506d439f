"""
forrocket_ros: the ForRocket 6-DoF flight model as a ROS 2 simulator and HIL stub.

Layers, lowest first; a module imports only from its own layer or below (checked by
``test/test_layers.py``), and only ``ros`` imports rclpy or ROS message packages:

* ``errors``, ``constants``: domain exceptions and the frozen physical constants
* ``core``: the flight physics (frames, atmosphere, wind, tables, integrator, dynamics,
  flight, iip, the named state types)
* ``sensors``: IMU, barometer, GNSS, magnetometer, driven by ``core.state.Truth``; and,
  independent of it, ``avionics``: example flight-software logic (barometric apogee)
* ``config``: the schema dataclasses, validated reading, the YAML and ForRocket readers
* ``simulation``: the rclpy-free loop (Flight + sensors) and real-time pacing
* ``mavlink`` (HIL bridge) and ``recording`` (rosbag2 writer): independent of each other
* ``ros``: the node, message translation, the topic/parameter table, avionics, demo
* ``cli``: the command-line programs (``flight``, ``mavlink_bridge``)
"""

__version__ = '0.1.0'
