"""The names of ../shared/CONTRACT.md that tests check the package against."""

EXECUTABLES = (
    'rig_simulator',
    'vfd_controller',
    'signal_generator',
    'mcap_recorder',
    'demo',
    'offline',
    'compare',
    'repair_bag',
    'study',
    'identify',
)

# Installed beside the contract's executables.
EXTRA_EXECUTABLES = ('paper_figures',)

TOPICS = {
    '/hoist/motor/speed_command': 'std_msgs/msg/Float64',
    '/hoist/exciter/command': 'std_msgs/msg/Float64',
    '/hoist/sensor/imu': 'sensor_msgs/msg/Imu',
    '/hoist/drive/joint_states': 'sensor_msgs/msg/JointState',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
}

SHARED_PARAMETERS = (
    'rope.linear_density',
    'rope.youngs_modulus',
    'rope.diameter',
    'car.mass',
    'gravity',
    'model.modes',
    'model.nonlinearity',
    'sensor.distance_above_car',
    'travel.min_length',
    'travel.max_length',
    'travel.max_speed',
    'travel.max_acceleration',
)
