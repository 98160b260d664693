"""The closed loop's topics and their types: what a loop's recorder records (no rclpy)."""

#: Types of the loop's topics, by their name relative to the loop's namespace.
LOOP_TOPIC_TYPES = {
    'state': 'sensor_msgs/msg/JointState',
    'reference': 'sensor_msgs/msg/JointState',
    'rotor_command': 'sensor_msgs/msg/JointState',
    'applied_thrust': 'sensor_msgs/msg/JointState',
    'fault_status': 'diagnostic_msgs/msg/DiagnosticArray',
    'loop_stats': 'diagnostic_msgs/msg/DiagnosticArray',
    'clock': 'rosgraph_msgs/msg/Clock',
}

#: What each loop's recorder records (relative names).
RECORDED_TOPICS = tuple(LOOP_TOPIC_TYPES)
