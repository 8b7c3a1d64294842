rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 9648000000
  starting_time:
    nanoseconds_since_epoch: 1765800000000000000
  message_count: 31355
  topics_with_message_count:
    - topic_metadata:
        name: /hoist/sensor/imu
        type: sensor_msgs/msg/Imu
        serialization_format: cdr
        offered_qos_profiles: []
        type_description_hash: RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
      message_count: 9648
    - topic_metadata:
        name: /hoist/drive/joint_states
        type: sensor_msgs/msg/JointState
        serialization_format: cdr
        offered_qos_profiles: []
        type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
      message_count: 964
    - topic_metadata:
        name: /hoist/rope/state
        type: std_msgs/msg/Float64MultiArray
        serialization_format: cdr
        offered_qos_profiles: []
        type_description_hash: RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
      message_count: 482
    - topic_metadata:
        name: /hoist/motor/speed_command
        type: std_msgs/msg/Float64
        serialization_format: cdr
        offered_qos_profiles: []
        type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
      message_count: 965
    - topic_metadata:
        name: /hoist/exciter/command
        type: std_msgs/msg/Float64
        serialization_format: cdr
        offered_qos_profiles: []
        type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
      message_count: 9648
    - topic_metadata:
        name: /hoist/rig/applied_inputs
        type: std_msgs/msg/Float64MultiArray
        serialization_format: cdr
        offered_qos_profiles: []
        type_description_hash: RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
      message_count: 9648
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - forced_up_0.mcap
  files:
    - path: forced_up_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1765800000000000000
      duration:
        nanoseconds: 9648000000
      message_count: 31355
  custom_data:
    package_version: "0.1.0"
    git_commit: "19938a15e4530e14cf788a0f15597d44dd8fb692-dirty"
    ros_distro: kilted
    rmw_implementation: rmw_fastrtps_cpp
    parameters./rig_simulator: "{accelerometer.anti_alias_cutoff: 250.0, accelerometer.bias_mean: 0.0, accelerometer.bias_stddev: 0.0, accelerometer.dynamic_bias_correlation_time: 0.0, accelerometer.dynamic_bias_stddev: 0.0, accelerometer.measurement_range: 80.3360768, accelerometer.noise_density: 0.00024516625, accelerometer.noise_mean: 0.0, accelerometer.precision: 0.00015322890625, accelerometer.rate: 1000.0, car.mass: 15.0, drive.acceleration_limit: 100.0, drive.deceleration_limit: 100.0, drive.gear_ratio: 10.0, drive.jerk_limit: 1000.0, drive.limit_overtravel: 0.05, drive.max_motor_speed: 150.0, drive.motor_time_constant: 0.02, drive.reference_timeout: 0.5, drive.sheave_radius: 0.05, exciter.damping_ratio: 0.7, exciter.ideal: false, exciter.input_hold: linear, exciter.natural_frequency: 50.0, exciter.stroke_limit: 0.005, gravity: 9.81, ideal_exciter.derivative_cutoff: 20.0, initial_amplitude: 0.0, initial_length: 4.8, model.modes: 4, model.nonlinearity: paper, rope.diameter: 0.0032, rope.linear_density: 0.042, rope.youngs_modulus: 1000000000000.0, seed: 0, sensor.distance_above_car: 0.5, travel.max_acceleration: 0.4, travel.max_jerk: 2.0, travel.max_length: 4.8, travel.max_speed: 0.55, travel.min_length: 0.8}"
    scenario: "reference_bags forced_up: excitation 0.0005 m at 10.59049125018307 Hz, initial amplitude 0.0 m"
  ros_distro: ""
