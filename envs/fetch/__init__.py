"""Fetch-style goal-conditioned tasks on a primitive Cartesian gripper."""
