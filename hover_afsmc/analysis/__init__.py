"""Offline analysis: metrics tables, the paper's claims, plots and sweeps (no ROS runtime)."""
