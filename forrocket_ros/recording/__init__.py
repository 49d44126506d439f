"""rosbag2 recording without rclpy: ``bag_writer.BagRecorder`` writes CDR bytes via rosbags."""
