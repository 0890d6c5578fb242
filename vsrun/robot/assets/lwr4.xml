<!--
  KUKA LWR 4 (7 DOF) with an eye-in-hand camera: the one source of the robot's kinematics,
  limits and collision geometry for both MuJoCo and Pinocchio (pinocchio.buildModelFromMJCF).

  Kinematics: public lwr_description table (kuka_lwr.urdf.xacro), every joint offset along z of the
  previous frame, rpy 0, axes z, -y, z, +y, z, -y, z. The flange (link7 origin) is 1.1785 m above the base
  at q = 0. Angles are radians everywhere (the comments give degrees).
  Speed limits live ONLY in the actuators' ctrlrange (vsrun reads qd_max from there).
  Masses are plausible (total 16 kg), not identified: the public file holds placeholders.
  Collision geometry: one capsule per moving link (radius 0.045-0.07 m), spanning the link between its
  joint and the next; the static base is a cylinder. Robot geoms have contype 1 / conaffinity 0, so
  the arm never collides with itself (adjacent capsules overlap at the joints) but does hit the table,
  whose conaffinity is 1.
  Camera: body camera_mount on the flange (its pos is the camera offset, set by vsrun through MjSpec),
  site "camera" = vision frame (x right, y down, z optical axis = flange z), a MuJoCo <camera> for
  rendering (MuJoCo cameras look along -z with y up: rotated 180 deg about x, quat 0 1 0 0) and a
  small capsule housing behind the lens.
-->
<mujoco model="kuka_lwr4">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="link">
      <geom type="capsule" contype="1" conaffinity="0" rgba="1.0 0.45 0.05 1"/>
      <!-- armature: reflected rotor inertia of the harmonic drives; it also keeps the stiff velocity
           loop well conditioned at the 1 ms step -->
      <joint type="hinge" armature="0.1" damping="0.0" limited="true"/>
    </default>
    <!-- joint-velocity servo (vsrun.sim.world): ctrl = commanded joint velocity qd, integrated into the
         activation (dyntype integrator); force = kp (act - q) - kv qdot, kv = 400, kp = kv * 50 1/s
         (POSITION_GAIN). World keeps act = q_ref + qd / 50, so that
         force = kv (qd - qdot) + kp (q_ref - q): the velocity loop plus a proportional correction on the
         integrated reference q_ref, and mj_step runs a whole control period without Python per substep.
         actearly: the force uses the activation integrated over this step (q_ref at the end of the step).
         ctrlrange = speed limit, forcerange = torque limit (of the whole force, as before). -->
    <general dyntype="integrator" gaintype="fixed" biastype="affine" gainprm="20000" biasprm="0 -20000 -400"
             actearly="true" ctrllimited="true" forcelimited="true"/>
  </default>

  <worldbody>
    <body name="link0" pos="0 0 0">
      <geom name="base" type="cylinder" size="0.07 0.055" pos="0 0 0.055" contype="1" conaffinity="0"
            rgba="0.3 0.3 0.3 1"/>
      <body name="link1" pos="0 0 0.11" gravcomp="1" childclass="link">
        <!-- +-170 deg -->
        <joint name="joint1" axis="0 0 1" range="-2.96705973 2.96705973"/>
        <inertial pos="0 0 0.10025" mass="3.0" diaginertia="0.01373 0.01373 0.00735"/>
        <geom name="link1" fromto="0 0 0 0 0 0.2005" size="0.07"/>
        <body name="link2" pos="0 0 0.2005" gravcomp="1">
          <!-- +-120 deg -->
          <joint name="joint2" axis="0 -1 0" range="-2.09439510 2.09439510"/>
          <inertial pos="0 0 0.1" mass="3.0" diaginertia="0.01368 0.01368 0.00735"/>
          <geom name="link2" fromto="0 0 0 0 0 0.2" size="0.07"/>
          <body name="link3" pos="0 0 0.2" gravcomp="1">
            <joint name="joint3" axis="0 0 1" range="-2.96705973 2.96705973"/>
            <inertial pos="0 0 0.1" mass="2.6" diaginertia="0.01141 0.01141 0.00549"/>
            <geom name="link3" fromto="0 0 0 0 0 0.2" size="0.065"/>
            <body name="link4" pos="0 0 0.2" gravcomp="1">
              <joint name="joint4" axis="0 1 0" range="-2.09439510 2.09439510"/>
              <inertial pos="0 0 0.1" mass="2.6" diaginertia="0.01141 0.01141 0.00549"/>
              <geom name="link4" fromto="0 0 0 0 0 0.2" size="0.065"/>
              <body name="link5" pos="0 0 0.2" gravcomp="1">
                <joint name="joint5" axis="0 0 1" range="-2.96705973 2.96705973"/>
                <inertial pos="0 0 0.095" mass="2.2" diaginertia="0.00860 0.00860 0.00396"/>
                <geom name="link5" fromto="0 0 0 0 0 0.19" size="0.06"/>
                <body name="link6" pos="0 0 0.19" gravcomp="1">
                  <!-- the wrist housing is nearly a sphere around joint 6 -->
                  <joint name="joint6" axis="0 -1 0" range="-2.09439510 2.09439510"/>
                  <inertial pos="0 0 0.01" mass="1.8" diaginertia="0.00281 0.00281 0.00380"/>
                  <geom name="link6" fromto="0 0 0 0 0 0.02" size="0.065"/>
                  <!-- link7 origin = flange -->
                  <body name="link7" pos="0 0 0.078" gravcomp="1">
                    <joint name="joint7" axis="0 0 1" range="-2.96705973 2.96705973"/>
                    <inertial pos="0 0 -0.0175" mass="0.5" diaginertia="0.00029 0.00029 0.00051"/>
                    <geom name="link7" fromto="0 0 -0.03 0 0 -0.005" size="0.045"/>
                    <site name="flange" pos="0 0 0" size="0.01" group="3"/>
                    <body name="camera_mount" pos="0 0 0" gravcomp="1">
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
    <!-- ctrlrange: speed limits 110, 110, 128, 128, 204, 184, 184 deg/s; forcerange: LWR 4 torque limits -->
    <general name="joint1" joint="joint1" ctrlrange="-1.91986218 1.91986218" forcerange="-176 176"/>
    <general name="joint2" joint="joint2" ctrlrange="-1.91986218 1.91986218" forcerange="-176 176"/>
    <general name="joint3" joint="joint3" ctrlrange="-2.23402144 2.23402144" forcerange="-100 100"/>
    <general name="joint4" joint="joint4" ctrlrange="-2.23402144 2.23402144" forcerange="-100 100"/>
    <general name="joint5" joint="joint5" ctrlrange="-3.56047167 3.56047167" forcerange="-100 100"/>
    <general name="joint6" joint="joint6" ctrlrange="-3.21140582 3.21140582" forcerange="-38 38"/>
    <general name="joint7" joint="joint7" ctrlrange="-3.21140582 3.21140582" forcerange="-38 38"/>
  </actuator>
</mujoco>
