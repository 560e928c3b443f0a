"""Constants shared by the pusher task and its controller: geometry, limits, layout.

The task checks these against ``assets/pusher.xml`` at construction, so the controller's
nominal model and the simulated one cannot drift apart silently.
"""

from __future__ import annotations

import math

LINKS = (0.45, 0.35, 0.2)        # m, link lengths (joint to joint, link 3 to the tip centre)
TAU_MAX = (10.0, 6.0, 3.0)       # N m, motor gears: torque = TAU_MAX * ctrl, ctrl in [-1, 1]
HALF_SIZE = (0.05, 0.08)         # m, box half-extent along its body x (pushed face normal) and y
TIP_RADIUS = 0.02                # m
MASS = 1.0                       # kg, nominal box mass
FRICTION = 0.3                   # nominal box-floor Coulomb coefficient
GRAVITY = 9.81                   # m s^-2
START = (-0.1, 0.5, 0.0)         # box start pose (x m, y m, angle rad) of both policies
DURATION = 5.0                   # s, designed push duration (500 steps of 10 ms)
ELBOW = 1.0                      # +1: elbow on the clockwise side of the base-wrist line
TIP_HEADING_OFFSET = math.pi     # tip link heading = box angle + pi (pointing into the +x face)

# observation["observation"] layout, [18]:
Q = slice(0, 3)          # joint angles (rad)
QD = slice(3, 6)         # joint velocities (rad/s)
BIAS = slice(6, 9)       # MJX qfrc_bias of the arm joints (Coriolis/centrifugal, N m)
POSE = slice(9, 12)      # box pose (x, y, angle)
TWIST = slice(12, 15)    # box velocity (vx, vy, omega)
FORCE = slice(15, 17)    # world-frame force of the tip on the box, mean over the last step (N)
PHASE = 17               # t / DURATION, clipped to [0, 1]
OBS_SIZE = 18
