<!--
  Franka Emika Panda (7 DOF) with an eye-in-hand camera: the one source of the robot's kinematics, limits
  and collision geometry for both MuJoCo and Pinocchio (pinocchio.buildModelFromMJCF).

  Kinematics: Franka's published modified-DH table (Craig convention, T_i = Rx(alpha_{i-1}) Tx(a_{i-1})
  Rz(theta_i) Tz(d_i)), written as the equivalent joint placements of franka_description's URDF: every joint
  turns about the z axis of its body, bodies placed by a translation and a rotation of +-90 deg about x.
  | i | a_{i-1} (m) | d_i (m) | alpha_{i-1} |
  | 1 | 0       | 0.333 | 0     |
  | 2 | 0       | 0     | -pi/2 |
  | 3 | 0       | 0.316 | pi/2  |
  | 4 | 0.0825  | 0     | pi/2  |
  | 5 | -0.0825 | 0.384 | -pi/2 |
  | 6 | 0       | 0     | pi/2  |
  | 7 | 0.088   | 0     | pi/2  |
  | F | 0       | 0.107 | 0     |  (flange)
  Joint limits (rad) and speed limits (rad/s) from Franka's datasheet; angles are radians everywhere.
  Speed limits live ONLY in the actuators' ctrlrange (vsrun reads qd_max from there).
  Masses: the published link masses (total 17.8 kg without the hand), inertias as uniform cylinders.
  Collision geometry: capsules after Franka's coarse collision model (radius 0.05-0.06 m): the column
  below joint 2, the upper arm, the elbow housing, the forearm (it turns with joint 5, whose origin is at
  the wrist), the wrist housing and the flange. A capsule's fromto runs towards the tip of the chain.
  Robot geoms have contype 1 / conaffinity 0 (no self-collision, they hit the table and the floor).
  Camera: body camera_mount, placed at the flange in the file (vsrun adds the camera offset, in that frame),
  turned 135 deg about the flange z (Franka's hand is turned -45 deg; the camera a half turn further), so
  that the case studies' desired q7 is Franka's ready-pose 45 deg, mid-range.
  Site "camera" = vision frame (x right, y down, z optical axis = flange z), a MuJoCo <camera> for
  rendering (rotated 180 deg about x: quat 0 1 0 0) and a small capsule housing behind the lens.
-->
<mujoco model="franka_panda">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="link">
      <geom type="capsule" contype="1" conaffinity="0" rgba="0.92 0.92 0.92 1"/>
      <joint type="hinge" axis="0 0 1" armature="0.1" damping="0.0" limited="true"/>
    </default>
    <!-- the joint-velocity servo of lwr4.xml (vsrun.sim.world): ctrl = commanded joint velocity, integrated
         into the activation; force = kp (act - q) - kv qdot with kv = 400, kp = kv * 50 1/s -->
    <general dyntype="integrator" gaintype="fixed" biastype="affine" gainprm="20000" biasprm="0 -20000 -400"
             actearly="true" ctrllimited="true" forcelimited="true"/>
  </default>

  <worldbody>
    <body name="link0" pos="0 0 0">
      <geom name="base" type="cylinder" size="0.09 0.07" pos="-0.03 0 0.07" contype="1" conaffinity="0"
            rgba="0.3 0.3 0.3 1"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1" childclass="link">
        <joint name="joint1" range="-2.8973 2.8973"/>
        <inertial pos="0 0 -0.1" mass="4.970684" diaginertia="0.0703 0.0703 0.0090"/>
        <geom name="link1" fromto="0 0 -0.19 0 0 0" size="0.06"/>
        <body name="link2" quat="0.7071067811865476 -0.7071067811865475 0 0" gravcomp="1">
          <joint name="joint2" range="-1.7628 1.7628"/>
          <inertial pos="0 -0.1 0" mass="0.646926" diaginertia="0.0079 0.0012 0.0079"/>
          <geom name="link2" fromto="0 0 0 0 -0.25 0" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" quat="0.7071067811865476 0.7071067811865475 0 0" gravcomp="1">
            <joint name="joint3" range="-2.8973 2.8973"/>
            <inertial pos="0.04 0 -0.03" mass="3.228604" diaginertia="0.0372 0.0361 0.0108"/>
            <geom name="link3" fromto="0 0 -0.07 0.0825 0 0" size="0.06"/>
            <body name="link4" pos="0.0825 0 0" quat="0.7071067811865476 0.7071067811865475 0 0" gravcomp="1">
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <inertial pos="-0.04 0.04 0" mass="3.587895" diaginertia="0.0259 0.0195 0.0283"/>
              <geom name="link4" fromto="0 0 0 -0.0825 0.12 0" size="0.06"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.7071067811865476 -0.7071067811865475 0 0"
                    gravcomp="1">
                <joint name="joint5" range="-2.8973 2.8973"/>
                <inertial pos="0 0.04 -0.11" mass="1.225946" diaginertia="0.0356 0.0294 0.0086"/>
                <geom name="link5" fromto="0 0 -0.26 0 0 -0.02" size="0.055"/>
                <body name="link6" quat="0.7071067811865476 0.7071067811865475 0 0" gravcomp="1">
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <inertial pos="0.05 0 0" mass="1.666555" diaginertia="0.0020 0.0043 0.0055"/>
                  <geom name="link6" fromto="0 0 -0.02 0.088 0 0" size="0.055"/>
                  <body name="link7" pos="0.088 0 0" quat="0.7071067811865476 0.7071067811865475 0 0" gravcomp="1">
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <inertial pos="0 0 0.08" mass="0.735522" diaginertia="0.0125 0.0100 0.0048"/>
                    <geom name="link7" fromto="0 0 0.03 0 0 0.085" size="0.05"/>
                    <site name="flange" pos="0 0 0.107" size="0.01" group="3"/>
                    <!-- pos = the flange (Pinocchio misplaces a site in a body below a fixed body: no link8) -->
                    <body name="camera_mount" pos="0 0 0.107" quat="0.38268343236508984 0 0 0.9238795325112867"
                          gravcomp="1">
                      <inertial pos="0 0 -0.0325" mass="0.3" diaginertia="0.00010 0.00010 0.00009"/>
                      <geom name="camera_body" class="link" fromto="0 0 -0.045 0 0 -0.02" size="0.025"
                            rgba="0.15 0.15 0.15 1"/>
                      <site name="camera" pos="0 0 0" size="0.005" group="3"/>
                      <camera name="eye" pos="0 0 0" quat="0 1 0 0" fovy="60"/>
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

  <actuator>
    <!-- ctrlrange: speed limits 2.175 (joints 1-4), 2.61 rad/s (5-7); forcerange: torque limits 87, 12 Nm -->
    <general name="joint1" joint="joint1" ctrlrange="-2.175 2.175" forcerange="-87 87"/>
    <general name="joint2" joint="joint2" ctrlrange="-2.175 2.175" forcerange="-87 87"/>
    <general name="joint3" joint="joint3" ctrlrange="-2.175 2.175" forcerange="-87 87"/>
    <general name="joint4" joint="joint4" ctrlrange="-2.175 2.175" forcerange="-87 87"/>
    <general name="joint5" joint="joint5" ctrlrange="-2.61 2.61" forcerange="-12 12"/>
    <general name="joint6" joint="joint6" ctrlrange="-2.61 2.61" forcerange="-12 12"/>
    <general name="joint7" joint="joint7" ctrlrange="-2.61 2.61" forcerange="-12 12"/>
  </actuator>
</mujoco>
