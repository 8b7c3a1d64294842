"""ROS 2 nodes of the rig: thin wrappers that declare parameters, wire topics, call the core."""
