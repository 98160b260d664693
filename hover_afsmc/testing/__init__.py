"""Helpers that drive the package from outside, as a user does, for the tests and benchmarks.

:mod:`~hover_afsmc.testing.probe`: an rclpy node in its own context that records topics
and calls services; :mod:`~hover_afsmc.testing.workspace`: a colcon workspace and a bash
that sourced it, where the real ``ros2`` command line runs.
"""
