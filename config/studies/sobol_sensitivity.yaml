# A sampled study: Sobol sensitivity (SALib, Saltelli's scheme) of the down run's peak sensor
# amplitude to the car mass, the hoisting speed and the excitation frequency.
# 32 base samples x (3 axes + 2) = 160 cases; writes sobol.json and sobol.png.
#   ros2 run hoist_rig_sim study sobol_sensitivity.yaml --out sobol/
name: sobol_sensitivity
seed: 11
base:
  params_file: ../paper_rig.yaml
scenario:
  profile: down
  excitation: {amplitude: 5.0e-4, frequency: 10.0}
sampling:
  method: sobol                    # random | latin_hypercube | sobol
  samples: 32                      # sobol: a power of 2, N (axes + 2) cases
axes:
  car.mass: {range: [10.0, 20.0]}              # kg
  travel.max_speed: {range: [0.2, 0.55]}       # m/s
  excitation.frequency: {range: [8.0, 16.0]}   # Hz
