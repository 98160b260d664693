"""The node graph of an experiment: which processes, with which parameters (no rclpy)."""
