"""The ROS runtime under the nodes: the ``main()`` idiom, the executor, QoS, scheduling.

Also the parameter descriptors and the pure builders of the diagnostic messages and loop
statistics.  The nodes in :mod:`hover_afsmc.nodes` are built on it; the core never is.
"""
