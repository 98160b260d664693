"""Recording: rosbag2-compatible MCAP bags, written and read without decoding (no rclpy)."""
