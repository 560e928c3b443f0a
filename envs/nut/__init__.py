"""Nut assembly: a gripper with position and yaw control puts an octagonal nut on a peg."""
