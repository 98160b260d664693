"""The closed loop's interfaces, without ROS: topics and types, JointState names, modes."""

from typing import Dict, Tuple

#: Types of the loop's topics, by their name relative to the loop's namespace.
LOOP_TOPIC_TYPES: Dict[str, str] = {
    'state': 'sensor_msgs/msg/JointState',
    'true_state': 'sensor_msgs/msg/JointState',
    'reference': 'sensor_msgs/msg/JointState',
    'rotor_command': 'sensor_msgs/msg/JointState',
    'applied_thrust': 'sensor_msgs/msg/JointState',
    'fault_status': 'diagnostic_msgs/msg/DiagnosticArray',
    'loop_stats': 'diagnostic_msgs/msg/DiagnosticArray',
    'clock': 'rosgraph_msgs/msg/Clock',
}

#: What each loop's recorder records (relative names).
RECORDED_TOPICS: Tuple[str, ...] = tuple(LOOP_TOPIC_TYPES)

#: Topics that only the plant of the hardware rig publishes (on the ideal rig the state
#: is the truth).  ``loop_stats`` is published in realtime only.
HARDWARE_RIG_TOPICS: Tuple[str, ...] = ('true_state',)

#: ``name`` of the attitude JointStates (state, reference): the angles phi, theta, psi.
AXIS_NAMES: Tuple[str, str, str] = ('roll', 'pitch', 'yaw')
#: ``name`` of the rotor JointStates (rotor_command, applied_thrust): u1..u4 of (12).
ROTOR_NAMES: Tuple[str, str, str, str] = ('rotor_r', 'rotor_f', 'rotor_l', 'rotor_b')

#: The loop's timing modes (parameter ``timing_mode`` of every node).
TIMING_MODES: Tuple[str, ...] = ('lockstep', 'realtime')

#: The key in fault_status that gives the plant's time origin (ns of ROS time): a stamp
#: minus it is plant time.  0 in lockstep, where stamps are plant time.
TIME_ORIGIN_KEY: str = 'time_origin_ns'
