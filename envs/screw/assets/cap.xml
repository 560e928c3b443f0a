<!-- Bottle cap on a screw joint, primitives only, no contacts.
     The cap body carries a hinge and a slide about the same axis (its frame's z axis),
     coupled by the joint equality q_slide = pitch * q_hinge (polycoef 0 pitch 0 0 0).
     The "bottle" body is welded to the world; the task sets its orientation per episode
     (body_quat), which turns the screw axis h. The cap's inertia is the effective inertia of
     the grasped cap and hand about h; gravcomp cancels its weight (the Twist-RL report ignores
     mass).
     The hinge frictionloss is a placeholder: the task sets it every substep (breakaway,
     static or dynamic friction). The pitch, inertia and damping below are placeholders too: the
     task sets them from its config (the damping when it loads the model, the pitch and the
     inertia per episode in model_for). -->
<mujoco model="screw_cap">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" iterations="4" ls_iterations="16" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light pos="0 0 0.5" dir="0 0 -1"/>
    <body name="bottle" pos="0 0 0">
      <geom name="neck" type="cylinder" pos="0 0 -0.03" size="0.017 0.03" rgba=".3 .6 .3 .5"/>
      <body name="cap" pos="0 0 0" gravcomp="1">
        <inertial pos="0 0 0" mass="0.05" diaginertia="0.0005 0.0005 0.001"/>
        <joint name="cap_hinge" type="hinge" axis="0 0 1" damping="0.05" frictionloss="0.5"
               solimpfriction="0.999 0.999 0.001"/>
        <joint name="cap_slide" type="slide" axis="0 0 1"/>
        <geom name="cap" type="cylinder" size="0.02 0.008" rgba=".8 .2 .2 1"/>
        <geom name="tab" type="box" pos="0.02 0 0" size="0.003 0.002 0.008" rgba=".9 .9 .9 1"/>
        <site name="contact" pos="0.02 0 0" size="0.002"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="thread" joint1="cap_slide" joint2="cap_hinge" polycoef="0 0.000637 0 0 0"
           solimp="0.9999 0.9999 0.001"/>
  </equality>
  <actuator>
    <motor name="tau" joint="cap_hinge" gear="1"/>
  </actuator>
</mujoco>
