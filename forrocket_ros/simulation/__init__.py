"""
The rclpy-free simulation loop: a Flight and its sensors stepped together, and pacing.

``loop.Simulation`` is shared by the node, the MAVLink bridge and the bag writer;
``pacing`` keeps absolute wall-clock deadlines for real-time runs.
"""
