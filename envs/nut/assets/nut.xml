<!-- Nut assembly, primitives only (after robosuite's NutAssembly with its round nut): a
     gravity-compensated parallel gripper on three world-aligned slides and a yaw hinge, all
     driven by position servos; an octagonal nut of eight box walls around an octagonal hole
     (inner apothem 22 mm, outer 34 mm, 30 mm tall) with a box handle tab on its +x face; a
     capsule peg (radius 12 mm, top 66 mm above the table) fixed to the table. The task
     (envs/nut/task.py) drops the nut at a random position and yaw. Contacts are explicit pairs
     only: nut-table (four alternate walls and the tab), nut-peg (the walls), finger-nut (every
     nut geom) and finger-table. The servos: the gripper's 2.2 kg moving mass with kp 8500 and
     damping 328 (a natural frequency of 62 rad/s, damping ratio 1.2), the yaw hinge's the same
     frequency on its 0.0106 kg m^2; the fingers 0.1 kg each with kp 200 (about 6 N of grip on
     the nut's flats with the fingers commanded shut) and critical damping. The finger-nut pairs
     have solref 0.004 (the default 0.02 is too soft for the light nut against the finger
     servos: at 21 N of grip the pads passed through its walls). -->
<mujoco model="nut_assembly">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" iterations="4" ls_iterations="8" cone="pyramidal" integrator="Euler"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".45 .45 .45" rgb2=".55 .55 .55" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
    <material name="table" rgba=".6 .45 .3 1"/>
    <material name="nut" rgba=".75 .6 .2 1"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="wall">
      <geom type="box" size="0.006 0.0141 0.015" material="nut"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 2.0" dir="0 0 -1" diffuse=".8 .8 .8"/>
    <geom name="floor" type="plane" size="3 3 .1" material="grid"/>
    <geom name="table_vis" type="box" pos="0 0 0.4" size="0.4 0.4 0.3999" material="table"/>
    <!-- The table top collides as an infinite plane (its size only draws it). -->
    <geom name="table" type="plane" pos="0 0 0.8" size="0.4 0.4 0.01" rgba="0 0 0 0"/>
    <body name="peg" pos="0.23 -0.1 0.8">
      <geom name="peg" type="capsule" fromto="0 0 0 0 0 0.054" size="0.012" rgba=".5 .5 .55 1"/>
    </body>

    <body name="gripper" pos="-0.1 0 1.0" gravcomp="1">
      <inertial pos="0 0 0" mass="2" diaginertia="0.01 0.01 0.01"/>
      <joint name="grip_x" type="slide" axis="1 0 0" range="-0.5 0.5" damping="328"/>
      <joint name="grip_y" type="slide" axis="0 1 0" range="-0.5 0.5" damping="328"/>
      <joint name="grip_z" type="slide" axis="0 0 1" range="-0.2 0.3" damping="328"/>
      <joint name="grip_yaw" type="hinge" axis="0 0 1" range="-6.2832 6.2832" damping="1.58"/>
      <site name="grip" pos="0 0 0" size="0.005" rgba="0 1 0 1"/>
      <geom name="palm" type="box" pos="0 0 0.03" size="0.012 0.065 0.008" rgba=".3 .3 .35 1"/>
      <body name="finger_l" pos="0 0.008 0" gravcomp="1">
        <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 0.045" damping="9"/>
        <geom name="finger_l" type="capsule" size="0.006 0.01" rgba=".2 .2 .8 1"/>
        <geom name="finger_l_link" type="box" pos="0 0 0.02" size="0.005 0.005 0.012" rgba=".2 .2 .8 1"/>
      </body>
      <body name="finger_r" pos="0 -0.008 0" gravcomp="1">
        <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 0.045" damping="9"/>
        <geom name="finger_r" type="capsule" size="0.006 0.01" rgba=".2 .2 .8 1"/>
        <geom name="finger_r_link" type="box" pos="0 0 0.02" size="0.005 0.005 0.012" rgba=".2 .2 .8 1"/>
      </body>
    </body>

    <body name="nut" pos="-0.11 -0.17 0.815">
      <freejoint name="nut"/>
      <geom name="nut_wall0" class="wall" pos="0.028 0 0" euler="0 0 0"/>
      <geom name="nut_wall1" class="wall" pos="0.019799 0.019799 0" euler="0 0 0.785398"/>
      <geom name="nut_wall2" class="wall" pos="0 0.028 0" euler="0 0 1.570796"/>
      <geom name="nut_wall3" class="wall" pos="-0.019799 0.019799 0" euler="0 0 2.356194"/>
      <geom name="nut_wall4" class="wall" pos="-0.028 0 0" euler="0 0 3.141593"/>
      <geom name="nut_wall5" class="wall" pos="-0.019799 -0.019799 0" euler="0 0 3.926991"/>
      <geom name="nut_wall6" class="wall" pos="0 -0.028 0" euler="0 0 4.712389"/>
      <geom name="nut_wall7" class="wall" pos="0.019799 -0.019799 0" euler="0 0 5.497787"/>
      <geom name="nut_tab" type="box" pos="0.059 0 -0.009" size="0.025 0.008 0.006" material="nut"/>
      <site name="nut" pos="0 0 0" size="0.004" rgba="1 0 0 1"/>
    </body>
  </worldbody>
  <contact>
    <pair geom1="nut_wall0" geom2="table" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall2" geom2="table" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall4" geom2="table" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall6" geom2="table" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="nut_tab" geom2="table" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall0" geom2="peg" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall1" geom2="peg" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall2" geom2="peg" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall3" geom2="peg" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall4" geom2="peg" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall5" geom2="peg" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall6" geom2="peg" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="nut_wall7" geom2="peg" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="finger_l" geom2="nut_wall0" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_l" geom2="nut_wall1" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_l" geom2="nut_wall2" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_l" geom2="nut_wall3" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_l" geom2="nut_wall4" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_l" geom2="nut_wall5" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_l" geom2="nut_wall6" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_l" geom2="nut_wall7" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_l" geom2="nut_tab" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_r" geom2="nut_wall0" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_r" geom2="nut_wall1" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_r" geom2="nut_wall2" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_r" geom2="nut_wall3" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_r" geom2="nut_wall4" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_r" geom2="nut_wall5" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_r" geom2="nut_wall6" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_r" geom2="nut_wall7" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_r" geom2="nut_tab" friction="1 1 0.005 0.0001 0.0001" solref="0.004 1"/>
    <pair geom1="finger_l" geom2="table" friction="1 1 0.005 0.0001 0.0001"/>
    <pair geom1="finger_r" geom2="table" friction="1 1 0.005 0.0001 0.0001"/>
  </contact>
  <actuator>
    <position name="grip_x" joint="grip_x" kp="8500" ctrlrange="-0.5 0.5"/>
    <position name="grip_y" joint="grip_y" kp="8500" ctrlrange="-0.5 0.5"/>
    <position name="grip_z" joint="grip_z" kp="8500" ctrlrange="-0.2 0.3"/>
    <position name="grip_yaw" joint="grip_yaw" kp="40.7" ctrlrange="-6.2832 6.2832"/>
    <position name="finger_l" joint="finger_l" kp="200" ctrlrange="0 0.045"/>
    <position name="finger_r" joint="finger_r" kp="200" ctrlrange="0 0.045"/>
  </actuator>
</mujoco>
