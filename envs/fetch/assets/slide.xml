<!-- Fetch-style slide scene, primitives only (the reference: gymnasium-robotics' FetchSlide-v4).
     The push scene's gripper (servo, blocked fingers) over a long, low-friction table
     (half-extents 0.625 x 0.45 centred at (1.324, 0.750), top a plane at z = 0.4) and a puck:
     a cylinder of radius 0.025, half-height 0.02, 2 kg. MJX has no box-cylinder collider, so
     the closed finger pads' flat face is a capsule lying along y (radius 0.0135, the pads' half
     depth; its straight part 3 cm, the pads' width): a strike along x pushes the puck along
     x wherever the face meets it, as a flat face does. A second capsule,
     reaching the real pads' bottom (1.85 cm below the grip site), meets the table with the
     real pads' contact (friction 1, solref 0.015, solimp 0.945 0.97 0.0055, margin 0.001: the
     pads' and the table's mixed as MuJoCo mixes them): the gripper rests on the table pressed, as the real one does at the reset,
     and drags along it. Puck-table friction 0.1 (the real table's and puck's); finger-puck 1,
     condim 4, torsional 0.05 (the pads').
     The real puck rests 6.5 mm deep in the real table (C MuJoCo's cylinder-box contact): its
     observed centre is at z 0.4135, not 0.42. The task observes the puck (and sets the goals)
     6.5 mm below its centre, so the observed position reads as the real one at rest.
     Reach: as on the real arm with its base moved (x 0.99 at the reset), grip x <= 1.43, so
     the puck must be struck and left to slide to the far goals. -->
<mujoco model="fetch_slide">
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
    <body name="table" pos="1.324 0.750 0.2">
      <geom name="table_vis" type="box" size="0.625 0.45 0.1999" material="table"/>
    </body>
    <geom name="table_top" type="plane" pos="1.324 0.750 0.4" size="0.625 0.45 0.01" rgba="0 0 0 0"/>
    <site name="target" pos="1.7 0.75 0.42" size="0.02" rgba="1 0 0 0.6"/>

    <body name="gripper" pos="1.3 0.75 0.6" gravcomp="1">
      <inertial pos="0 0 0" mass="20" diaginertia="0.1 0.1 0.1"/>
      <joint name="grip_x" type="slide" axis="1 0 0" range="-1.03 0.13" damping="2976"/>
      <joint name="grip_y" type="slide" axis="0 1 0" range="-0.5 0.5" damping="2976"/>
      <joint name="grip_z" type="slide" axis="0 0 1" range="-0.25 0.45" damping="2976"/>
      <site name="grip" pos="0 0 0" size="0.006" rgba="0 1 0 1"/>
      <geom name="palm" type="box" pos="0 0 0.07" size="0.015 0.065 0.01" rgba=".3 .3 .35 1"/>
      <geom name="pads_bottom" type="capsule" pos="0 0 -0.005" size="0.0135 0.0149" euler="1.5707963 0 0" rgba=".2 .2 .8 1"/>
      <geom name="fingers" type="capsule" pos="0 0 0.0005" size="0.0135 0.0149" euler="1.5707963 0 0" rgba=".2 .2 .8 1"/>
    </body>

    <body name="object" pos="1.3 0.75 0.42">
      <joint name="object" type="free" damping="0.01"/>
      <geom name="object" type="cylinder" size="0.025 0.02" mass="2" rgba=".9 .6 .1 1"/>
    </body>
  </worldbody>
  <contact>
    <pair name="object_table" geom1="object" geom2="table_top" condim="3" friction="0.1 0.1 0.005 0.0001 0.0001"/>
    <pair name="fingers_table" geom1="pads_bottom" geom2="table_top" condim="3" friction="1 1 0.005 0.0001 0.0001" solref="0.015 1" solimp="0.945 0.97 0.0055" margin="0.001"/>
    <pair name="fingers_object" geom1="fingers" geom2="object" condim="4" friction="1 1 0.05 0.0001 0.0001"/>
  </contact>
  <actuator>
    <position name="grip_x" joint="grip_x" kp="76880" ctrlrange="-1.03 0.13"/>
    <position name="grip_y" joint="grip_y" kp="76880" ctrlrange="-0.5 0.5"/>
    <position name="grip_z" joint="grip_z" kp="76880" ctrlrange="-0.25 0.45"/>
  </actuator>
</mujoco>
