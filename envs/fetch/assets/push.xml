<!-- Fetch-style push scene, primitives only (the reference: gymnasium-robotics' FetchPush-v4).
     The gripper is a body on three world-aligned slide joints, held by gravity compensation and
     driven by position servos whose target is reset every control step to the current grip
     position plus the commanded displacement, as Fetch's mocap weld is. The servo's stiffness
     and damping per unit of mass (omega 62 rad/s, damping ratio 1.2) make it realise the
     real gripper's measured 0.61 of the command in a first step from rest and 0.66 in later
     steps; its 20 kg of effective mass makes a 2 kg load change that little, as on the arm.
     The fingers are blocked closed (the real env pins them at 0 every step): one box of the two
     closed Fetch finger pads' extent, colliding with the box with condim 4 and torsional
     friction 0.05 (the pads' own values). The pads also meet the table with the real pads'
     contact (friction 1, solref 0.015, solimp 0.945 0.97 0.0055, margin 0.001: the pads' and
     the table's mixed as MuJoCo mixes them), so the table stops the gripper, which presses on it
     at the reset and drags when pushed along it, as the real one does; nothing else bounds
     its height from below. The table top collides as a plane (see the task: it drops to the
     floor once the object's centre has left the table's footprint). -->
<mujoco model="fetch_push">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" iterations="4" ls_iterations="4" cone="pyramidal" integrator="Euler"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".45 .45 .45" rgb2=".55 .55 .55" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
    <material name="table" rgba=".6 .45 .3 1"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light pos="1.3 0.75 2.0" dir="0 0 -1" diffuse=".8 .8 .8"/>
    <geom name="floor" type="plane" size="3 3 .1" material="grid"/>
    <body name="table" pos="1.3 0.75 0.2">
      <geom name="table_vis" type="box" size="0.25 0.35 0.1999" material="table"/>
    </body>
    <!-- A plane collides as an infinite one (its size only draws it): a box pushed past the
         table's edge stays at table height instead of falling as on the real Fetch (a plane
         keeps the box-table contact cheap in MJX; goals lie on the table). -->
    <geom name="table_top" type="plane" pos="1.3 0.75 0.4" size="0.25 0.35 0.01" rgba="0 0 0 0"/>
    <site name="target" pos="1.3 0.75 0.425" size="0.02" rgba="1 0 0 0.6"/>

    <body name="gripper" pos="1.3 0.75 0.6" gravcomp="1">
      <inertial pos="0 0 0" mass="20" diaginertia="0.1 0.1 0.1"/>
      <joint name="grip_x" type="slide" axis="1 0 0" range="-0.45 0.45" damping="2976"/>
      <joint name="grip_y" type="slide" axis="0 1 0" range="-0.5 0.5" damping="2976"/>
      <joint name="grip_z" type="slide" axis="0 0 1" range="-0.25 0.45" damping="2976"/>
      <site name="grip" pos="0 0 0" size="0.006" rgba="0 1 0 1"/>
      <geom name="palm" type="box" pos="0 0 0.07" size="0.015 0.065 0.01" rgba=".3 .3 .35 1"/>
      <geom name="fingers" type="box" pos="0 0 0.02" size="0.0135 0.0149 0.0385" rgba=".2 .2 .8 1"/>
    </body>

    <body name="object" pos="1.3 0.75 0.425">
      <joint name="object" type="free" damping="0.01"/>
      <geom name="object" type="box" size="0.025 0.025 0.025" mass="2" rgba=".9 .6 .1 1"/>
    </body>
  </worldbody>
  <contact>
    <pair name="object_table" geom1="object" geom2="table_top" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    <pair name="fingers_table" geom1="fingers" geom2="table_top" condim="3" friction="1 1 0.005 0.0001 0.0001" solref="0.015 1" solimp="0.945 0.97 0.0055" margin="0.001"/>
    <pair name="fingers_object" geom1="fingers" geom2="object" condim="4" friction="1 1 0.05 0.0001 0.0001"/>
  </contact>
  <actuator>
    <position name="grip_x" joint="grip_x" kp="76880" ctrlrange="-0.45 0.45"/>
    <position name="grip_y" joint="grip_y" kp="76880" ctrlrange="-0.5 0.5"/>
    <position name="grip_z" joint="grip_z" kp="76880" ctrlrange="-0.25 0.45"/>
  </actuator>
</mujoco>
