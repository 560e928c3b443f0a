"""Screw-cap tasks: a bottle cap on a helical joint (hinge + slide + joint equality)."""
