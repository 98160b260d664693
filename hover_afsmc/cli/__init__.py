"""Command-line entry points that need no ROS runtime."""
