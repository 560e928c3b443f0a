"""Planar three-link arm pushing a box along a designed trajectory (seed 000)."""
