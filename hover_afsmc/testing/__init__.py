"""Helpers that drive the package from outside, as a user does: the one home of the tests'.

:mod:`~hover_afsmc.testing.probe`: an rclpy node in its own context that records topics
and calls services; :mod:`~hover_afsmc.testing.graph`: a planned graph started with a
probe; :mod:`~hover_afsmc.testing.workspace`: a colcon workspace and a bash that sourced
it, where the real ``ros2`` command line runs; :mod:`~hover_afsmc.testing.clients`: the
pytest side of the real clients (skips where one is absent, the README's commands,
Foxglove's decoders).  The benchmarks use the first three; pytest is needed by the last
only.
"""
