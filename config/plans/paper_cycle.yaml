# The paper's motion curves (Bao, Zhang, Zhu 2015, Fig. 5) as a vfd_controller plan:
# wait at the top, down to the bottom, pause, up to the top. Trapezoidal speed with the
# travel limits of config/paper_rig.yaml (0.55 m/s, 0.4 m/s^2); 0.8 m <-> 4.8 m.
#   ros2 run hoist_rig_sim vfd_controller --ros-args -p plan.type:=file \
#     -p plan.file:=$(ros2 pkg prefix hoist_rig_sim)/share/hoist_rig_sim/config/plans/paper_cycle.yaml
#
# Plan file format (msg_docs/vfd_controller.md):
#   name, repeat (times the steps run), profile (trapezoidal | s_curve),
#   speed m/s, acceleration m/s^2, jerk m/s^3 (optional; default the travel.* limits,
#   refused above them), steps: a list of
#     - rest: SECONDS            or  - rest: {duration: SECONDS, name: NAME}
#     - move: LENGTH | top | bottom
#       or - move: {to: LENGTH, name: NAME, speed: .., acceleration: .., jerk: .., profile: ..}
#   top / bottom are travel.min_length / travel.max_length.
name: paper_cycle
repeat: 1
profile: trapezoidal
steps:
  - rest: {duration: 1.0, name: wait}
  - move: {to: 4.8, name: down}
  - rest: {duration: 2.0, name: pause}
  - move: {to: 0.8, name: up}
