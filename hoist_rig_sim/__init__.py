"""hoist_rig_sim: an emulated laboratory hoisting test rig for ROS 2.

`hoist_rig_sim.model` (rope model) and `hoist_rig_sim.plant` (drive, exciter, accelerometer)
import no ROS; `hoist_rig_sim.nodes` and `hoist_rig_sim.tools` hold the executables.
"""

__version__ = '0.1.0'
