<mujoco model="blair_hoist">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0001" integrator="implicitfast" gravity="0 0 -9.8100000000000005">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <default class="rope_node"><joint type="slide" axis="0 0 1"/></default>
  </default>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <asset><material name="steel" rgba="0.6 0.62 0.65 1"/><material name="skip" rgba="0.85 0.55 0.1 1"/><material name="rail" rgba="0.3 0.3 0.3 1"/></asset>
  <worldbody>
    <light name="top" pos="0 0.54533008588991072 3.5" dir="0 0 -1" directional="true"/>
    <geom name="left_guide_rail" type="box" material="rail" pos="-0.22000000000000003 0 1.25" size="0.0060000000000000001 0.0060000000000000001 1.25"/>
    <geom name="right_guide_rail" type="box" material="rail" pos="0.22000000000000003 0 1.25" size="0.0060000000000000001 0.0060000000000000001 1.25"/>
    <body name="drum" pos="0 1.0906601717798214 1.4393398282201788">
      <joint name="drum_hinge" ref="0" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <geom name="drum_shell" type="cylinder" material="steel" euler="0 1.5708 0" size="0.10000000000000001 0.18000000000000002"/>
      <geom name="drum_marker" type="box" rgba="0.8 0.1 0.1 1" pos="0 0 0.10000000000000001" size="0.18400000000000002 0.005000000000000001 0.005000000000000001"/>
    </body>
    <body name="left_carriage" pos="-0.10000000000000001 0.029999999999999999 2.5">
      <site name="left_rope_sheave_side" pos="0 -0.014999999999999999 0.044999999999999998" size="0.0030000000000000001" group="3"/>
      <joint name="left_carriage_slide" ref="-2.924354984046877e-05" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1e-3 1e-3 1e-3"/>
      <geom name="left_carriage_block" type="box" material="rail" pos="0 0 -0.048000000000000001" size="0.040000000000000008 0.035999999999999997 0.012"/>
      <body name="left_sheave">
        <joint name="left_sheave_hinge" ref="-0.0012577368263697322" type="hinge" axis="1 0 0"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.0050000000000000001 0.0050000000000000001 0.0050000000000000001"/>
        <geom name="left_sheave_wheel" type="cylinder" material="steel" euler="0 1.5708 0" size="0.029999999999999999 0.020000000000000004"/>
        <geom name="left_sheave_spoke" type="box" rgba="0.8 0.1 0.1 1" size="0.022000000000000002 0.027 0.0023999999999999998"/>
        <body name="left_rope_end">
          <joint name="left_rope_end_slide" ref="-9.536334214382323e-05" type="slide" axis="0 0 1" armature="0.5"/>
          <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
        </body>
      </body>
    </body>
    <body name="left_rotor" pos="-0.10000000000000001 0.029999999999999999 2.395">
      <joint name="left_rotor_hinge" ref="0" type="hinge" axis="0 0 1" damping="0.001" frictionloss="0.10000000000000001" solreffriction="0.00020000000000000001 1" solimpfriction="0.99 0.999 0.001 0.5 2"/>
      <inertial pos="0 0 0" mass="1" diaginertia="4.0000000000000003e-05 4.0000000000000003e-05 4.0000000000000003e-05"/>
      <geom name="left_motor_can" type="cylinder" rgba="0.15 0.2 0.5 1" size="0.017999999999999999 0.017999999999999999"/>
    </body>
    <body name="right_carriage" pos="0.10000000000000001 0.029999999999999999 2.5">
      <site name="right_rope_sheave_side" pos="0 -0.014999999999999999 0.044999999999999998" size="0.0030000000000000001" group="3"/>
      <joint name="right_carriage_slide" ref="-2.9243549840468773e-05" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1e-3 1e-3 1e-3"/>
      <geom name="right_carriage_block" type="box" material="rail" pos="0 0 -0.048000000000000001" size="0.040000000000000008 0.035999999999999997 0.012"/>
      <body name="right_sheave">
        <joint name="right_sheave_hinge" ref="-0.0012577368263697326" type="hinge" axis="1 0 0"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.0050000000000000001 0.0050000000000000001 0.0050000000000000001"/>
        <geom name="right_sheave_wheel" type="cylinder" material="steel" euler="0 1.5708 0" size="0.029999999999999999 0.020000000000000004"/>
        <geom name="right_sheave_spoke" type="box" rgba="0.8 0.1 0.1 1" size="0.022000000000000002 0.027 0.0023999999999999998"/>
        <body name="right_rope_end">
          <joint name="right_rope_end_slide" ref="-9.5363342143823244e-05" type="slide" axis="0 0 1" armature="0.5"/>
          <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
        </body>
      </body>
    </body>
    <body name="right_rotor" pos="0.10000000000000001 0.029999999999999999 2.395">
      <joint name="right_rotor_hinge" ref="0" type="hinge" axis="0 0 1" damping="0.001" frictionloss="0.10000000000000001" solreffriction="0.00020000000000000001 1" solimpfriction="0.99 0.999 0.001 0.5 2"/>
      <inertial pos="0 0 0" mass="1" diaginertia="4.0000000000000003e-05 4.0000000000000003e-05 4.0000000000000003e-05"/>
      <geom name="right_motor_can" type="cylinder" rgba="0.15 0.2 0.5 1" size="0.017999999999999999 0.017999999999999999"/>
    </body>
    <body name="skip" pos="0 0 0">
      <site name="right_rope_skip_site" pos="0.10000000000000001 0 0" size="0.0030000000000000001" rgba="1 0.5 0.05 1"/>
      <site name="left_rope_skip_site" pos="-0.10000000000000001 0 0" size="0.0030000000000000001" rgba="0.12 0.47 0.71 1"/>
      <joint name="skip_slide" ref="-0.00011311944214382323" type="slide" axis="0 0 1" damping="2" frictionloss="0" solreffriction="0.00020000000000000001 1" solimpfriction="0.99 0.999 0.001 0.5 2"/>
      <joint name="skip_roll" ref="-1.2152471001797934e-20" type="hinge" axis="0 -1 0" stiffness="500" damping="1"/>
      <inertial pos="0 0 0" mass="3.6200000000000001" diaginertia="0.039 0.039 0.039"/>
      <geom name="skip_body" type="box" material="skip" pos="0 0 -0.18000000000000002" size="0.18000000000000002 0.10000000000000001 0.18000000000000002"/>
    </body>
    <site name="left_rope_drum_site" pos="-0.10000000000000001 1.1579939802154178 1.5132732999468494" size="0.0030000000000000001" rgba="0.12 0.47 0.71 1"/>
    <site name="right_rope_drum_site" pos="0.10000000000000001 1.15800022011795 1.5132811427190334" size="0.0030000000000000001" rgba="1 0.5 0.05 1"/>
  </worldbody>
  <tendon>
    <fixed name="left_vertical_segment0" armature="0.00083333333333333339"><joint joint="left_sheave_hinge" coef="0.029999999999999999"/><joint joint="left_carriage_slide" coef="1"/><joint joint="left_rope_end_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment0" armature="0.00083333333333333339"><joint joint="right_sheave_hinge" coef="0.029999999999999999"/><joint joint="right_carriage_slide" coef="1"/><joint joint="right_rope_end_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment0_mass" armature="0.01"><joint joint="left_sheave_hinge" coef="0.014999999999999999"/><joint joint="left_carriage_slide" coef="0.5"/><joint joint="left_rope_end_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment0_mass" armature="0.01"><joint joint="right_sheave_hinge" coef="0.014999999999999999"/><joint joint="right_carriage_slide" coef="0.5"/><joint joint="right_rope_end_slide" coef="0.5"/></fixed>
    <fixed name="left_catenary_segment0" armature="0.00050000000000000001"><joint joint="drum_hinge" coef="0.10000000000000001"/><joint joint="left_sheave_hinge" coef="-0.029999999999999999"/><joint joint="left_carriage_slide" coef="0.70710678118654746"/></fixed>
    <fixed name="right_catenary_segment0" armature="0.00050000000000000001"><joint joint="drum_hinge" coef="0.10001"/><joint joint="right_sheave_hinge" coef="-0.029999999999999999"/><joint joint="right_carriage_slide" coef="0.70710678118654746"/></fixed>
    <fixed name="left_catenary_segment0_mass" armature="0.0060000000000000001"><joint joint="drum_hinge" coef="0.050000000000000003"/><joint joint="left_sheave_hinge" coef="0.014999999999999999"/><joint joint="left_carriage_slide" coef="-0.35355339059327373"/></fixed>
    <fixed name="right_catenary_segment0_mass" armature="0.0060000000000000001"><joint joint="drum_hinge" coef="0.050005000000000001"/><joint joint="right_sheave_hinge" coef="0.014999999999999999"/><joint joint="right_carriage_slide" coef="-0.35355339059327373"/></fixed>
    <fixed name="left_tension_link" ><joint joint="left_rope_end_slide" coef="1"/><joint joint="skip_slide" coef="-1"/><joint joint="skip_roll" coef="0.10000000000000001"/></fixed>
    <fixed name="left_ema_link" stiffness="2000000" damping="200" springlength="0"><joint joint="left_rotor_hinge" coef="7.9577471545947689e-05"/><joint joint="left_carriage_slide" coef="-1"/></fixed>
    <fixed name="left_static_weight" ><joint joint="drum_hinge" coef="0.0020810152570320097"/><joint joint="left_sheave_hinge" coef="0.00062430457710960284"/><joint joint="left_carriage_slide" coef="-0.029430000000000005"/><joint joint="left_rope_end_slide" coef="-4.9050000000000002"/></fixed>
    <fixed name="left_vertical_rope_weight" ><joint joint="left_sheave_hinge" coef="-0.014999999999999999"/><joint joint="left_carriage_slide" coef="-0.5"/><joint joint="left_rope_end_slide" coef="-0.5"/></fixed>
    <fixed name="right_tension_link" ><joint joint="right_rope_end_slide" coef="1"/><joint joint="skip_slide" coef="-1"/><joint joint="skip_roll" coef="-0.10000000000000001"/></fixed>
    <fixed name="right_ema_link" stiffness="2000000" damping="200" springlength="0"><joint joint="right_rotor_hinge" coef="7.9577471545947689e-05"/><joint joint="right_carriage_slide" coef="-1"/></fixed>
    <fixed name="right_static_weight" ><joint joint="drum_hinge" coef="0.0020812233585577127"/><joint joint="right_sheave_hinge" coef="0.00062430457710960284"/><joint joint="right_carriage_slide" coef="-0.029430000000000005"/><joint joint="right_rope_end_slide" coef="-4.9050000000000002"/></fixed>
    <fixed name="right_vertical_rope_weight" ><joint joint="right_sheave_hinge" coef="-0.014999999999999999"/><joint joint="right_carriage_slide" coef="-0.5"/><joint joint="right_rope_end_slide" coef="-0.5"/></fixed>
    <spatial name="left_rope_display" width="0.0030000000000000001" rgba="0.12 0.47 0.71 1"><site site="left_rope_drum_site"/><geom geom="left_sheave_wheel" sidesite="left_rope_sheave_side"/><site site="left_rope_skip_site"/></spatial>
    <spatial name="right_rope_display" width="0.0030000000000000001" rgba="1 0.5 0.05 1"><site site="right_rope_drum_site"/><geom geom="right_sheave_wheel" sidesite="right_rope_sheave_side"/><site site="right_rope_skip_site"/></spatial>
  </tendon>
  <actuator>
    <general name="drum_servo" group="3" joint="drum_hinge" gainprm="15791.367041742973" biastype="affine" biasprm="4.5437431167309104 -15791.367041742973 -175.92918860102841"/>
    <general name="left_ema_motor" biastype="affine" biasprm="0.0024240914118045902 0 0" joint="left_rotor_hinge" gear="1.9199999999999999" dyntype="filterexact" actearly="true" dynprm="0.00050000000000000001" gainprm="1" ctrllimited="true" ctrlrange="-3.0024240914118048 2.9975759085881952"/>
    <general name="right_ema_motor" biastype="affine" biasprm="0.0024240914118045906 0 0" joint="right_rotor_hinge" gear="1.9199999999999999" dyntype="filterexact" actearly="true" dynprm="0.00050000000000000001" gainprm="1" ctrllimited="true" ctrlrange="-3.0024240914118048 2.9975759085881952"/>
    <motor name="left_resistance_fault" group="3" joint="left_rotor_hinge" gear="1"/>
    <motor name="right_resistance_fault" group="3" joint="right_rotor_hinge" gear="1"/>
    <general name="left_static_weight" group="3" tendon="left_static_weight" gainprm="0" biastype="affine" biasprm="1 0 0"/>
    <general name="right_static_weight" group="3" tendon="right_static_weight" gainprm="0" biastype="affine" biasprm="1 0 0"/>
    <general name="left_vertical_rope_weight" group="3" tendon="left_vertical_rope_weight" gainprm="0" biastype="affine" biasprm="0.098100000000000007 0 0"/>
    <general name="right_vertical_rope_weight" group="3" tendon="right_vertical_rope_weight" gainprm="0" biastype="affine" biasprm="0.098100000000000007 0 0"/>
    <general name="skip_load_offset" group="3" joint="skip_roll" gainprm="0" biastype="affine" biasprm="-0 0 0"/>
    <motor name="skip_guide_drag" joint="skip_slide" gear="1" group="4"/>
    <general name="left_vertical_segment0_force" tendon="left_vertical_segment0" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -800000 -16" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment0_force" tendon="right_vertical_segment0" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -800000 -16" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_catenary_segment0_force" tendon="left_catenary_segment0" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -1333333.3333333333 -26.666666666666668" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_catenary_segment0_force" tendon="right_catenary_segment0" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -1333333.3333333333 -26.666666666666668" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_tension_link_force" tendon="left_tension_link" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -1000000 -70" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_tension_link_force" tendon="right_tension_link" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -1000000 -70" forcelimited="true" forcerange="0 1e+30" group="4"/>
  </actuator>
  <sensor>
    <tendonpos name="left_tension_sensor_stretch" tendon="left_tension_link"/>
    <tendonvel name="left_tension_sensor_rate" tendon="left_tension_link"/>
    <tendonpos name="left_ema_force_stretch" tendon="left_ema_link"/>
    <tendonvel name="left_ema_force_rate" tendon="left_ema_link"/>
    <jointpos name="left_rotor_angle" joint="left_rotor_hinge"/>
    <jointvel name="left_rotor_speed" joint="left_rotor_hinge"/>
    <jointpos name="left_carriage_position" joint="left_carriage_slide"/>
    <jointvel name="left_carriage_velocity" joint="left_carriage_slide"/>
    <tendonpos name="right_tension_sensor_stretch" tendon="right_tension_link"/>
    <tendonvel name="right_tension_sensor_rate" tendon="right_tension_link"/>
    <tendonpos name="right_ema_force_stretch" tendon="right_ema_link"/>
    <tendonvel name="right_ema_force_rate" tendon="right_ema_link"/>
    <jointpos name="right_rotor_angle" joint="right_rotor_hinge"/>
    <jointvel name="right_rotor_speed" joint="right_rotor_hinge"/>
    <jointpos name="right_carriage_position" joint="right_carriage_slide"/>
    <jointvel name="right_carriage_velocity" joint="right_carriage_slide"/>
    <actuatorfrc name="left_load_cell" actuator="left_tension_link_force"/>
    <actuatorfrc name="right_load_cell" actuator="right_tension_link_force"/>
  </sensor>
  <keyframe>
    <key name="static" qpos="0 -2.924354984046877e-05 -0.0012577368263697322 -9.536334214382323e-05 0 -2.9243549840468773e-05 -0.0012577368263697326 -9.5363342143823244e-05 0 -0.00011311944214382323 -1.2152471001797934e-20" act="0 0" ctrl="0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
