<!--
  KUKA LBR iiwa 14 R820 with a force/torque sensor and a two-finger gripper at the flange.
  Written for flexdisassembly from public data; no mesh or model file is downloaded.

  Sources
  * Kinematics: KUKA LBR iiwa 14 R820 data sheet, as restated in docs/task.md: base to joint 2
    0.36 m, joint 2 to joint 4 0.42 m, joint 4 to joint 6 0.40 m, joint 6 to flange
    0.126 m; joint limits +-170, +-120, +-170, +-120, +-170, +-120, +-175 deg.
    The link frames (where each joint sits inside the previous link, and how its axis is
    turned) follow the split of those lengths in Drake's public iiwa14 description,
    drake/manipulation/models/iiwa_description/urdf/iiwa14_no_collision.urdf (BSD-3-Clause):
    0.1575 + 0.2025, 0.2045 + 0.2155, 0.1845 + 0.2155, 0.081 + 0.045 m, with every joint
    turning about the z axis of its own link frame.
  * Link masses, centres of mass and (diagonal) inertias: the same Drake file (values
    there are KUKA CAD values revised by the Drake developers; its comments give the CAD
    masses 3.95, 3.18, 2.74, 1.69, 1.8, 0.31 kg for links 2-7).
  * Joint speed and torque limits: KUKA LBR iiwa brochure (third table, p. 30) as
    tabulated in drake/manipulation/models/iiwa_description/README.md:
    85, 85, 100, 75, 130, 135, 135 deg/s; 320, 320, 176, 176, 110, 40, 40 Nm.
  * Joint damping 0.5 N m s/rad: Drake's value.
  * Joint limits are rigid end stops (solreflimit / solimplimit in the default class).

  Our modelling choices (not from a data sheet)
  * Geometry is simple capsules/cylinders for looks only; contacts are off (the task has
    none: the element's force is injected as an external force, see docs/robot.md).
  * Armature 0.1 kg m^2 per joint stands for the reflected rotor inertia of the
    harmonic-drive joints (order of rotor inertia x gear ratio^2); it lets the stiff joint
    servos run stably at the 2 ms physics step.
  * Joint servos: torque = kp (q_ref - q) + kv (dq_ref - dq) per joint, the reference
    q_ref integrated from dq_ref at the physics rate (see the actuator section); torques
    are clipped to the data-sheet limits. Gravity is compensated (gravcomp) as the KUKA
    controller does with its model and the configured load data.
  * Force/torque sensor: a generic 6-axis sensor 0.03 m thick, 0.3 kg, at the flange;
    gripper: a generic parallel gripper, 0.9 kg, tool centre point (TCP) 0.15 m from the
    flange between the fingertips.

  Frames: "flange" site on link 7 (z along the tool axis); "ft_sensor" site on the tool
  side of the sensor (the force/torque sensors read what link 7 exerts on the tool body,
  in this site's frame); "tcp" site at the grasp point between the fingertips.
-->
<mujoco model="iiwa14">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="iiwa">
      <!-- rigid end stops: the stiffest stable limit constraint at the 2 ms step (time
           constant 2 dt, impedance 0.99-0.999), so an element pulling beyond the joint torque
           limits cannot push a joint more than about 1.5 deg past its limit (MuJoCo's soft
           default let it go 28 deg past; docs/robot.md) -->
      <joint axis="0 0 1" damping="0.5" armature="0.1" solreflimit="0.004 1" solimplimit="0.99 0.999 0.001"/>
      <geom contype="0" conaffinity="0" group="1" density="0"/>
      <default class="orange">
        <geom rgba="0.96 0.45 0.05 1"/>
      </default>
      <default class="grey">
        <geom rgba="0.62 0.62 0.64 1"/>
      </default>
      <default class="dark">
        <geom rgba="0.18 0.18 0.2 1"/>
      </default>
      <site group="4" size="0.005"/>
    </default>
  </default>

  <worldbody>
    <body name="iiwa_link_0" childclass="iiwa">
      <inertial pos="-0.1 0 0.07" mass="5" diaginertia="0.05 0.06 0.03"/>
      <geom class="grey" type="cylinder" size="0.11 0.0787" pos="0 0 0.0787"/>
      <body name="iiwa_link_1" pos="0 0 0.1575" gravcomp="1">
        <joint name="joint1" range="-2.96706 2.96706" actuatorfrcrange="-320 320"/>
        <inertial pos="0 -0.03 0.12" mass="5.76" diaginertia="0.033 0.0333 0.0123"/>
        <geom class="grey" type="capsule" size="0.07" fromto="0 0 0.0 0 0 0.16"/>
        <geom class="grey" type="cylinder" size="0.07 0.06" pos="0 0 0.2025" quat="0.70710678 0.70710678 0 0"/>
        <body name="iiwa_link_2" pos="0 0 0.2025" quat="0 0 0.70710678 0.70710678" gravcomp="1">
          <joint name="joint2" range="-2.0944 2.0944" actuatorfrcrange="-320 320"/>
          <inertial pos="0.0003 0.059 0.042" mass="6.35" diaginertia="0.0305 0.0304 0.011"/>
          <geom class="orange" type="capsule" size="0.068" fromto="0 0.04 0 0 0.2 0"/>
          <body name="iiwa_link_3" pos="0 0.2045 0" quat="0 0 0.70710678 0.70710678" gravcomp="1">
            <joint name="joint3" range="-2.96706 2.96706" actuatorfrcrange="-176 176"/>
            <inertial pos="0 0.03 0.13" mass="3.5" diaginertia="0.025 0.0238 0.0076"/>
            <geom class="grey" type="capsule" size="0.064" fromto="0 0 0.0 0 0 0.16"/>
            <geom class="dark" type="cylinder" size="0.066 0.012" pos="0 0 0.12"/>
            <geom class="grey" type="cylinder" size="0.064 0.055" pos="0 0 0.2155" quat="0.70710678 0.70710678 0 0"/>
            <body name="iiwa_link_4" pos="0 0 0.2155" quat="0.70710678 0.70710678 0 0" gravcomp="1">
              <joint name="joint4" range="-2.0944 2.0944" actuatorfrcrange="-176 176"/>
              <inertial pos="0 0.067 0.034" mass="3.5" diaginertia="0.017 0.0164 0.006"/>
              <geom class="orange" type="capsule" size="0.062" fromto="0 0.03 0 0 0.18 0"/>
              <body name="iiwa_link_5" pos="0 0.1845 0" quat="0 0 0.70710678 0.70710678" gravcomp="1">
                <joint name="joint5" range="-2.96706 2.96706" actuatorfrcrange="-110 110"/>
                <inertial pos="0.0001 0.021 0.076" mass="3.5" diaginertia="0.01 0.0087 0.00449"/>
                <geom class="grey" type="capsule" size="0.058" fromto="0 0 0.0 0 0 0.15"/>
                <geom class="dark" type="cylinder" size="0.06 0.01" pos="0 0 0.11"/>
                <geom class="grey" type="cylinder" size="0.058 0.05" pos="0 0 0.2155" quat="0.70710678 0.70710678 0 0"/>
                <body name="iiwa_link_6" pos="0 0 0.2155" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                  <joint name="joint6" range="-2.0944 2.0944" actuatorfrcrange="-40 40"/>
                  <inertial pos="0 0.0006 0.0004" mass="1.8" diaginertia="0.0049 0.0047 0.0036"/>
                  <geom class="orange" type="capsule" size="0.055" fromto="0 0 0 0 0.06 0"/>
                  <body name="iiwa_link_7" pos="0 0.081 0" quat="0 0 0.70710678 0.70710678" gravcomp="1">
                    <joint name="joint7" range="-3.05433 3.05433" actuatorfrcrange="-40 40"/>
                    <inertial pos="0 0 0.02" mass="1.2" diaginertia="0.001 0.001 0.001"/>
                    <geom class="dark" type="cylinder" size="0.045 0.0225" pos="0 0 0.0225"/>
                    <site name="flange" pos="0 0 0.045"/>
                    <body name="tool" pos="0 0 0.045" gravcomp="1">
                      <!-- sensor 0.3 kg at 0.015 m + gripper 0.9 kg at 0.07 m from the flange -->
                      <inertial pos="0 0 0.05625" mass="1.2" diaginertia="0.0012 0.0012 0.0008"/>
                      <site name="ft_sensor" pos="0 0 0"/>
                      <geom class="grey" type="cylinder" size="0.04 0.015" pos="0 0 0.015"/>
                      <geom class="dark" type="box" size="0.045 0.025 0.04" pos="0 0 0.07"/>
                      <geom class="grey" type="box" size="0.008 0.012 0.025" pos="0.016 0 0.135"/>
                      <geom class="grey" type="box" size="0.008 0.012 0.025" pos="-0.016 0 0.135"/>
                      <site name="tcp" pos="0 0 0.15"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Joint servos, two actuators per joint (gains set in flexdisassembly/robot/model.py,
       SERVO_KP/SERVO_KV): "servoN" holds the joint on its reference, which it integrates
       from its control (a joint velocity), so the reference ramps smoothly at the physics
       rate between controller ticks: torque kp (q_ref - q); "damperN" adds kv (dq_ref - dq),
       i.e. damping with velocity feed-forward. The joints' actuatorfrcrange clips their sum
       to the data-sheet torque limits. -->
  <actuator>
    <general name="servo1" joint="joint1" dyntype="integrator" biastype="affine"/>
    <general name="servo2" joint="joint2" dyntype="integrator" biastype="affine"/>
    <general name="servo3" joint="joint3" dyntype="integrator" biastype="affine"/>
    <general name="servo4" joint="joint4" dyntype="integrator" biastype="affine"/>
    <general name="servo5" joint="joint5" dyntype="integrator" biastype="affine"/>
    <general name="servo6" joint="joint6" dyntype="integrator" biastype="affine"/>
    <general name="servo7" joint="joint7" dyntype="integrator" biastype="affine"/>
    <velocity name="damper1" joint="joint1"/>
    <velocity name="damper2" joint="joint2"/>
    <velocity name="damper3" joint="joint3"/>
    <velocity name="damper4" joint="joint4"/>
    <velocity name="damper5" joint="joint5"/>
    <velocity name="damper6" joint="joint6"/>
    <velocity name="damper7" joint="joint7"/>
  </actuator>

  <sensor>
    <force name="ft_force" site="ft_sensor"/>
    <torque name="ft_torque" site="ft_sensor"/>
  </sensor>
</mujoco>
