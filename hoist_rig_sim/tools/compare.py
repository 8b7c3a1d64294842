"""`compare`: Compares recordings with each other or with the offline model; report and plots."""

import sys

from hoist_rig_sim._pending import run_pending


def main() -> int:
    """Entry point of `ros2 run hoist_rig_sim compare`."""
    return run_pending(
        'compare',
        'Compares recordings with each other or with the offline model; report and plots.',
    )


if __name__ == '__main__':
    sys.exit(main())
