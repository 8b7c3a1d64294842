"""The rig's topic names and message types, once for every module (ROS-free).

CONTRACT.md fixes the contract topics; the others are this package's own. Every node, recorder,
reader and tool takes the names from here, and msg_docs/ documents each.

The constants are the names at the root namespace (`/hoist/...`, as a bag of a rig at the root
holds them). The nodes use the rig's topics as relative names (`relative`): a rig started with
`--ros-args -r __ns:=/lab1` publishes `/lab1/hoist/...` (`in_namespace`), so that one rig runs
per namespace. `/diagnostics` and `/clock` are global, as in ROS.
"""

from __future__ import annotations

from hoist_rig_sim.model.schema import ParameterSchema

SPEED_COMMAND = '/hoist/motor/speed_command'
EXCITER_COMMAND = '/hoist/exciter/command'
IMU = '/hoist/sensor/imu'
JOINT_STATES = '/hoist/drive/joint_states'
ROPE_STATE = '/hoist/rope/state'
# Its std_msgs/Float64MultiArray: these entries, then q_1..q_n, q_dot_1..q_dot_n, f_1..f_n.
ROPE_STATE_HEAD = (
    'stamp', 't', 'l', 'v', 'a', 'jerk', 'e', 'e_dot', 'e_ddot', 'motor_setpoint',
    'exciter_command', 'y_sensor', 'accel_sensor', 'tension_change', 'energy',
)  # fmt: skip
# What the simulator actually applied over each sample (written by `record.bag_path` only):
# std_msgs/Float64MultiArray, data = APPLIED_INPUTS_LAYOUT, log time = the sample's end stamp.
APPLIED_INPUTS = '/hoist/rig/applied_inputs'
APPLIED_INPUTS_LAYOUT = ('stamp', 'motor_setpoint', 'exciter_command', 'command_age')
# The rope for RViz2 and Foxglove (rig/rope_view.py, nodes/_rope_markers.py).
ROPE_MARKERS = '/hoist/rope/markers'
DIAGNOSTICS = '/diagnostics'
CLOCK = '/clock'

MESSAGE_TYPES = {
    SPEED_COMMAND: 'std_msgs/msg/Float64',
    EXCITER_COMMAND: 'std_msgs/msg/Float64',
    IMU: 'sensor_msgs/msg/Imu',
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    ROPE_STATE: 'std_msgs/msg/Float64MultiArray',
    APPLIED_INPUTS: 'std_msgs/msg/Float64MultiArray',
    ROPE_MARKERS: 'visualization_msgs/msg/MarkerArray',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    CLOCK: 'rosgraph_msgs/msg/Clock',
}

# The names inside the simulator's messages (its `frame_id` and `joint_name` parameters).
IMU_FRAME_ID = ParameterSchema(
    'frame_id', 'rope_sensor', 'frame_id of the IMU samples', allow_empty=False
)
JOINT_NAME = ParameterSchema(
    'joint_name', 'sheave_joint', 'name of the sheave joint in joint_states', allow_empty=False
)

GLOBAL_TOPICS = (DIAGNOSTICS, CLOCK)


def relative(topic: str) -> str:
    """The name a node uses for `topic` (a root name): 'hoist/sensor/imu'; a global one as is."""
    return topic if topic in GLOBAL_TOPICS else topic.lstrip('/')


def in_namespace(topic: str, namespace: str) -> str:
    """The full name of `topic` (a root name) in `namespace`: '/lab1/hoist/sensor/imu'."""
    if topic in GLOBAL_TOPICS:
        return topic
    return f'{namespace.rstrip("/")}/{relative(topic)}'


# The topics `mcap_recorder` records by default: the rig's graph as a user sees it.
RIG_TOPICS = (SPEED_COMMAND, EXCITER_COMMAND, IMU, JOINT_STATES, ROPE_STATE, DIAGNOSTICS, CLOCK)
