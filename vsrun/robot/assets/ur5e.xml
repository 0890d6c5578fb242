<!--
  Universal Robots UR5e (6 DOF) with an eye-in-hand camera: the one source of the robot's kinematics,
  limits and collision geometry for both MuJoCo and Pinocchio (pinocchio.buildModelFromMJCF).

  Kinematics: Universal Robots' published standard-DH table (T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)).
  Body link_i is DH frame i-1 turning with joint i about its z axis; link_{i+1} is placed in it by
  Tz(d_i) Tx(a_i) Rx(alpha_i).
  | i | joint        | a_i (m)  | d_i (m) | alpha_i |
  | 1 | shoulder_pan | 0        | 0.1625  | pi/2    |
  | 2 | shoulder_lift| -0.425   | 0       | 0       |
  | 3 | elbow        | -0.3922  | 0       | 0       |
  | 4 | wrist_1      | 0        | 0.1333  | pi/2    |
  | 5 | wrist_2      | 0        | 0.0997  | -pi/2   |
  | 6 | wrist_3      | 0        | 0.0996  | 0       |
  At q = 0 the arm is stretched horizontally along the base's -x axis. Working ranges +-360 deg, except the
  elbow's +-180 deg (the arm would hit itself beyond: Universal Robots' ROS description limits it so);
  speed limits 180 deg/s for every joint. Angles are radians everywhere.
  Speed limits live ONLY in the actuators' ctrlrange (vsrun reads qd_max from there).
  Masses: the published link masses (total 20.6 kg with the base), inertias as uniform cylinders.
  Collision geometry: capsules sized to the arm (joint housings radius 0.065 / 0.045 m, upper-arm tube
  0.05 m, forearm tube 0.04 m). The links are offset along the joint axes as on the real arm: the upper arm
  0.138 m from the base plane along the shoulder axis, the forearm 0.007 m, the wrist 1 axis at d4 = 0.1333.
  A capsule's fromto runs towards the tip of the chain. Robot geoms have contype 1 / conaffinity 0 (no
  self-collision, they hit the table and the floor).
  Camera: body camera_mount, placed at the flange (tool0) in the file (vsrun adds the camera offset, in
  that frame), site "camera" = vision frame (x right, y down, z optical axis = flange z), a MuJoCo <camera> for
  rendering (rotated 180 deg about x: quat 0 1 0 0) and a small capsule housing behind the lens.
-->
<mujoco model="universal_robots_ur5e">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="link">
      <geom type="capsule" contype="1" conaffinity="0" rgba="0.55 0.7 0.85 1"/>
      <joint type="hinge" axis="0 0 1" armature="0.1" damping="0.0" limited="true"/>
    </default>
    <!-- the joint-velocity servo of lwr4.xml (vsrun.sim.world): ctrl = commanded joint velocity, integrated
         into the activation; force = kp (act - q) - kv qdot with kv = 400, kp = kv * 50 1/s -->
    <general dyntype="integrator" gaintype="fixed" biastype="affine" gainprm="20000" biasprm="0 -20000 -400"
             actearly="true" ctrllimited="true" forcelimited="true"/>
  </default>

  <worldbody>
    <body name="base_link" pos="0 0 0">
      <geom name="base" type="cylinder" size="0.075 0.045" pos="0 0 0.045" contype="1" conaffinity="0"
            rgba="0.3 0.3 0.3 1"/>
      <body name="shoulder_link" pos="0 0 0" gravcomp="1" childclass="link">
        <joint name="shoulder_pan" range="-6.283185307179586 6.283185307179586"/>
        <inertial pos="0 0 0.13" mass="3.761" diaginertia="0.0103 0.0103 0.0067"/>
        <geom name="shoulder_link" fromto="0 0 0.1 0 0 0.1625" size="0.065"/>
        <body name="upper_arm_link" pos="0 0 0.1625" quat="0.7071067811865476 0.7071067811865475 0 0" gravcomp="1">
          <joint name="shoulder_lift" range="-6.283185307179586 6.283185307179586"/>
          <inertial pos="-0.2125 0 0.138" mass="8.058" diaginertia="0.0151 0.1339 0.1339"/>
          <geom name="shoulder_housing" fromto="0 0 0 0 0 0.138" size="0.065"/>
          <geom name="upper_arm_link" fromto="0 0 0.138 -0.425 0 0.138" size="0.05"/>
          <body name="forearm_link" pos="-0.425 0 0" gravcomp="1">
            <joint name="elbow" range="-3.141592653589793 3.141592653589793"/>
            <inertial pos="-0.2 0 0.007" mass="2.846" diaginertia="0.0040 0.0400 0.0400"/>
            <geom name="elbow_housing" fromto="0 0 0.138 0 0 0.007" size="0.06"/>
            <geom name="forearm_link" fromto="0 0 0.007 -0.3922 0 0.007" size="0.04"/>
            <body name="wrist_1_link" pos="-0.3922 0 0" gravcomp="1">
              <joint name="wrist_1" range="-6.283185307179586 6.283185307179586"/>
              <inertial pos="0 0 0.12" mass="1.37" diaginertia="0.0021 0.0021 0.0014"/>
              <geom name="wrist_1_link" fromto="0 0 0.007 0 0 0.1333" size="0.045"/>
              <body name="wrist_2_link" pos="0 0 0.1333" quat="0.7071067811865476 0.7071067811865475 0 0"
                    gravcomp="1">
                <joint name="wrist_2" range="-6.283185307179586 6.283185307179586"/>
                <inertial pos="0 0 0.08" mass="1.3" diaginertia="0.0020 0.0020 0.0013"/>
                <geom name="wrist_2_link" fromto="0 0 0 0 0 0.0997" size="0.045"/>
                <body name="wrist_3_link" pos="0 0 0.0997" quat="0.7071067811865476 -0.7071067811865475 0 0"
                      gravcomp="1">
                  <joint name="wrist_3" range="-6.283185307179586 6.283185307179586"/>
                  <inertial pos="0 0 0.075" mass="0.365" diaginertia="0.0003 0.0003 0.0004"/>
                  <geom name="wrist_3_link" fromto="0 0 0.045 0 0 0.085" size="0.04"/>
                  <site name="flange" pos="0 0 0.0996" size="0.01" group="3"/>
                  <!-- pos = the flange, tool0 (Pinocchio misplaces a site in a body below a fixed body) -->
                  <body name="camera_mount" pos="0 0 0.0996" gravcomp="1">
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
  </worldbody>

  <actuator>
    <!-- ctrlrange: speed limits 180 deg/s; forcerange: torque limits 150 Nm (size-3 joints), 28 Nm (wrist) -->
    <general name="shoulder_pan" joint="shoulder_pan" ctrlrange="-3.141592653589793 3.141592653589793"
             forcerange="-150 150"/>
    <general name="shoulder_lift" joint="shoulder_lift" ctrlrange="-3.141592653589793 3.141592653589793"
             forcerange="-150 150"/>
    <general name="elbow" joint="elbow" ctrlrange="-3.141592653589793 3.141592653589793" forcerange="-150 150"/>
    <general name="wrist_1" joint="wrist_1" ctrlrange="-3.141592653589793 3.141592653589793" forcerange="-28 28"/>
    <general name="wrist_2" joint="wrist_2" ctrlrange="-3.141592653589793 3.141592653589793" forcerange="-28 28"/>
    <general name="wrist_3" joint="wrist_3" ctrlrange="-3.141592653589793 3.141592653589793" forcerange="-28 28"/>
  </actuator>
</mujoco>
