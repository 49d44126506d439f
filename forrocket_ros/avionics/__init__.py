"""Flight-software logic examples, free of ROS: ``detector`` (barometric apogee and main)."""
