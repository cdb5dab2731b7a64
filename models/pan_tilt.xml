<!-- pantilt-mj plant: the 2-DOF pan-tilt of Han & Unel, eq (5)-(6).
     Every number here is listed, with its unit and reason, in models/README.md.
     The analytic model pantilt_mj/dynamics.py must match this file exactly
     (tests/test_dynamics.py checks mj_fullM and qfrc_bias against it). -->
<mujoco model="pan_tilt">
  <compiler angle="radian" autolimits="true"/>
  <!-- 0.5 ms step, 2 physics steps per 1 kHz control tick. implicitfast: viscous
       damping is integrated implicitly, and mjcb_control runs once per step (RK4
       would call it four times). -->
  <option timestep="0.0005" integrator="implicitfast" solver="Newton"
          iterations="50" tolerance="1e-12" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <default>
    <!-- Dry friction (frictionloss) is a soft constraint with first-order dynamics
         of time constant solreffriction[0]; MuJoCo raises it to at least
         2 x timestep, so 1 ms is the stiffest this step allows. -->
    <joint solreffriction="0.001 1" solimpfriction="0.99 0.999 0.001"/>
    <geom contype="0" conaffinity="0" group="1"/>
  </default>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <material name="base" rgba="0.25 0.25 0.28 1"/>
    <material name="turntable" rgba="0.55 0.57 0.6 1"/>
    <material name="arm" rgba="0.9 0.55 0.1 1"/>
    <material name="payload" rgba="0.1 0.1 0.12 1"/>
    <material name="lens" rgba="0.2 0.5 0.9 1"/>
  </asset>

  <worldbody>
    <light pos="0 -1.5 2.5" dir="0 0.5 -1"/>
    <geom name="base" type="cylinder" size="0.18 0.15" pos="0 0 0.15" material="base"/>

    <!-- Pan: hinge about the vertical axis. A uniform disk of mass m1 = 43.5 kg,
         radius l1 = 0.3 m: inertia 1/2 m1 l1^2 about the axis (1/4 m1 l1^2 across). -->
    <body name="pan_link" pos="0 0 0.32">
      <joint name="pan" type="hinge" axis="0 0 1"
             armature="2.7" frictionloss="3.1" damping="0.31"/>
      <inertial pos="0 0 0" mass="43.5" diaginertia="0.978750 0.978750 1.957500"/>
      <geom name="turntable" type="cylinder" size="0.3 0.02" material="turntable"/>
      <geom name="yoke" type="box" size="0.02 0.04 0.06" pos="0.3 0 0.06" material="turntable"/>

      <!-- Tilt: horizontal hinge at radius l1 = 0.3 m, axis -y so positive tilt
           raises the arm (G2 = 1/2 m2 g l2 cos q2 > 0 at q2 = 0). A thin rod of
           mass m2 = 0.62 kg, length l2 = 0.6 m pivoted at one end: centre of mass
           at l2/2, inertia m2 l2^2/12 across, 1e-6 kg m^2 about its own axis. -->
      <body name="tilt_link" pos="0.3 0 0.12">
        <joint name="tilt" type="hinge" axis="0 -1 0"
               armature="1.5" frictionloss="0.4" damping="0.04"/>
        <inertial pos="0.3 0 0" mass="0.62" diaginertia="1e-06 0.0186 0.0186"/>
        <geom name="arm" type="capsule" fromto="0 0 0 0.6 0 0" size="0.015" material="arm"/>
        <geom name="hub" type="cylinder" size="0.035 0.03" quat="0.7071068 0.7071068 0 0" material="arm"/>
        <geom name="payload" type="box" size="0.06 0.04 0.04" pos="0.6 0 0.05" material="payload"/>
        <geom name="lens" type="cylinder" size="0.025 0.015" pos="0.675 0 0.05" quat="0.7071068 0 0.7071068 0" material="lens"/>
      </body>
    </body>
  </worldbody>

  <!-- Torque limits: about twice the peak torque eq (42) needs on the nominal
       plant from its smooth start on (20.5 and 5.3 N m), the saturation
       against observer peaking. -->
  <actuator>
    <motor name="pan" joint="pan" gear="1" ctrlrange="-40 40"/>
    <motor name="tilt" joint="tilt" gear="1" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
