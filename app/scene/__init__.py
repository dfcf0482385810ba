"""The 3-D scene room: the robot's bodies, their poses sent to every page, trails and the
compare ghost."""
