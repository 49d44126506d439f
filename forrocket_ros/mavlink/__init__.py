"""
MAVLink 2 HIL bridge (common dialect): encoding, transport, lockstep bridge.

``encode``: pure conversion of samples / Truth to MAVLink message fields and of received
commands to named values. ``link``: byte transport over pymavlink-style URLs (UDP, TCP, serial)
with a resynchronising frame parser and robustness counters. ``bridge``: drives a
``forrocket_ros.simulation.loop.Simulation`` (PX4-style lockstep); the
standalone program is ``forrocket_ros.cli.mavlink_bridge``.
Free of rclpy. See docs/MAVLINK.md.
"""
