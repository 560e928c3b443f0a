<!-- Fetch-style push scene, primitives only.
     A Cartesian two-finger gripper (three slide joints driven by stiff position servos, the
     stand-in for Fetch's mocap weld), a table whose top is a plane at z = 0.4, and a 5 cm box.
     Contacts are pruned to explicit pairs: box-table and finger-box only (the gripper's
     height is clamped above the table by the task, so finger-table contacts never occur). -->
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

    <body name="gripper" pos="1.3 0.75 0.6">
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <joint name="grip_x" type="slide" axis="1 0 0" range="-0.45 0.45" damping="280"/>
      <joint name="grip_y" type="slide" axis="0 1 0" range="-0.5 0.5" damping="280"/>
      <joint name="grip_z" type="slide" axis="0 0 1" range="-0.188 0.45" damping="280"/>
      <site name="grip" pos="0 0 0" size="0.006" rgba="0 1 0 1"/>
      <geom name="palm" type="box" pos="0 0 0.04" size="0.015 0.065 0.01" rgba=".3 .3 .35 1"/>
      <body name="finger_l" pos="0 0.008 0">
        <inertial pos="0 0 0.01" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 0.05" damping="30"/>
        <geom name="finger_l" type="capsule" pos="0 0 0.01" size="0.008 0.012" rgba=".2 .2 .8 1"/>
      </body>
      <body name="finger_r" pos="0 -0.008 0">
        <inertial pos="0 0 0.01" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 0.05" damping="30"/>
        <geom name="finger_r" type="capsule" pos="0 0 0.01" size="0.008 0.012" rgba=".2 .2 .8 1"/>
      </body>
    </body>

    <body name="object" pos="1.3 0.75 0.425">
      <joint name="object" type="free" damping="0.01"/>
      <geom name="object" type="box" size="0.025 0.025 0.025" mass="2" rgba=".9 .6 .1 1"/>
    </body>
  </worldbody>
  <contact>
    <pair name="object_table" geom1="object" geom2="table_top" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    <pair name="finger_l_object" geom1="finger_l" geom2="object" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    <pair name="finger_r_object" geom1="finger_r" geom2="object" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
  </contact>
  <actuator>
    <position name="grip_x" joint="grip_x" kp="20000" ctrlrange="-0.45 0.45"/>
    <position name="grip_y" joint="grip_y" kp="20000" ctrlrange="-0.5 0.5"/>
    <position name="grip_z" joint="grip_z" kp="20000" ctrlrange="-0.188 0.45"/>
    <position name="finger_l" joint="finger_l" kp="1000" ctrlrange="0 0.05"/>
    <position name="finger_r" joint="finger_r" kp="1000" ctrlrange="0 0.05"/>
  </actuator>
</mujoco>
