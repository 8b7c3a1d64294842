"""Studies of the offline model at any scale: parameter sweeps and fits on Dask (no ROS)."""
