# Drive parameters of the six joints: the one place (besides the URDF, which is
# generated from this file and system/kinematics/dh.py) where the arm's drive numbers live.
#
# The seed gives none of these numbers. They are chosen for a ~5 kg service-robot arm
# with cup-type harmonic drives (ratio 100) and small brushless servo motors; where a
# number comes from, it says so. Replace them with the datasheet values of the parts
# actually fitted.
#
# units: rad, rad/s, rad/s^2, rad/s^3, N m, kg m^2 (rotor inertia: motor side).
#
# gear_ratio       harmonic drive reduction N. 100 is the common ratio of size-11..17
#                  cup-type drives (Harmonic Drive CSF series catalogue lists 50..160).
# rotor_inertia    motor rotor + wave generator, motor side. Joints 1-3: 1.0e-5 (a 100 W
#                  class servo rotor ~0.8e-5 plus a size-14 wave generator ~0.2e-5);
#                  joints 4-6: 3.0e-6 (a 50 W class rotor + size-11 wave generator).
#                  Reflected to the joint it is rotor_inertia * N^2 (0.1 and 0.03 kg m^2):
#                  Drake applies exactly that through drake:rotor_inertia/gear_ratio.
# effort           joint torque limit = the drive's repeated peak torque: about 28 N m
#                  for a size-14 ratio-100 drive, 11 N m for size 11 (CSF catalogue
#                  order of magnitude). Gravity needs at most ~10 N m at joint 2.
# velocity         output speed limit: motor 3000 rpm / 100 = 3.1 rad/s, derated to 2.0
#                  (joints 1-3) and 3.0 (joints 4-6).
# acceleration     chosen so that joints 1-3 reach full speed in 0.25 s, 4-6 in 0.25 s.
# jerk             chosen so that the acceleration ramps in 0.1 s.
# encoder_counts   counts per output revolution: a 2500-line optical (Moire-fringe)
#                  encoder on the motor, quadrature-decoded (x4) = 10,000 counts/rev,
#                  times N = 100 -> 1,000,000 counts per joint revolution (6.3 urad).
# viscous_friction joint-side viscous friction (N m s/rad), a typical order for
#                  harmonic drives at these sizes; used by the simulation only.
#
# homing (CiA 402 mode 6, `kejia-arm drives home`; each field optional, the default in brackets):
# homing_method       0x6098 [37]: 37 takes the current position as home (no motion), as
#                     an arm with absolute encoders or a jig does; 20 searches the home
#                     switch, 34 the next index pulse (once per motor revolution), ...
# homing_switch_speed 0x6099 sub 1, rad/s [0.1]: searching the switch (5 % of 2 rad/s)
# homing_zero_speed   0x6099 sub 2, rad/s [0.02]: the final, latching approach
# homing_acceleration 0x609A, rad/s^2 [1.0]
# home_offset         0x607C, rad [0]: 0x6064 reads -home_offset at the home position
# home_switch         rad [0]: where the joint's home switch changes state (active above
#                     it); the simulated drives model it there. Chosen a little off the
#                     home pose, inside each joint's range.
#
# drive limits (optional): max_motor_speed, rpm motor side [3000]: the motor's top speed,
# held in 0x6080 by the simulated drives; the pre-flight check compares every planned joint
# velocity times gear_ratio with it. max_torque, N m at the joint [effort]: what the drive was
# commissioned to give at most, held in 0x6072 (per mille of the effort). Neither limits the
# planner. The drives also hold 0x607F (max profile velocity) = velocity in counts/s; 0x607D
# (software limits) is the master's to tighten to the URDF's limits in counts.
#
# stopping (each field optional; the safe end of every CAN run uses them):
# quick_stop_option       0x605A [6]: 6 = slow down on the quick-stop ramp and stay in
#                         QUICK STOP ACTIVE (holding); 2 = the same, then SWITCH ON DISABLED by
#                         itself (1 / 5 as 2 / 6: these drives have one ramp, 0x6085)
# quick_stop_deceleration 0x6085, rad/s^2 [2 x acceleration]: twice the planning acceleration,
#                         well inside what the effort gives (joint 2: 28 N m on ~0.2 kg m^2)
# brake                   a spring-applied holding brake: {engage_delay_ms: T}, the time from its
#                         coil losing power to holding (catalogue order for brakes of these motor
#                         sizes: 20..60 ms); left out = no brake (the joint is free unpowered).
#                         Joint 1 turns about the vertical: gravity does not load it, but it
#                         gets one as well (held against a push, and a locked joint is cheap to simulate)
joints:
  - {name: joint1, gear_ratio: 100, rotor_inertia: 1.0e-5, effort: 28.0, velocity: 2.0, acceleration: 8.0,  jerk: 80.0,  encoder_counts: 1000000, viscous_friction: 0.10,
     homing_method: 37, homing_switch_speed: 0.1, homing_zero_speed: 0.02, homing_acceleration: 1.0, home_offset: 0.0, home_switch: 0.2,
     quick_stop_option: 6, quick_stop_deceleration: 16.0, brake: {engage_delay_ms: 50}}
  - {name: joint2, gear_ratio: 100, rotor_inertia: 1.0e-5, effort: 28.0, velocity: 2.0, acceleration: 8.0,  jerk: 80.0,  encoder_counts: 1000000, viscous_friction: 0.10,
     homing_method: 37, homing_switch_speed: 0.1, homing_zero_speed: 0.02, homing_acceleration: 1.0, home_offset: 0.0, home_switch: 1.4,
     quick_stop_option: 6, quick_stop_deceleration: 16.0, brake: {engage_delay_ms: 50}}
  - {name: joint3, gear_ratio: 100, rotor_inertia: 1.0e-5, effort: 28.0, velocity: 2.0, acceleration: 8.0,  jerk: 80.0,  encoder_counts: 1000000, viscous_friction: 0.10,
     homing_method: 37, homing_switch_speed: 0.1, homing_zero_speed: 0.02, homing_acceleration: 1.0, home_offset: 0.0, home_switch: -1.75,
     quick_stop_option: 6, quick_stop_deceleration: 16.0, brake: {engage_delay_ms: 50}}
  - {name: joint4, gear_ratio: 100, rotor_inertia: 3.0e-6, effort: 11.0, velocity: 3.0, acceleration: 12.0, jerk: 120.0, encoder_counts: 1000000, viscous_friction: 0.05,
     homing_method: 37, homing_switch_speed: 0.1, homing_zero_speed: 0.02, homing_acceleration: 1.0, home_offset: 0.0, home_switch: 3.3,
     quick_stop_option: 6, quick_stop_deceleration: 24.0, brake: {engage_delay_ms: 30}}
  - {name: joint5, gear_ratio: 100, rotor_inertia: 3.0e-6, effort: 11.0, velocity: 3.0, acceleration: 12.0, jerk: 120.0, encoder_counts: 1000000, viscous_friction: 0.05,
     homing_method: 37, homing_switch_speed: 0.1, homing_zero_speed: 0.02, homing_acceleration: 1.0, home_offset: 0.0, home_switch: 1.7,
     quick_stop_option: 6, quick_stop_deceleration: 24.0, brake: {engage_delay_ms: 30}}
  - {name: joint6, gear_ratio: 100, rotor_inertia: 3.0e-6, effort: 11.0, velocity: 3.0, acceleration: 12.0, jerk: 120.0, encoder_counts: 1000000, viscous_friction: 0.05,
     homing_method: 37, homing_switch_speed: 0.1, homing_zero_speed: 0.02, homing_acceleration: 1.0, home_offset: 0.0, home_switch: 0.15,
     quick_stop_option: 6, quick_stop_deceleration: 24.0, brake: {engage_delay_ms: 30}}
gripper:
  # two-finger parallel gripper, each finger prismatic along the tool's y axis
  stroke: 0.04          # m per finger (opening 0 .. 80 mm)
  force_limit: 40.0     # N per finger
  velocity: 0.10        # m/s per finger
