"""hover_afsmc: the Quanser 3-DOF Hover loop with AFSMC and LQR, as ROS 2 nodes."""

__version__ = '0.3.0'
