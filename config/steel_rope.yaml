# The rig with a steel wire rope: the paper's Table 1 but E = 1e11 Pa.
# Read by rig_simulator, offline and compare (--params-file config/steel_rope.yaml).
# Numbers are written with a decimal point: PyYAML reads "1e12" without one as a string.
/**:
  ros__parameters:
    rope:
      linear_density: 0.042      # kg/m
      # Pa. Steel wire rope; the paper prints 1e12 (see paper_rig.yaml).
      youngs_modulus: 1.0e+11
      # m. Printed "3.2x10^3": the OCR lost the exponent's minus sign (the text says 3.2 mm).
      diameter: 3.2e-3
    car:
      mass: 15.0                 # kg, hoisting mass m
    gravity: 9.81                # m/s^2
    model:
      modes: 4                   # n, number of sine trial functions (paper: 4)
      nonlinearity: paper        # local 3/2 EA y_x^2 y_xx of Eq. (15); kirchhoff | none
    sensor:
      distance_above_car: 0.5    # m, accelerometer 0.5 m above the car (Figs. 6, 7, 9, 10)
    travel:
      min_length: 0.8            # m
      max_length: 4.8            # m
      max_speed: 0.55            # m/s
      max_acceleration: 0.4      # m/s^2
      # m/s^3, our extension for S-curve profiles (not in the paper).
      max_jerk: 2.0
# Table 1 also lists: excitation e(t) = 5x10^4 sin(pi t) m, again a lost minus sign:
# 5e-4 sin(pi t) m (offline --excitation-amplitude 5e-4 --excitation-frequency 0.5);
# total travel time 8 s, whereas the trapezoid with these limits takes 8.65 s over
# 0.8 -> 4.8 m (2 v/a + (D - v^2/a)/v), derived by the profile, not forced.
