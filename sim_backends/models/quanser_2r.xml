<!--
  Quanser two-DoF closed-chain planar manipulator (seed §2.2, Fig. 2.3), modelled as a rhombus
  linkage: links 1 and 2 are keyed to the two coaxial DC gearmotors (joints theta1, theta2),
  link 3 hangs from the tip of link 1 parallel to link 2, link 4 from the tip of link 2 parallel
  to link 1; a connect equality joins the tips of links 3 and 4 (the end effector). All links have
  length l = 0.127 m and mass m_l = 0.065 kg (uniform rods). At theta = 0 link 1 points along +x
  and link 2 along +y. The plane is horizontal (hinges along gravity): potential energy constant.

  Motor (eqs. 2.13-2.16) at the output shaft, per joint:
    torque = Kg Km (v - Km Kg qdot) / Rm = 0.206769 v - 0.111159 qdot   (Rm 2.6, Km 7.68e-3, Kg 70)
  -> a general actuator with fixed gain Kg Km / Rm and affine velocity bias -(Kg Km)^2 / Rm;
  ctrl is the motor voltage. Gearmotor inertia at the output shaft: joint armature J_eq = 2.0e-3;
  viscous friction: joint damping B_eq = 0.015 N m s/rad. Values are assumptions, see
  docs/quanser.md; planners/quanser_model.py:QuanserParameters holds the same numbers (a test
  checks they agree).
-->
<mujoco model="quanser_2r">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1"/>
    <geom type="capsule" size="0.006" contype="0" conaffinity="0" rgba="0.3 0.4 0.8 1"/>
    <default class="motor_joint">
      <joint armature="2.0e-3" damping="0.015"/>
    </default>
    <default class="passive_joint">
      <joint damping="2.0e-4"/>
    </default>
  </default>
  <worldbody>
    <body name="link1">
      <joint name="theta1" class="motor_joint"/>
      <inertial pos="0.0635 0 0" mass="0.065" diaginertia="1e-7 8.7366e-5 8.7366e-5"/>
      <geom name="link1" fromto="0 0 0 0.127 0 0"/>
      <body name="link3" pos="0.127 0 0">
        <joint name="passive3" class="passive_joint"/>
        <inertial pos="0 0.0635 0" mass="0.065" diaginertia="8.7366e-5 1e-7 8.7366e-5"/>
        <geom name="link3" fromto="0 0 0 0 0.127 0" rgba="0.8 0.5 0.3 1"/>
        <site name="tip3" pos="0 0.127 0"/>
      </body>
    </body>
    <body name="link2">
      <joint name="theta2" class="motor_joint"/>
      <inertial pos="0 0.0635 0" mass="0.065" diaginertia="8.7366e-5 1e-7 8.7366e-5"/>
      <geom name="link2" fromto="0 0 0 0 0.127 0"/>
      <body name="link4" pos="0 0.127 0">
        <joint name="passive4" class="passive_joint"/>
        <inertial pos="0.0635 0 0" mass="0.065" diaginertia="1e-7 8.7366e-5 8.7366e-5"/>
        <geom name="link4" fromto="0 0 0 0.127 0 0" rgba="0.8 0.5 0.3 1"/>
        <site name="tip4" pos="0.127 0 0"/>
        <site name="ee" pos="0.127 0 0" size="0.01"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="close_chain" site1="tip3" site2="tip4" solref="0.002 1" solimp="0.999 0.9999 0.001"/>
  </equality>
  <actuator>
    <general name="motor1" joint="theta1" gainprm="0.206769" biastype="affine"
             biasprm="0 0 -0.111159" ctrlrange="-24 24"/>
    <general name="motor2" joint="theta2" gainprm="0.206769" biastype="affine"
             biasprm="0 0 -0.111159" ctrlrange="-24 24"/>
  </actuator>
</mujoco>
