"""Command-line tools of the rig: offline runs, demonstration, comparison of recordings."""
