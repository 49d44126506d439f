"""
The ROS 2 layer: the only subpackage that imports rclpy and the ROS message packages.

``interface`` (the one topic/QoS/parameter table), ``ros_msgs`` (samples -> messages),
``node`` (the ``sim`` executable), ``flight_bag`` (whole flights to a bag with rclpy's
serialiser, no DDS), ``avionics`` (example recovery avionics), ``demo``, ``main`` (the
shared signal/spin/shutdown ``main()``).
"""
