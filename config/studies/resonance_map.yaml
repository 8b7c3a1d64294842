# The resonance map of the paper's down run (msg_docs/study.md): 40 hoisting speeds x 25
# excitation frequencies = 1 000 cases. Each case lowers the car 0.8 -> 4.8 m (trapezoidal,
# travel.max_acceleration 0.4 m/s^2) at its speed, rests 1 s, while the exciter shakes the rope
# top with e(t) = 5e-4 sin(2 pi F t) m; f_1 falls from 37 Hz to 6.2 Hz on the way, so every F
# above 6.2 Hz is passed through.
#   ros2 run hoist_rig_sim study resonance_map.yaml --out resonance_map/
name: resonance_map
seed: 2015
base:
  params_file: ../paper_rig.yaml   # relative to this file: the paper's Table 1
  parameters:
    model.modes: 4
scenario:
  profile: down                    # travel.min_length -> travel.max_length, as offline --profile down
  excitation:
    amplitude: 5.0e-4              # m, the paper's amplitude
    frequency: 10.0                # Hz; swept below
  initial_amplitude: 0.0           # m, the rope starts straight and at rest
  rate: 1000.0                     # Hz; duration: the motion plus 1 s
axes:
  travel.max_speed: {linspace: [0.1, 0.55, 40]}       # m/s, the hoisting speed
  excitation.frequency: {linspace: [5.0, 25.0, 25]}   # Hz
