<mujoco model="blair_hoist">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.00016666666666666666" integrator="implicitfast" gravity="0 0 -9.8100000000000005">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <default class="rope_node"><joint type="slide" axis="0 0 1"/></default>
  </default>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <asset><material name="steel" rgba="0.6 0.62 0.65 1"/><material name="skip" rgba="0.85 0.55 0.1 1"/><material name="rail" rgba="0.3 0.3 0.3 1"/></asset>
  <worldbody>
    <light name="top" pos="0 27.941504294495534 1503" dir="0 0 -1" directional="true"/>
    <geom name="left_guide_rail" type="box" material="rail" pos="-0.66000000000000003 0 750" size="0.017999999999999999 0.017999999999999999 750"/>
    <geom name="right_guide_rail" type="box" material="rail" pos="0.66000000000000003 0 750" size="0.017999999999999999 0.017999999999999999 750"/>
    <body name="drum" pos="0 55.883008588991068 1446.9669914110088">
      <joint name="drum_hinge" ref="0" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1000000 1000000 1000000"/>
      <geom name="drum_shell" type="cylinder" material="steel" euler="0 1.5708 0" size="3.5499999999999998 0.54000000000000004"/>
      <geom name="drum_marker" type="box" rgba="0.8 0.1 0.1 1" pos="0 0 3.5499999999999998" size="0.55200000000000005 0.17749999999999999 0.17749999999999999"/>
    </body>
    <body name="left_carriage" pos="-0.29999999999999999 2.8500000000000001 1500">
      <site name="left_rope_sheave_side" pos="0 -1.425 4.2750000000000004" size="0.0089999999999999993" group="3"/>
      <joint name="left_carriage_slide" ref="-0.0032636871559672334" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="12500" diaginertia="1e-3 1e-3 1e-3"/>
      <geom name="left_carriage_block" type="box" material="rail" pos="0 0 -4.5600000000000005" size="0.12 3.4199999999999999 1.1400000000000001"/>
      <body name="left_sheave">
        <joint name="left_sheave_hinge" ref="-0.072177425156485855" type="hinge" axis="1 0 0"/>
        <inertial pos="0 0 0" mass="12500" diaginertia="60000 60000 60000"/>
        <geom name="left_sheave_wheel" type="cylinder" material="steel" euler="0 1.5708 0" size="2.8500000000000001 0.059999999999999998"/>
        <geom name="left_sheave_spoke" type="box" rgba="0.8 0.1 0.1 1" size="0.066000000000000003 2.5649999999999999 0.22800000000000001"/>
        <body name="left_rope_end">
          <joint name="left_rope_end_slide" ref="-3.3591633143693622" type="slide" axis="0 0 1" armature="500"/>
          <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
          <body name="left_vertical_node1" gravcomp="1">
            <joint name="left_vertical_node1_slide" ref="-0.46160261595864355" class="rope_node"/>
            <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
            <body name="left_vertical_node2" gravcomp="1">
              <joint name="left_vertical_node2_slide" ref="-0.70680306383042135" class="rope_node"/>
              <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
              <body name="left_vertical_node3" gravcomp="1">
                <joint name="left_vertical_node3_slide" ref="-0.94457069246728531" class="rope_node"/>
                <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                <body name="left_vertical_node4" gravcomp="1">
                  <joint name="left_vertical_node4_slide" ref="-1.1749055018692356" class="rope_node"/>
                  <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                  <body name="left_vertical_node5" gravcomp="1">
                    <joint name="left_vertical_node5_slide" ref="-1.397807492036272" class="rope_node"/>
                    <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                    <body name="left_vertical_node6" gravcomp="1">
                      <joint name="left_vertical_node6_slide" ref="-1.6132766629683946" class="rope_node"/>
                      <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                      <body name="left_vertical_node7" gravcomp="1">
                        <joint name="left_vertical_node7_slide" ref="-1.8213130146656034" class="rope_node"/>
                        <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                        <body name="left_vertical_node8" gravcomp="1">
                          <joint name="left_vertical_node8_slide" ref="-2.0219165471278986" class="rope_node"/>
                          <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                          <body name="left_vertical_node9" gravcomp="1">
                            <joint name="left_vertical_node9_slide" ref="-2.2150872603552796" class="rope_node"/>
                            <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                            <body name="left_vertical_node10" gravcomp="1">
                              <joint name="left_vertical_node10_slide" ref="-2.4008251543477472" class="rope_node"/>
                              <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                              <body name="left_vertical_node11" gravcomp="1">
                                <joint name="left_vertical_node11_slide" ref="-2.5791302291053007" class="rope_node"/>
                                <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                <body name="left_vertical_node12" gravcomp="1">
                                  <joint name="left_vertical_node12_slide" ref="-2.7500024846279407" class="rope_node"/>
                                  <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                  <body name="left_vertical_node13" gravcomp="1">
                                    <joint name="left_vertical_node13_slide" ref="-2.9134419209156666" class="rope_node"/>
                                    <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                    <body name="left_vertical_node14" gravcomp="1">
                                      <joint name="left_vertical_node14_slide" ref="-3.0694485379684791" class="rope_node"/>
                                      <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                      <body name="left_vertical_node15" gravcomp="1">
                                        <joint name="left_vertical_node15_slide" ref="-3.2180223357863773" class="rope_node"/>
                                        <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                      </body>
                                    </body>
                                  </body>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="left_rotor" pos="-0.29999999999999999 2.8500000000000001 1490.0250000000001">
      <joint name="left_rotor_hinge" ref="0" type="hinge" axis="0 0 1" damping="0.050000000000000003" frictionloss="2" solreffriction="0.00033333333333333332 1" solimpfriction="0.99 0.999 0.001 0.5 2"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.050000000000000003 0.050000000000000003 0.050000000000000003"/>
      <geom name="left_motor_can" type="cylinder" rgba="0.15 0.2 0.5 1" size="1.71 1.71"/>
    </body>
    <body name="right_carriage" pos="0.29999999999999999 2.8500000000000001 1500">
      <site name="right_rope_sheave_side" pos="0 -1.425 4.2750000000000004" size="0.0089999999999999993" group="3"/>
      <joint name="right_carriage_slide" ref="-0.0032636871559672334" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="12500" diaginertia="1e-3 1e-3 1e-3"/>
      <geom name="right_carriage_block" type="box" material="rail" pos="0 0 -4.5600000000000005" size="0.12 3.4199999999999999 1.1400000000000001"/>
      <body name="right_sheave">
        <joint name="right_sheave_hinge" ref="-0.072177425156485855" type="hinge" axis="1 0 0"/>
        <inertial pos="0 0 0" mass="12500" diaginertia="60000 60000 60000"/>
        <geom name="right_sheave_wheel" type="cylinder" material="steel" euler="0 1.5708 0" size="2.8500000000000001 0.059999999999999998"/>
        <geom name="right_sheave_spoke" type="box" rgba="0.8 0.1 0.1 1" size="0.066000000000000003 2.5649999999999999 0.22800000000000001"/>
        <body name="right_rope_end">
          <joint name="right_rope_end_slide" ref="-3.3591633143693622" type="slide" axis="0 0 1" armature="500"/>
          <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
          <body name="right_vertical_node1" gravcomp="1">
            <joint name="right_vertical_node1_slide" ref="-0.46160261595864355" class="rope_node"/>
            <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
            <body name="right_vertical_node2" gravcomp="1">
              <joint name="right_vertical_node2_slide" ref="-0.70680306383042135" class="rope_node"/>
              <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
              <body name="right_vertical_node3" gravcomp="1">
                <joint name="right_vertical_node3_slide" ref="-0.94457069246728531" class="rope_node"/>
                <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                <body name="right_vertical_node4" gravcomp="1">
                  <joint name="right_vertical_node4_slide" ref="-1.1749055018692356" class="rope_node"/>
                  <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                  <body name="right_vertical_node5" gravcomp="1">
                    <joint name="right_vertical_node5_slide" ref="-1.397807492036272" class="rope_node"/>
                    <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                    <body name="right_vertical_node6" gravcomp="1">
                      <joint name="right_vertical_node6_slide" ref="-1.6132766629683946" class="rope_node"/>
                      <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                      <body name="right_vertical_node7" gravcomp="1">
                        <joint name="right_vertical_node7_slide" ref="-1.8213130146656034" class="rope_node"/>
                        <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                        <body name="right_vertical_node8" gravcomp="1">
                          <joint name="right_vertical_node8_slide" ref="-2.0219165471278986" class="rope_node"/>
                          <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                          <body name="right_vertical_node9" gravcomp="1">
                            <joint name="right_vertical_node9_slide" ref="-2.2150872603552796" class="rope_node"/>
                            <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                            <body name="right_vertical_node10" gravcomp="1">
                              <joint name="right_vertical_node10_slide" ref="-2.4008251543477472" class="rope_node"/>
                              <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                              <body name="right_vertical_node11" gravcomp="1">
                                <joint name="right_vertical_node11_slide" ref="-2.5791302291053007" class="rope_node"/>
                                <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                <body name="right_vertical_node12" gravcomp="1">
                                  <joint name="right_vertical_node12_slide" ref="-2.7500024846279407" class="rope_node"/>
                                  <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                  <body name="right_vertical_node13" gravcomp="1">
                                    <joint name="right_vertical_node13_slide" ref="-2.9134419209156666" class="rope_node"/>
                                    <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                    <body name="right_vertical_node14" gravcomp="1">
                                      <joint name="right_vertical_node14_slide" ref="-3.0694485379684791" class="rope_node"/>
                                      <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                      <body name="right_vertical_node15" gravcomp="1">
                                        <joint name="right_vertical_node15_slide" ref="-3.2180223357863773" class="rope_node"/>
                                        <inertial pos="0 0 0" mass="1.0000000000000001e-09" diaginertia="1.0000000000000001e-09 1.0000000000000001e-09 1.0000000000000001e-09"/>
                                      </body>
                                    </body>
                                  </body>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="right_rotor" pos="0.29999999999999999 2.8500000000000001 1490.0250000000001">
      <joint name="right_rotor_hinge" ref="0" type="hinge" axis="0 0 1" damping="0.050000000000000003" frictionloss="2" solreffriction="0.00033333333333333332 1" solimpfriction="0.99 0.999 0.001 0.5 2"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.050000000000000003 0.050000000000000003 0.050000000000000003"/>
      <geom name="right_motor_can" type="cylinder" rgba="0.15 0.2 0.5 1" size="1.71 1.71"/>
    </body>
    <body name="skip" pos="0 0 0">
      <site name="right_rope_skip_site" pos="0.29999999999999999 0 0" size="0.0089999999999999993" rgba="1 0.5 0.05 1"/>
      <site name="left_rope_skip_site" pos="-0.29999999999999999 0 0" size="0.0089999999999999993" rgba="0.12 0.47 0.71 1"/>
      <joint name="skip_slide" ref="-3.360389564369362" type="slide" axis="0 0 1" damping="0" frictionloss="0" solreffriction="0.00033333333333333332 1" solimpfriction="0.99 0.999 0.001 0.5 2"/>
      <joint name="skip_roll" ref="-4.0384928392804352e-20" type="hinge" axis="0 -1 0" stiffness="36000000" damping="300000"/>
      <inertial pos="0 0 0" mass="25000" diaginertia="480000 480000 480000"/>
      <geom name="skip_body" type="box" material="skip" pos="0 0 -0.54000000000000004" size="0.54000000000000004 0.29999999999999999 0.54000000000000004"/>
    </body>
    <site name="left_rope_drum_site" pos="-0.29999999999999999 58.369699520716978 1449.5005399521015" size="0.0089999999999999993" rgba="0.12 0.47 0.71 1"/>
    <site name="right_rope_drum_site" pos="0.29999999999999999 58.370172868689508 1449.5010702081049" size="0.0089999999999999993" rgba="1 0.5 0.05 1"/>
  </worldbody>
  <tendon>
    <fixed name="left_vertical_segment0" armature="117.1875"><joint joint="left_sheave_hinge" coef="2.8500000000000001"/><joint joint="left_carriage_slide" coef="1"/><joint joint="left_vertical_node1_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment1" armature="117.1875"><joint joint="left_vertical_node1_slide" coef="1"/><joint joint="left_vertical_node2_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment2" armature="117.1875"><joint joint="left_vertical_node2_slide" coef="1"/><joint joint="left_vertical_node3_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment3" armature="117.1875"><joint joint="left_vertical_node3_slide" coef="1"/><joint joint="left_vertical_node4_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment4" armature="117.1875"><joint joint="left_vertical_node4_slide" coef="1"/><joint joint="left_vertical_node5_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment5" armature="117.1875"><joint joint="left_vertical_node5_slide" coef="1"/><joint joint="left_vertical_node6_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment6" armature="117.1875"><joint joint="left_vertical_node6_slide" coef="1"/><joint joint="left_vertical_node7_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment7" armature="117.1875"><joint joint="left_vertical_node7_slide" coef="1"/><joint joint="left_vertical_node8_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment8" armature="117.1875"><joint joint="left_vertical_node8_slide" coef="1"/><joint joint="left_vertical_node9_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment9" armature="117.1875"><joint joint="left_vertical_node9_slide" coef="1"/><joint joint="left_vertical_node10_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment10" armature="117.1875"><joint joint="left_vertical_node10_slide" coef="1"/><joint joint="left_vertical_node11_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment11" armature="117.1875"><joint joint="left_vertical_node11_slide" coef="1"/><joint joint="left_vertical_node12_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment12" armature="117.1875"><joint joint="left_vertical_node12_slide" coef="1"/><joint joint="left_vertical_node13_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment13" armature="117.1875"><joint joint="left_vertical_node13_slide" coef="1"/><joint joint="left_vertical_node14_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment14" armature="117.1875"><joint joint="left_vertical_node14_slide" coef="1"/><joint joint="left_vertical_node15_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment15" armature="117.1875"><joint joint="left_vertical_node15_slide" coef="1"/><joint joint="left_rope_end_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment0" armature="117.1875"><joint joint="right_sheave_hinge" coef="2.8500000000000001"/><joint joint="right_carriage_slide" coef="1"/><joint joint="right_vertical_node1_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment1" armature="117.1875"><joint joint="right_vertical_node1_slide" coef="1"/><joint joint="right_vertical_node2_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment2" armature="117.1875"><joint joint="right_vertical_node2_slide" coef="1"/><joint joint="right_vertical_node3_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment3" armature="117.1875"><joint joint="right_vertical_node3_slide" coef="1"/><joint joint="right_vertical_node4_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment4" armature="117.1875"><joint joint="right_vertical_node4_slide" coef="1"/><joint joint="right_vertical_node5_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment5" armature="117.1875"><joint joint="right_vertical_node5_slide" coef="1"/><joint joint="right_vertical_node6_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment6" armature="117.1875"><joint joint="right_vertical_node6_slide" coef="1"/><joint joint="right_vertical_node7_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment7" armature="117.1875"><joint joint="right_vertical_node7_slide" coef="1"/><joint joint="right_vertical_node8_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment8" armature="117.1875"><joint joint="right_vertical_node8_slide" coef="1"/><joint joint="right_vertical_node9_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment9" armature="117.1875"><joint joint="right_vertical_node9_slide" coef="1"/><joint joint="right_vertical_node10_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment10" armature="117.1875"><joint joint="right_vertical_node10_slide" coef="1"/><joint joint="right_vertical_node11_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment11" armature="117.1875"><joint joint="right_vertical_node11_slide" coef="1"/><joint joint="right_vertical_node12_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment12" armature="117.1875"><joint joint="right_vertical_node12_slide" coef="1"/><joint joint="right_vertical_node13_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment13" armature="117.1875"><joint joint="right_vertical_node13_slide" coef="1"/><joint joint="right_vertical_node14_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment14" armature="117.1875"><joint joint="right_vertical_node14_slide" coef="1"/><joint joint="right_vertical_node15_slide" coef="-1"/></fixed>
    <fixed name="right_vertical_segment15" armature="117.1875"><joint joint="right_vertical_node15_slide" coef="1"/><joint joint="right_rope_end_slide" coef="-1"/></fixed>
    <fixed name="left_vertical_segment0_mass" armature="703.125"><joint joint="left_sheave_hinge" coef="1.425"/><joint joint="left_carriage_slide" coef="0.5"/><joint joint="left_vertical_node1_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment1_mass" armature="703.125"><joint joint="left_vertical_node1_slide" coef="0.5"/><joint joint="left_vertical_node2_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment2_mass" armature="703.125"><joint joint="left_vertical_node2_slide" coef="0.5"/><joint joint="left_vertical_node3_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment3_mass" armature="703.125"><joint joint="left_vertical_node3_slide" coef="0.5"/><joint joint="left_vertical_node4_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment4_mass" armature="703.125"><joint joint="left_vertical_node4_slide" coef="0.5"/><joint joint="left_vertical_node5_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment5_mass" armature="703.125"><joint joint="left_vertical_node5_slide" coef="0.5"/><joint joint="left_vertical_node6_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment6_mass" armature="703.125"><joint joint="left_vertical_node6_slide" coef="0.5"/><joint joint="left_vertical_node7_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment7_mass" armature="703.125"><joint joint="left_vertical_node7_slide" coef="0.5"/><joint joint="left_vertical_node8_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment8_mass" armature="703.125"><joint joint="left_vertical_node8_slide" coef="0.5"/><joint joint="left_vertical_node9_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment9_mass" armature="703.125"><joint joint="left_vertical_node9_slide" coef="0.5"/><joint joint="left_vertical_node10_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment10_mass" armature="703.125"><joint joint="left_vertical_node10_slide" coef="0.5"/><joint joint="left_vertical_node11_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment11_mass" armature="703.125"><joint joint="left_vertical_node11_slide" coef="0.5"/><joint joint="left_vertical_node12_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment12_mass" armature="703.125"><joint joint="left_vertical_node12_slide" coef="0.5"/><joint joint="left_vertical_node13_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment13_mass" armature="703.125"><joint joint="left_vertical_node13_slide" coef="0.5"/><joint joint="left_vertical_node14_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment14_mass" armature="703.125"><joint joint="left_vertical_node14_slide" coef="0.5"/><joint joint="left_vertical_node15_slide" coef="0.5"/></fixed>
    <fixed name="left_vertical_segment15_mass" armature="703.125"><joint joint="left_vertical_node15_slide" coef="0.5"/><joint joint="left_rope_end_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment0_mass" armature="703.125"><joint joint="right_sheave_hinge" coef="1.425"/><joint joint="right_carriage_slide" coef="0.5"/><joint joint="right_vertical_node1_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment1_mass" armature="703.125"><joint joint="right_vertical_node1_slide" coef="0.5"/><joint joint="right_vertical_node2_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment2_mass" armature="703.125"><joint joint="right_vertical_node2_slide" coef="0.5"/><joint joint="right_vertical_node3_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment3_mass" armature="703.125"><joint joint="right_vertical_node3_slide" coef="0.5"/><joint joint="right_vertical_node4_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment4_mass" armature="703.125"><joint joint="right_vertical_node4_slide" coef="0.5"/><joint joint="right_vertical_node5_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment5_mass" armature="703.125"><joint joint="right_vertical_node5_slide" coef="0.5"/><joint joint="right_vertical_node6_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment6_mass" armature="703.125"><joint joint="right_vertical_node6_slide" coef="0.5"/><joint joint="right_vertical_node7_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment7_mass" armature="703.125"><joint joint="right_vertical_node7_slide" coef="0.5"/><joint joint="right_vertical_node8_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment8_mass" armature="703.125"><joint joint="right_vertical_node8_slide" coef="0.5"/><joint joint="right_vertical_node9_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment9_mass" armature="703.125"><joint joint="right_vertical_node9_slide" coef="0.5"/><joint joint="right_vertical_node10_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment10_mass" armature="703.125"><joint joint="right_vertical_node10_slide" coef="0.5"/><joint joint="right_vertical_node11_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment11_mass" armature="703.125"><joint joint="right_vertical_node11_slide" coef="0.5"/><joint joint="right_vertical_node12_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment12_mass" armature="703.125"><joint joint="right_vertical_node12_slide" coef="0.5"/><joint joint="right_vertical_node13_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment13_mass" armature="703.125"><joint joint="right_vertical_node13_slide" coef="0.5"/><joint joint="right_vertical_node14_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment14_mass" armature="703.125"><joint joint="right_vertical_node14_slide" coef="0.5"/><joint joint="right_vertical_node15_slide" coef="0.5"/></fixed>
    <fixed name="right_vertical_segment15_mass" armature="703.125"><joint joint="right_vertical_node15_slide" coef="0.5"/><joint joint="right_rope_end_slide" coef="0.5"/></fixed>
    <fixed name="left_catenary_segment0" armature="93.75"><joint joint="drum_hinge" coef="3.5499999999999998"/><joint joint="left_sheave_hinge" coef="-2.8500000000000001"/><joint joint="left_carriage_slide" coef="0.70710678118654746"/></fixed>
    <fixed name="right_catenary_segment0" armature="93.75"><joint joint="drum_hinge" coef="3.5507099999999996"/><joint joint="right_sheave_hinge" coef="-2.8500000000000001"/><joint joint="right_carriage_slide" coef="0.70710678118654746"/></fixed>
    <fixed name="left_catenary_segment0_mass" armature="562.5"><joint joint="drum_hinge" coef="1.7749999999999999"/><joint joint="left_sheave_hinge" coef="1.425"/><joint joint="left_carriage_slide" coef="-0.35355339059327373"/></fixed>
    <fixed name="right_catenary_segment0_mass" armature="562.5"><joint joint="drum_hinge" coef="1.7753549999999998"/><joint joint="right_sheave_hinge" coef="1.425"/><joint joint="right_carriage_slide" coef="-0.35355339059327373"/></fixed>
    <fixed name="left_tension_link" ><joint joint="left_rope_end_slide" coef="1"/><joint joint="skip_slide" coef="-1"/><joint joint="skip_roll" coef="0.29999999999999999"/></fixed>
    <fixed name="left_ema_link" stiffness="200000000" damping="220000" springlength="0"><joint joint="left_rotor_hinge" coef="6.3661977236758148e-05"/><joint joint="left_carriage_slide" coef="-1"/></fixed>
    <fixed name="left_static_weight" ><joint joint="drum_hinge" coef="6925.8789023096551"/><joint joint="left_sheave_hinge" coef="5560.2126398823993"/><joint joint="left_carriage_slide" coef="-2759.0625"/><joint joint="left_rope_end_slide" coef="-4905"/></fixed>
    <fixed name="left_vertical_rope_weight" ><joint joint="left_sheave_hinge" coef="-1.425"/><joint joint="left_carriage_slide" coef="-0.5"/><joint joint="left_vertical_node1_slide" coef="-1"/><joint joint="left_vertical_node2_slide" coef="-1"/><joint joint="left_vertical_node3_slide" coef="-1"/><joint joint="left_vertical_node4_slide" coef="-1"/><joint joint="left_vertical_node5_slide" coef="-1"/><joint joint="left_vertical_node6_slide" coef="-1"/><joint joint="left_vertical_node7_slide" coef="-1"/><joint joint="left_vertical_node8_slide" coef="-1"/><joint joint="left_vertical_node9_slide" coef="-1"/><joint joint="left_vertical_node10_slide" coef="-1"/><joint joint="left_vertical_node11_slide" coef="-1"/><joint joint="left_vertical_node12_slide" coef="-1"/><joint joint="left_vertical_node13_slide" coef="-1"/><joint joint="left_vertical_node14_slide" coef="-1"/><joint joint="left_vertical_node15_slide" coef="-1"/><joint joint="left_rope_end_slide" coef="-0.5"/></fixed>
    <fixed name="right_tension_link" ><joint joint="right_rope_end_slide" coef="1"/><joint joint="skip_slide" coef="-1"/><joint joint="skip_roll" coef="-0.29999999999999999"/></fixed>
    <fixed name="right_ema_link" stiffness="200000000" damping="220000" springlength="0"><joint joint="right_rotor_hinge" coef="6.3661977236758148e-05"/><joint joint="right_carriage_slide" coef="-1"/></fixed>
    <fixed name="right_static_weight" ><joint joint="drum_hinge" coef="6927.2640780901165"/><joint joint="right_sheave_hinge" coef="5560.2126398823993"/><joint joint="right_carriage_slide" coef="-2759.0625"/><joint joint="right_rope_end_slide" coef="-4905"/></fixed>
    <fixed name="right_vertical_rope_weight" ><joint joint="right_sheave_hinge" coef="-1.425"/><joint joint="right_carriage_slide" coef="-0.5"/><joint joint="right_vertical_node1_slide" coef="-1"/><joint joint="right_vertical_node2_slide" coef="-1"/><joint joint="right_vertical_node3_slide" coef="-1"/><joint joint="right_vertical_node4_slide" coef="-1"/><joint joint="right_vertical_node5_slide" coef="-1"/><joint joint="right_vertical_node6_slide" coef="-1"/><joint joint="right_vertical_node7_slide" coef="-1"/><joint joint="right_vertical_node8_slide" coef="-1"/><joint joint="right_vertical_node9_slide" coef="-1"/><joint joint="right_vertical_node10_slide" coef="-1"/><joint joint="right_vertical_node11_slide" coef="-1"/><joint joint="right_vertical_node12_slide" coef="-1"/><joint joint="right_vertical_node13_slide" coef="-1"/><joint joint="right_vertical_node14_slide" coef="-1"/><joint joint="right_vertical_node15_slide" coef="-1"/><joint joint="right_rope_end_slide" coef="-0.5"/></fixed>
    <spatial name="left_rope_display" width="0.0089999999999999993" rgba="0.12 0.47 0.71 1"><site site="left_rope_drum_site"/><geom geom="left_sheave_wheel" sidesite="left_rope_sheave_side"/><site site="left_rope_skip_site"/></spatial>
    <spatial name="right_rope_display" width="0.0089999999999999993" rgba="1 0.5 0.05 1"><site site="right_rope_drum_site"/><geom geom="right_sheave_wheel" sidesite="right_rope_sheave_side"/><site site="right_rope_skip_site"/></spatial>
  </tendon>
  <actuator>
    <general name="drum_servo" group="3" joint="drum_hinge" gainprm="157913670.41742972" biastype="affine" biasprm="1661499.367714264 -157913670.41742972 -17592918.86010284"/>
    <general name="left_ema_motor" biastype="affine" biasprm="6.9257592477028647 0 0" joint="left_rotor_hinge" gear="6" dyntype="filterexact" actearly="true" dynprm="0.001" gainprm="1" ctrllimited="true" ctrlrange="-86.925759247702871 73.074240752297129"/>
    <general name="right_ema_motor" biastype="affine" biasprm="6.9257592477028647 0 0" joint="right_rotor_hinge" gear="6" dyntype="filterexact" actearly="true" dynprm="0.001" gainprm="1" ctrllimited="true" ctrlrange="-86.925759247702871 73.074240752297129"/>
    <motor name="left_resistance_fault" group="3" joint="left_rotor_hinge" gear="1"/>
    <motor name="right_resistance_fault" group="3" joint="right_rotor_hinge" gear="1"/>
    <general name="left_static_weight" group="3" tendon="left_static_weight" gainprm="0" biastype="affine" biasprm="1 0 0"/>
    <general name="right_static_weight" group="3" tendon="right_static_weight" gainprm="0" biastype="affine" biasprm="1 0 0"/>
    <general name="left_vertical_rope_weight" group="3" tendon="left_vertical_rope_weight" gainprm="0" biastype="affine" biasprm="6897.65625 0 0"/>
    <general name="right_vertical_rope_weight" group="3" tendon="right_vertical_rope_weight" gainprm="0" biastype="affine" biasprm="6897.65625 0 0"/>
    <general name="skip_load_offset" group="3" joint="skip_roll" gainprm="0" biastype="affine" biasprm="-0 0 0"/>
    <motor name="skip_guide_drag" joint="skip_slide" gear="1" group="4"/>
    <general name="left_vertical_segment0_force" tendon="left_vertical_segment0" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment1_force" tendon="left_vertical_segment1" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment2_force" tendon="left_vertical_segment2" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment3_force" tendon="left_vertical_segment3" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment4_force" tendon="left_vertical_segment4" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment5_force" tendon="left_vertical_segment5" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment6_force" tendon="left_vertical_segment6" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment7_force" tendon="left_vertical_segment7" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment8_force" tendon="left_vertical_segment8" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment9_force" tendon="left_vertical_segment9" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment10_force" tendon="left_vertical_segment10" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment11_force" tendon="left_vertical_segment11" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment12_force" tendon="left_vertical_segment12" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment13_force" tendon="left_vertical_segment13" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment14_force" tendon="left_vertical_segment14" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_vertical_segment15_force" tendon="left_vertical_segment15" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment0_force" tendon="right_vertical_segment0" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment1_force" tendon="right_vertical_segment1" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment2_force" tendon="right_vertical_segment2" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment3_force" tendon="right_vertical_segment3" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment4_force" tendon="right_vertical_segment4" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment5_force" tendon="right_vertical_segment5" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment6_force" tendon="right_vertical_segment6" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment7_force" tendon="right_vertical_segment7" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment8_force" tendon="right_vertical_segment8" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment9_force" tendon="right_vertical_segment9" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment10_force" tendon="right_vertical_segment10" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment11_force" tendon="right_vertical_segment11" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment12_force" tendon="right_vertical_segment12" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment13_force" tendon="right_vertical_segment13" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment14_force" tendon="right_vertical_segment14" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_vertical_segment15_force" tendon="right_vertical_segment15" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -928000 -1856" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_catenary_segment0_force" tendon="left_catenary_segment0" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -1160000 -2320" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_catenary_segment0_force" tendon="right_catenary_segment0" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -1160000 -2320" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="left_tension_link_force" tendon="left_tension_link" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -100000000 -22000" forcelimited="true" forcerange="0 1e+30" group="4"/>
    <general name="right_tension_link_force" tendon="right_tension_link" gear="-1" gainprm="0" biastype="affine" biasprm="-0 -100000000 -22000" forcelimited="true" forcerange="0 1e+30" group="4"/>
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
    <key name="static" qpos="0 -0.0032636871559672334 -0.072177425156485855 -3.3591633143693622 -0.46160261595864355 -0.70680306383042135 -0.94457069246728531 -1.1749055018692356 -1.397807492036272 -1.6132766629683946 -1.8213130146656034 -2.0219165471278986 -2.2150872603552796 -2.4008251543477472 -2.5791302291053007 -2.7500024846279407 -2.9134419209156666 -3.0694485379684791 -3.2180223357863773 0 -0.0032636871559672334 -0.072177425156485855 -3.3591633143693622 -0.46160261595864355 -0.70680306383042135 -0.94457069246728531 -1.1749055018692356 -1.397807492036272 -1.6132766629683946 -1.8213130146656034 -2.0219165471278986 -2.2150872603552796 -2.4008251543477472 -2.5791302291053007 -2.7500024846279407 -2.9134419209156666 -3.0694485379684791 -3.2180223357863773 0 -3.360389564369362 -4.0384928392804352e-20" act="0 0" ctrl="0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
