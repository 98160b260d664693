"""The rclpy nodes: thin wrappers that turn messages into arrays and call the core."""
