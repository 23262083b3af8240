<!--
  cns hexapod: an 18-DOF, PHAGE-like research hexapod (no public PHAGE data exists; see docs/robot.md).

  Units: metres, kilograms, radians, newtons, seconds.
  Frames: torso x forward, y left, z up. Each coxa body is yawed so that its local x points along the
  leg's mount direction; femur and tibia pitch about the coxa's local -y axis (positive = lift).
  Leg order everywhere in cns: LF, LM, LH, RF, RM, RH (services/constants.py); bodies, joints,
  actuators and sensors below are written in that order, so index k of ctrl / qpos[7:] is
  leg k // 3, joint k % 3 (coxa, femur, tibia).

  Each physical parameter lives here only: link lengths are the body offsets (coxa 0.045 m,
  femur 0.075 m, tibia 0.130 m to the foot centre), mount positions and yaws are the coxa body
  pos/euler. services/robot/model.py reads them back for the IK, so the XML is the single source.

  Servos: position actuators (Dynamixel MX-28-like): kp 20 N m/rad, kv 0.3 N m s/rad, torque
  limit 2.5 N m; joint armature 0.005 kg m^2 (reflected rotor inertia) and damping 0.05 N m s/rad.

  Collisions: robot geoms (contype 2, conaffinity 1) collide with the world (contype 1,
  conaffinity 2), never with each other (legs of a hexapod pass close to each other in a tripod gait).
