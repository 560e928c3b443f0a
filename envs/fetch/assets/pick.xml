<!-- Fetch-style pick-and-place scene, primitives only (the reference: gymnasium-robotics'
     FetchPickAndPlace-v4): the push scene's table and box and its gripper servo (see push.xml),
     with two driven fingers. The fingers carry the real Fetch finger joints' dynamics: 4 kg,
     armature 100, damping 1000, position servos of kp 30000 with targets in [0, 0.2] (the task
     sets target = opening + grip command, so 0 holds the opening and +-1 opens or closes
     fully, as Fetch's relative command does); the gripper body's 12 kg make the moving mass the
     blocked scenes' 20 kg. The pads are capsules (MJX's capsule-box collider is cheap; the real
     pads are boxes) with condim 4 and torsional friction 0.05, the pads' own values, and
     solref 0.01: the held box creeps down less. -->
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

    <body name="gripper" pos="1.3 0.75 0.6" gravcomp="1">
      <inertial pos="0 0 0" mass="12" diaginertia="0.1 0.1 0.1"/>
      <joint name="grip_x" type="slide" axis="1 0 0" range="-0.45 0.45" damping="2976"/>
      <joint name="grip_y" type="slide" axis="0 1 0" range="-0.5 0.5" damping="2976"/>
      <joint name="grip_z" type="slide" axis="0 0 1" range="-0.1873 0.45" damping="2976"/>
      <site name="grip" pos="0 0 0" size="0.006" rgba="0 1 0 1"/>
      <geom name="palm" type="box" pos="0 0 0.04" size="0.015 0.065 0.01" rgba=".3 .3 .35 1"/>
      <body name="finger_l" pos="0 0.008 0" gravcomp="1">
        <inertial pos="0 0 0.01" mass="4" diaginertia="0.1 0.1 0.1"/>
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 0.05" damping="1000" armature="100"/>
        <geom name="finger_l" type="capsule" pos="0 0 0.01" size="0.008 0.012" rgba=".2 .2 .8 1"/>
      </body>
      <body name="finger_r" pos="0 -0.008 0" gravcomp="1">
        <inertial pos="0 0 0.01" mass="4" diaginertia="0.1 0.1 0.1"/>
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 0.05" damping="1000" armature="100"/>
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
    <pair name="finger_l_object" geom1="finger_l" geom2="object" condim="4" friction="1 1 0.05 0.0001 0.0001" solref="0.01 1"/>
    <pair name="finger_r_object" geom1="finger_r" geom2="object" condim="4" friction="1 1 0.05 0.0001 0.0001" solref="0.01 1"/>
  </contact>
  <actuator>
    <position name="grip_x" joint="grip_x" kp="76880" ctrlrange="-0.45 0.45"/>
    <position name="grip_y" joint="grip_y" kp="76880" ctrlrange="-0.5 0.5"/>
    <position name="grip_z" joint="grip_z" kp="76880" ctrlrange="-0.1873 0.45"/>
    <position name="finger_l" joint="finger_l" kp="30000" ctrlrange="0 0.2"/>
    <position name="finger_r" joint="finger_r" kp="30000" ctrlrange="0 0.2"/>
  </actuator>
</mujoco>
