"""Recording of rig runs as rosbag2 bags with MCAP storage, and their repair (no ROS import)."""

from hoist_rig_sim.recording.bag_writer import BagWriter, RecordingError, run_context
from hoist_rig_sim.recording.metadata import OfferedQos

__all__ = ['BagWriter', 'OfferedQos', 'RecordingError', 'run_context']
