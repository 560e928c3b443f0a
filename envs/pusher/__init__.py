"""Planar three-link arm pushing a box along a designed trajectory.

The task of Chen, Dai and Kövecses' pusher paper.
"""
