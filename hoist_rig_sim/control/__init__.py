"""ROS-free logic of the frequency-converter controller: motion plans, speed commands."""

from hoist_rig_sim.control.motion_plan import (
    CyclePlan,
    PlanSegment,
    Rest,
    SpeedCommander,
    build_cycle_plan,
)

__all__ = ['CyclePlan', 'PlanSegment', 'Rest', 'SpeedCommander', 'build_cycle_plan']
