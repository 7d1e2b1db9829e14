# square4 with a real fleet's system ids: agents 11-14 are the vehicles' MAVLink sysids (any 1-254, unique,
# any order). PX4 instance index = position in the list, so ports stay 14580 + 0..3; W and B rows follow it.
name: square4-sysids
duration_s: 20
gravity_mps2: 9.8

vehicle:                          # shared by all four (m_i, J_i, I_i of Sec. IV)
  mass_kg: 1.7
  drag_ns_per_m: [5.67e-4, 5.67e-4, 5.67e-4]
  inertia_kgm2: [4.0e-3, 4.0e-3, 8.4e-3]
  hover_thrust: 0.5
  max_torque_nm: [1.0, 1.0, 0.5]
  physics_hz: 1000
  attitude_hz: 500
  attitude_gains: {alpha: 2.0, beta: 0.5, k1: 5.0, k2: 0.1, eps: 1.0e-3}
  command_filter_rad_s: 50
  # optional, per axis (roll, pitch, yaw): command_filter_max_rate_rad_s (default PX4's 220, 220, 200 deg/s)
  # and command_filter_max_accel_rad_s2 (default half the torque authority, max_torque / inertia: 125, 125, 30)
  offboard_loss_timeout_s: 1.0
  offboard_loss_action: hold

agents:                           # f_i; each spawns on the ground under its slot (f_i + p0(0), z = 0)
  - {id: 11, offset_m: [4.0, 0.0, 0.0]}
  - {id: 12, offset_m: [0.0, 4.0, 0.0]}
  - {id: 14, offset_m: [-4.0, 0.0, 0.0]}
  - {id: 13, offset_m: [0.0, -4.0, 0.0]}

leader:                           # p0 = [sin(0.5 t), cos(0.5 t), 3]
  rate_hz: 50
  trajectory: {type: circle, center_m: [0.0, 0.0, 3.0], radius_m: 1.0, omega_rad_s: 0.5, phase_rad: 0.0}

topology:                         # rows/columns in list order: 11 <- 12 <- 14 <- 13 <- 11, leader -> 11
  W: [[0, 1, 0, 0],
      [0, 0, 1, 0],
      [0, 0, 0, 1],
      [1, 0, 0, 0]]
  B: [1, 0, 0, 0]

control:
  rate_hz: 100
  observer: {k1: 30.0, k2: 30.0}  # not given by the paper (see docs: control notes)
  position_gains: {alpha: 2.0, beta: 0.5, k1: 5.0, k2: 0.5, eps: 3.0e-2}
  max_tilt_deg: 35
  yaw_deg: 0
  neighbour_timeout_s: 0.5
  telemetry_hz: 100

criteria:
  settle_threshold_m: 0.1
  settle_by_s: 5.0
  steady_max_m: 0.1
