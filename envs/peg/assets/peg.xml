<!-- Two-arm peg-in-hole, primitives only (after robosuite's TwoArmPegInHole). Each arm is a
     floating hand: a gravity-compensated free body welded to a mocap target, which the task
     sets every control step to the hand's current pose plus the action's change (a pose
     servo, what robosuite's OSC_POSE does with delta commands). Hand 0 holds a capsule peg
     (radius 15 mm, 0.26 m from its base at the hand to its tip, along the hand's z axis);
     hand 1 holds a square panel (0.24 m wide, 40 mm thick) by its lower edge: four boxes
     around a 50 mm square opening whose centre lies 0.15 m along the hand's x axis, the
     panel's normal along the hand's z. The task (envs/peg/task.py) places both hands and, per
     episode, the peg in its hand (a grasp error: the peg geom's pos and quat). Contacts
     are explicit pairs only: the peg against each of the four boxes. The welds' default
     solref (0.02 s) gives the hands a stiff, slightly compliant grip on their targets. -->
<mujoco model="peg_in_hole">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" iterations="4" ls_iterations="8" cone="pyramidal" integrator="Euler"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".45 .45 .45" rgb2=".55 .55 .55" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
    <material name="panel" rgba=".3 .55 .75 1"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light pos="0 0 2.5" dir="0 0 -1" diffuse=".8 .8 .8"/>
    <geom name="floor" type="plane" size="3 3 .1" material="grid"/>

    <body name="peg_target" mocap="true" pos="-0.3 0 1" quat="0.70710678 0 0.70710678 0"/>
    <body name="hole_target" mocap="true" pos="0.25 0 0.85" quat="0.70710678 0 -0.70710678 0"/>

    <body name="peg_hand" pos="-0.3 0 1" quat="0.70710678 0 0.70710678 0" gravcomp="1">
      <freejoint name="peg_hand"/>
      <inertial pos="0 0 0.05" mass="1" diaginertia="0.05 0.05 0.05"/>
      <site name="peg_hand" pos="0 0 0" size="0.008" rgba="0 1 0 1"/>
      <geom name="peg_palm" type="box" pos="0 0 -0.02" size="0.03 0.03 0.012" rgba=".3 .3 .35 1"/>
      <geom name="peg" type="capsule" pos="0 0 0.13" size="0.015 0.115" rgba=".8 .4 .2 1"/>
    </body>

    <body name="hole_hand" pos="0.25 0 0.85" quat="0.70710678 0 -0.70710678 0" gravcomp="1">
      <freejoint name="hole_hand"/>
      <inertial pos="0.15 0 0" mass="1" diaginertia="0.05 0.05 0.05"/>
      <site name="hole_hand" pos="0 0 0" size="0.008" rgba="0 1 0 1"/>
      <site name="hole" pos="0.15 0 0" size="0.006" rgba="1 0 0 1"/>
      <geom name="hole_palm" type="box" pos="0 0 -0.03" size="0.012 0.03 0.012" rgba=".3 .3 .35 1"/>
      <!-- the panel: x in [0.03, 0.27], y in [-0.12, 0.12], z in [-0.02, 0.02]; the opening
           x in [0.125, 0.175], y in [-0.025, 0.025] -->
      <geom name="panel_low" type="box" pos="0.0775 0 0" size="0.0475 0.12 0.02" material="panel"/>
      <geom name="panel_high" type="box" pos="0.2225 0 0" size="0.0475 0.12 0.02" material="panel"/>
      <geom name="panel_left" type="box" pos="0.15 0.0725 0" size="0.025 0.0475 0.02" material="panel"/>
      <geom name="panel_right" type="box" pos="0.15 -0.0725 0" size="0.025 0.0475 0.02" material="panel"/>
    </body>
  </worldbody>
  <equality>
    <weld name="peg_servo" body1="peg_hand" body2="peg_target" relpose="0 0 0 1 0 0 0"/>
    <weld name="hole_servo" body1="hole_hand" body2="hole_target" relpose="0 0 0 1 0 0 0"/>
  </equality>
  <contact>
    <pair geom1="peg" geom2="panel_low" condim="3" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="peg" geom2="panel_high" condim="3" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="peg" geom2="panel_left" condim="3" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="peg" geom2="panel_right" condim="3" friction="0.5 0.5 0.005 0.0001 0.0001"/>
  </contact>
</mujoco>
