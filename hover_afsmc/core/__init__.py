"""The ROS-free core: plant, faults, allocation, controllers, reference, metrics, simulator.

Nothing under this package imports rclpy; the nodes in :mod:`hover_afsmc.nodes` wrap it.
"""
