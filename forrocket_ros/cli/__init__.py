"""
Command-line programs: ``batch`` (the ``flight`` command) and ``mavlink_bridge``.

The top layer: each may import any layer below, the ROS 2 layer only where an option needs it.
"""
