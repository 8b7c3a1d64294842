# A one-axis study: the car mass of the paper's down run at 10 Hz excitation (11 cases).
# The car's weight sets the rope tension, so f_1 and the length at which it meets 10 Hz move
# with it.
#   ros2 run hoist_rig_sim study car_mass_sweep.yaml --out car_mass/
name: car_mass_sweep
seed: 7
base:
  params_file: ../paper_rig.yaml
scenario:
  profile: down
  excitation: {amplitude: 5.0e-4, frequency: 10.0}
  initial_amplitude: 1.0e-3        # m, the first mode's shape at rest at t = 0
axes:
  car.mass: {linspace: [5.0, 30.0, 11]}   # kg
