"""Recording of rig runs as rosbag2 bags with MCAP storage (no ROS import)."""

from hoist_rig_sim.recording.bag_writer import BagWriter, RecordingError

__all__ = ['BagWriter', 'RecordingError']
