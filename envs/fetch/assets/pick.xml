<!-- Fetch-style pick-and-place scene: the push scene (same table, box, gripper servo) with
     fingers that can hold the 2 kg box while the gripper moves at full speed.
     The push fingers (kp 1000, 25 N at a 2.5 cm squeeze) drop the box on the first lift step:
     the stiff gripper servo accelerates at ~300 m/s^2 with the box attached, which asks
     2 kg * (g + 300) ~ 660 N of friction from the two fingers. Here, as on the real Fetch,
     the finger servos have kp 30000 (750 N each at the same squeeze); their mass is raised to
     0.2 kg so that the servo (omega ~ 390 rad/s) stays stable at the 2 ms step, with damping
     near critical; the finger-box pairs get condim 4 (torsional friction, as Fetch's
     fingers), so the box does not spin out of the grasp, and solref 0.01 (default 0.02):
     the held box then creeps down ~0.6 cm/s instead of ~1.3 cm/s (a stiffer 0.004 makes
     the 4-iteration solver eject the box). -->
<mujoco model="fetch_pick_and_place">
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
        <inertial pos="0 0 0.01" mass="0.2" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 0.05" damping="150"/>
        <geom name="finger_l" type="capsule" pos="0 0 0.01" size="0.008 0.012" rgba=".2 .2 .8 1"/>
      </body>
      <body name="finger_r" pos="0 -0.008 0">
        <inertial pos="0 0 0.01" mass="0.2" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 0.05" damping="150"/>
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
    <pair name="finger_l_object" geom1="finger_l" geom2="object" condim="4" friction="1 1 0.005 0.0001 0.0001" solref="0.01 1"/>
    <pair name="finger_r_object" geom1="finger_r" geom2="object" condim="4" friction="1 1 0.005 0.0001 0.0001" solref="0.01 1"/>
  </contact>
  <actuator>
    <position name="grip_x" joint="grip_x" kp="20000" ctrlrange="-0.45 0.45"/>
    <position name="grip_y" joint="grip_y" kp="20000" ctrlrange="-0.5 0.5"/>
    <position name="grip_z" joint="grip_z" kp="20000" ctrlrange="-0.188 0.45"/>
    <position name="finger_l" joint="finger_l" kp="30000" ctrlrange="0 0.05"/>
    <position name="finger_r" joint="finger_r" kp="30000" ctrlrange="0 0.05"/>
  </actuator>
</mujoco>
