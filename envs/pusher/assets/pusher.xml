<!-- Planar three-link arm pushing a box on a plane (after Chen, Dai and Kövecses' pusher
     paper), primitives only.
     The arm moves in the horizontal plane z = 0.05 (joint axes vertical, so gravity loads
     no joint); each joint is driven by a torque motor whose ctrl in [-1, 1] is the
     normalised torque (gear = torque limit in N m). The tip is a sphere on link 3.
     The box moves on slide x / slide y / hinge z joints plus a slide z, which gives the floor
     contact a real normal load (m g) and with it Coulomb friction; roll and pitch are not
     modelled. Contacts are pruned to two explicit pairs: tip-box and box-floor.
     The box-floor contact is soft (solref 0.1): MuJoCo's convex contact model lifts a sliding
     body (normal velocity ~ mu |slip|), and with the default 0.02 s time constant the box
     hops off the floor every ~30 ms (friction std 1.4 N at 0.1 m/s); with 0.1 s the std is
     0.5 N around the Coulomb value 2.93 N (expected 2.94 N) at 1.2 mm rest penetration. -->
<mujoco model="pusher">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" iterations="4" ls_iterations="8" cone="elliptic" integrator="Euler"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".45 .45 .45" rgb2=".55 .55 .55" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0"/>
    <joint armature="0.01" damping="0.05"/>
  </default>
  <worldbody>
    <light pos="0 0.5 2.0" dir="0 0 -1" diffuse=".8 .8 .8"/>
    <geom name="floor" type="plane" size="2 2 .1" material="grid"/>

    <body name="link1" pos="0 0 0.05">
      <joint name="joint1" type="hinge" axis="0 0 1"/>
      <geom name="link1" type="capsule" fromto="0 0 0 0.45 0 0" size="0.02" mass="1.0" rgba=".3 .3 .8 1"/>
      <body name="link2" pos="0.45 0 0">
        <joint name="joint2" type="hinge" axis="0 0 1"/>
        <geom name="link2" type="capsule" fromto="0 0 0 0.35 0 0" size="0.018" mass="0.8" rgba=".3 .5 .8 1"/>
        <body name="link3" pos="0.35 0 0">
          <joint name="joint3" type="hinge" axis="0 0 1"/>
          <geom name="link3" type="capsule" fromto="0 0 0 0.2 0 0" size="0.015" mass="0.4" rgba=".3 .7 .8 1"/>
          <geom name="tip" type="sphere" pos="0.2 0 0" size="0.02" mass="0.05" rgba=".9 .2 .2 1"/>
          <site name="tip" pos="0.2 0 0" size="0.005"/>
        </body>
      </body>
    </body>

    <body name="object" pos="-0.1 0.5 0.05">
      <joint name="obj_x" type="slide" axis="1 0 0"/>
      <joint name="obj_y" type="slide" axis="0 1 0"/>
      <joint name="obj_z" type="slide" axis="0 0 1"/>
      <joint name="obj_yaw" type="hinge" axis="0 0 1"/>
      <geom name="object" type="box" size="0.05 0.08 0.05" mass="1.0" rgba=".9 .6 .1 1"/>
    </body>
  </worldbody>
  <contact>
    <pair name="tip_object" geom1="tip" geom2="object" condim="3" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair name="object_floor" geom1="floor" geom2="object" condim="3" friction="0.3 0.3 0.005 0.0001 0.0001" solref="0.1 1"/>
  </contact>
  <actuator>
    <motor name="tau1" joint="joint1" gear="10" ctrlrange="-1 1"/>
    <motor name="tau2" joint="joint2" gear="6" ctrlrange="-1 1"/>
    <motor name="tau3" joint="joint3" gear="3" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