-->
<mujoco model="cns_hexapod">
  <compiler angle="radian" autolimits="true"/>
  <!-- dt = 0.005 s: one physics step per CPG tick (paper eq. 3, 200 Hz). Warm-start is disabled so a
       step depends on the physics state only: mujoco.rollout (in-process runtime) cannot hand the
       warm-start back, and the bus sim steps one tick at a time; both must agree (lockstep parity). -->
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal">
    <flag warmstart="disable"/>
  </option>

  <default>
    <default class="hexapod">
      <geom contype="2" conaffinity="1" condim="3" friction="1.0 0.02 0.001" rgba="0.85 0.55 0.15 1"/>
      <joint type="hinge" armature="0.005" damping="0.05"/>
      <position kp="20" kv="0.3" forcerange="-2.5 2.5"/>
      <default class="coxa">
        <joint axis="0 0 1" range="-1.9 1.9"/>
        <position ctrlrange="-1.9 1.9"/>
        <geom type="capsule" size="0.012" fromto="0 0 0 0.045 0 0" mass="0.06" contype="0" conaffinity="0"/>
      </default>
      <default class="femur">
        <joint axis="0 -1 0" range="-1.6 1.6"/>
        <position ctrlrange="-1.6 1.6"/>
        <geom type="capsule" size="0.010" fromto="0 0 0 0.075 0 0" mass="0.08"/>
      </default>
      <default class="tibia">
        <joint axis="0 -1 0" range="-2.6 0.6"/>
        <position ctrlrange="-2.6 0.6"/>
        <geom type="capsule" size="0.008" fromto="0 0 0 0.118 0 0" mass="0.045"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.012" pos="0.130 0 0" mass="0.005" friction="1.0 0.02 0.001" rgba="0.15 0.15 0.15 1"/>
        <site type="sphere" size="0.005" pos="0.130 0 0" rgba="1 0 0 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="torso" pos="0 0 0.075" childclass="hexapod">
      <freejoint name="root"/>
      <!-- torso: 0.30 x 0.14 x 0.03 m plate carrying battery, computer and the 6 coxa servos -->
      <geom name="torso" type="box" size="0.15 0.07 0.015" mass="1.4" rgba="0.25 0.3 0.35 1"/>
      <geom name="head" type="box" size="0.02 0.04 0.012" pos="0.16 0 0.01" mass="0.05" rgba="0.2 0.2 0.2 1"/>
      <site name="imu" pos="0 0 0" size="0.01" rgba="0 1 0 1"/>
      <camera name="track" mode="trackcom" pos="-0.9 -0.9 0.7" xyaxes="0.707 -0.707 0 0.35 0.35 0.87"/>

      <body name="LF_coxa" pos="0.125 0.065 0" euler="0 0 1.0471976">
        <joint name="LF_coxa" class="coxa"/>
        <geom class="coxa"/>
        <body name="LF_femur" pos="0.045 0 0">
          <joint name="LF_femur" class="femur"/>
          <geom class="femur"/>
          <body name="LF_tibia" pos="0.075 0 0">
            <joint name="LF_tibia" class="tibia"/>
            <geom class="tibia"/>
            <geom name="LF_foot" class="foot"/>
            <site name="LF_foot" class="foot"/>
          </body>
        </body>
      </body>
      <body name="LM_coxa" pos="0 0.08 0" euler="0 0 1.5707963">
        <joint name="LM_coxa" class="coxa"/>
        <geom class="coxa"/>
        <body name="LM_femur" pos="0.045 0 0">
          <joint name="LM_femur" class="femur"/>
          <geom class="femur"/>
          <body name="LM_tibia" pos="0.075 0 0">
            <joint name="LM_tibia" class="tibia"/>
            <geom class="tibia"/>
            <geom name="LM_foot" class="foot"/>
            <site name="LM_foot" class="foot"/>
          </body>
        </body>
      </body>
      <body name="LH_coxa" pos="-0.125 0.065 0" euler="0 0 2.0943951">
        <joint name="LH_coxa" class="coxa"/>
        <geom class="coxa"/>
        <body name="LH_femur" pos="0.045 0 0">
          <joint name="LH_femur" class="femur"/>
          <geom class="femur"/>
          <body name="LH_tibia" pos="0.075 0 0">
            <joint name="LH_tibia" class="tibia"/>
            <geom class="tibia"/>
            <geom name="LH_foot" class="foot"/>
            <site name="LH_foot" class="foot"/>
          </body>
        </body>
      </body>
      <body name="RF_coxa" pos="0.125 -0.065 0" euler="0 0 -1.0471976">
        <joint name="RF_coxa" class="coxa"/>
        <geom class="coxa"/>
        <body name="RF_femur" pos="0.045 0 0">
          <joint name="RF_femur" class="femur"/>
          <geom class="femur"/>
          <body name="RF_tibia" pos="0.075 0 0">
            <joint name="RF_tibia" class="tibia"/>
            <geom class="tibia"/>
            <geom name="RF_foot" class="foot"/>
            <site name="RF_foot" class="foot"/>
          </body>
        </body>
      </body>
      <body name="RM_coxa" pos="0 -0.08 0" euler="0 0 -1.5707963">
        <joint name="RM_coxa" class="coxa"/>
        <geom class="coxa"/>
        <body name="RM_femur" pos="0.045 0 0">
          <joint name="RM_femur" class="femur"/>
          <geom class="femur"/>
          <body name="RM_tibia" pos="0.075 0 0">
            <joint name="RM_tibia" class="tibia"/>
            <geom class="tibia"/>
            <geom name="RM_foot" class="foot"/>
            <site name="RM_foot" class="foot"/>
          </body>
        </body>
      </body>
      <body name="RH_coxa" pos="-0.125 -0.065 0" euler="0 0 -2.0943951">
        <joint name="RH_coxa" class="coxa"/>
        <geom class="coxa"/>
        <body name="RH_femur" pos="0.045 0 0">
          <joint name="RH_femur" class="femur"/>
          <geom class="femur"/>
          <body name="RH_tibia" pos="0.075 0 0">
            <joint name="RH_tibia" class="tibia"/>
            <geom class="tibia"/>
            <geom name="RH_foot" class="foot"/>
            <site name="RH_foot" class="foot"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="LF_coxa" joint="LF_coxa" class="coxa"/>
    <position name="LF_femur" joint="LF_femur" class="femur"/>
    <position name="LF_tibia" joint="LF_tibia" class="tibia"/>
    <position name="LM_coxa" joint="LM_coxa" class="coxa"/>
    <position name="LM_femur" joint="LM_femur" class="femur"/>
    <position name="LM_tibia" joint="LM_tibia" class="tibia"/>
    <position name="LH_coxa" joint="LH_coxa" class="coxa"/>
    <position name="LH_femur" joint="LH_femur" class="femur"/>
    <position name="LH_tibia" joint="LH_tibia" class="tibia"/>
    <position name="RF_coxa" joint="RF_coxa" class="coxa"/>
    <position name="RF_femur" joint="RF_femur" class="femur"/>
    <position name="RF_tibia" joint="RF_tibia" class="tibia"/>
    <position name="RM_coxa" joint="RM_coxa" class="coxa"/>
    <position name="RM_femur" joint="RM_femur" class="femur"/>
    <position name="RM_tibia" joint="RM_tibia" class="tibia"/>
    <position name="RH_coxa" joint="RH_coxa" class="coxa"/>
    <position name="RH_femur" joint="RH_femur" class="femur"/>
    <position name="RH_tibia" joint="RH_tibia" class="tibia"/>
  </actuator>

  <sensor>
    <!-- IMU (proprioception s): orientation quaternion, gyro [rad/s], accelerometer [m/s^2], body frame -->
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <!-- joint encoders [rad], in actuator order -->
    <jointpos name="LF_coxa_pos" joint="LF_coxa"/>
    <jointpos name="LF_femur_pos" joint="LF_femur"/>
    <jointpos name="LF_tibia_pos" joint="LF_tibia"/>
    <jointpos name="LM_coxa_pos" joint="LM_coxa"/>
    <jointpos name="LM_femur_pos" joint="LM_femur"/>
    <jointpos name="LM_tibia_pos" joint="LM_tibia"/>
    <jointpos name="LH_coxa_pos" joint="LH_coxa"/>
    <jointpos name="LH_femur_pos" joint="LH_femur"/>
    <jointpos name="LH_tibia_pos" joint="LH_tibia"/>
    <jointpos name="RF_coxa_pos" joint="RF_coxa"/>
    <jointpos name="RF_femur_pos" joint="RF_femur"/>
    <jointpos name="RF_tibia_pos" joint="RF_tibia"/>
    <jointpos name="RM_coxa_pos" joint="RM_coxa"/>
    <jointpos name="RM_femur_pos" joint="RM_femur"/>
    <jointpos name="RM_tibia_pos" joint="RM_tibia"/>
    <jointpos name="RH_coxa_pos" joint="RH_coxa"/>
    <jointpos name="RH_femur_pos" joint="RH_femur"/>
    <jointpos name="RH_tibia_pos" joint="RH_tibia"/>
    <!-- foot contacts: [found, fx, fy, fz] net contact force on each foot, world frame [N] -->
    <contact name="LF_foot_contact" geom1="LF_foot" data="found force" reduce="netforce" num="1"/>
    <contact name="LM_foot_contact" geom1="LM_foot" data="found force" reduce="netforce" num="1"/>
    <contact name="LH_foot_contact" geom1="LH_foot" data="found force" reduce="netforce" num="1"/>
    <contact name="RF_foot_contact" geom1="RF_foot" data="found force" reduce="netforce" num="1"/>
    <contact name="RM_foot_contact" geom1="RM_foot" data="found force" reduce="netforce" num="1"/>
    <contact name="RH_foot_contact" geom1="RH_foot" data="found force" reduce="netforce" num="1"/>
    <!-- each foot's 3 strongest contacts: [found, f (contact frame: normal, tangent, binormal), normal, tangent]
         (normal and tangent in the world frame) x 3 [N, -]: eq. (17) read per contact (services.sim.terrain) -->
    <contact name="LF_foot_contacts" geom1="LF_foot" data="found force normal tangent" reduce="maxforce" num="3"/>
    <contact name="LM_foot_contacts" geom1="LM_foot" data="found force normal tangent" reduce="maxforce" num="3"/>
    <contact name="LH_foot_contacts" geom1="LH_foot" data="found force normal tangent" reduce="maxforce" num="3"/>
    <contact name="RF_foot_contacts" geom1="RF_foot" data="found force normal tangent" reduce="maxforce" num="3"/>
    <contact name="RM_foot_contacts" geom1="RM_foot" data="found force normal tangent" reduce="maxforce" num="3"/>
    <contact name="RH_foot_contacts" geom1="RH_foot" data="found force normal tangent" reduce="maxforce" num="3"/>
  </sensor>
  <!-- home: the CPG's neutral stance at the default morphology (l, h, g_p, g_c, w_y) =
       (0.06, 0.05, 0.03, 0.05, 1.3), r = 1: every foot at p = (0, L w_y, -h) of eq. (4); torso at
       h + foot radius. tests/test_model.py checks these numbers against the IK. -->
  <keyframe>
    <key name="home" qpos="0 0 0.062 1 0 0 0  0.52360 0.95214 -1.97695  0 0.95214 -1.97695  -0.52360 0.95214 -1.97695  -0.52360 0.95214 -1.97695  0 0.95214 -1.97695  0.52360 0.95214 -1.97695" ctrl="0.52360 0.95214 -1.97695  0 0.95214 -1.97695  -0.52360 0.95214 -1.97695  -0.52360 0.95214 -1.97695  0 0.95214 -1.97695  0.52360 0.95214 -1.97695"/>
  </keyframe>
</mujoco>
