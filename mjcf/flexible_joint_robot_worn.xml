<!--
  A WORN copy of flexible_joint_robot.xml, for plant/model mismatch (scenarios/worn_robot.toml):
  the same robot after some use, with what the T-S model does not have: Coulomb friction in
  the motor bearing and the gearbox (frictionloss 0.002 N m), viscous damping in the link
  bearing (0.003 N m s/rad), and a spring that has lost 3 % of its stiffness. The observer's
  model stays the nominal file ([model].mjcf); only the plant is this one.

  Single-link flexible joint robot: a motor rotor and a link on one hinge axis, coupled by a
  torsional spring.  Equations of motion reproduced by this file (docs/method.md section 8):

      J_m thm'' = -k (thm - thl) - B_v thm' + K_tau u
      J_l thl'' =  k (thm - thl) - m g h sin(thl)

  The hinge axis is the world y axis; theta = 0 is the link hanging straight down.
  Parameter provenance: see README.md in this folder.
-->
<mujoco model="flexible_joint_robot_worn">
  <compiler angle="radian" autolimits="true"/>

  <!-- Reference: RK4 at 1 ms reproduces the ODE to ~1e-10 rad (tests/test_plant.py). -->
  <!-- Reference: gravity g = 9.81 m/s^2, docs/method.md section 8. -->
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <!-- Contacts are irrelevant for this robot; the floor of scene.xml is only scenery. -->
    <flag contact="disable"/>
  </option>

  <default>
    <default class="flexible_joint_robot">
      <!-- One axis for both joints: the world y axis.  No joint springs, no limits. -->
      <joint type="hinge" axis="0 1 0" pos="0 0 0" limited="false" stiffness="0" damping="0"
             armature="0" frictionloss="0"/>
      <default class="visual">
        <!-- Visual geoms: no collision, no mass (the bodies carry explicit inertials). -->
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
        <default class="stator">
          <geom rgba="0.35 0.35 0.38 1"/>
        </default>
        <default class="rotor">
          <geom type="cylinder" rgba="0.80 0.45 0.15 1"/>
        </default>
        <default class="link">
          <geom type="capsule" rgba="0.20 0.45 0.80 1"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Fixed base (motor housing); the joint axis sits 0.6 m above the world origin. -->
    <body name="base" pos="0 0 0.6" childclass="flexible_joint_robot">
      <geom name="housing" class="stator" type="cylinder" size="0.035 0.03" pos="0 -0.07 0"
            quat="0.70710678 0.70710678 0 0"/>
      <geom name="mount" class="stator" type="box" size="0.03 0.02 0.30" pos="0 -0.11 -0.27"/>

      <!-- Motor rotor.  MuJoCo 4.0 refuses a moving body without mass even when its joint has
           armature, so the rotor carries a negligible inertial on the axis (axis inertia
           1e-8 kg m^2) and the armature is J_m minus that: 3.7e-3 - 1e-8 = 3.69999e-3. -->
      <body name="rotor">
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/>
        <!-- Reference: J_m = 3.7e-3 kg m^2 (armature + rotor axis inertia), docs/method.md section 8. -->
        <!-- Reference: B_v = 4.6e-2 N m s/rad, docs/method.md section 8. -->
        <!-- Worn: Coulomb friction in the motor (not in the T-S model). -->
        <joint name="motor" armature="3.69999e-3" damping="4.6e-2" frictionloss="0.002"/>
        <geom name="rotor_disk" class="rotor" size="0.025 0.008" pos="0 -0.03 0"
              quat="0.70710678 0.70710678 0 0"/>
        <!-- Off-axis marker so the rotor's rotation is visible. -->
        <geom name="rotor_marker" class="rotor" type="box" size="0.004 0.003 0.012"
              pos="0 -0.041 -0.015" rgba="1 1 1 1"/>
      </body>

      <!-- Link: a sibling of the rotor (not its child) so that its angle is absolute and the
           mass matrix is diag(J_m, J_l). -->
      <body name="link">
        <!-- Reference: m = 0.21 kg, h = 0.155 m, docs/method.md section 8. -->
        <!-- Reference: J_l = 9.3e-3 kg m^2 about the axis (docs/method.md section 8):
             I_com_axis = J_l - m h^2 = 9.3e-3 - 0.21 * 0.155^2 = 4.25475e-3 kg m^2. -->
        <inertial pos="0 0 -0.155" mass="0.21" diaginertia="4.25475e-3 4.25475e-3 1e-5"/>
        <!-- Worn: viscous damping in the link bearing (B_l = 0 in the model). -->
        <joint name="link" damping="0.003"/>
        <geom name="link_hub" class="link" type="cylinder" size="0.015 0.01" pos="0 0 0"
              quat="0.70710678 0.70710678 0 0"/>
        <geom name="link_arm" class="link" size="0.01" fromto="0 0 0 0 0 -0.31"/>
        <geom name="link_mass" class="link" type="sphere" size="0.02" pos="0 0 -0.155"
              rgba="0.10 0.25 0.55 1"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- Torsional spring: length = thm - thl, force -k (thm - thl) along the tendon, i.e.
         -k (thm - thl) on the motor and +k (thm - thl) on the link; rest length 0. -->
    <!-- Worn: k = 0.97 x 0.18 = 0.1746 N m/rad (nominal 0.18, docs/method.md section 8). -->
    <fixed name="spring" stiffness="0.1746" springlength="0" damping="0">
      <joint joint="motor" coef="1"/>
      <joint joint="link" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- ctrl = u + fa in volts; torque K_tau ctrl on the motor joint.  No control limits. -->
    <!-- Reference: K_tau = 0.08 N m/V, docs/method.md section 8. -->
    <motor name="motor" joint="motor" gear="0.08" ctrllimited="false"/>
  </actuator>

  <sensor>
    <jointpos name="motor_angle" joint="motor"/>
    <jointpos name="link_angle" joint="link"/>
    <jointvel name="motor_velocity" joint="motor"/>
    <jointvel name="link_velocity" joint="link"/>
    <tendonpos name="spring_deflection" tendon="spring"/>
  </sensor>

  <keyframe>
    <!-- At rest, link hanging down, spring relaxed. -->
    <key name="home" qpos="0 0" qvel="0 0" ctrl="0"/>
  </keyframe>
</mujoco>
