# The reference laser gantry (DESIGN §2 and §6). SI units; the unit is in every key's name.
# Loaded by hybridpos.config (one loader for this file and for scenario overrides): unknown keys and
# out-of-range values are refused with the key, the value and the allowed range.
contract_version: 1

timing:
  control_period_s: 0.001      # t_k = k * T; commands and sensors once per cycle
  physics_period_s: 0.0001     # MuJoCo step; divides the control period
  scanner_period_s: 0.00001    # scanner interpolation step; divides the control period
  lockstep_timeout_s: 10.0     # a message missing this long (wall time) ends the run with exit 1
  startup_timeout_s: 60.0      # all contract subscribers must be matched within this
  settle_time_s: 0.05          # the run goes on this long after the program's end
  clock_every_cycles: 1        # /clock every N cycles (N * T <= 10 ms)
  mode: lockstep               # lockstep | realtime

travel:                        # machine frame, origin at the work zero (middle of the working area)
  x_m: [-1.5, 1.5]
  y_m: [-1.0, 1.0]
  z_m: [-0.15, 0.15]

path_limits:                   # of the hybrid system's TCP path, not of one axis
  max_feed_m_s: 1.0
  cutting_acceleration_m_s2: 20.0   # ramps at program start/end and at exact stops
  cutting_jerk_m_s3: 2000.0
  rapid_velocity_m_s: 0.5
  rapid_acceleration_m_s2: 5.0
  rapid_jerk_m_s3: 200.0

scanner:
  field_half_width_m: [0.020, 0.020, 0.005]   # x, y, z (DESIGN §6)
  mode: ideal                                 # massless, infinitely fast, field-limited (the paper)

plant:                         # foundation: rigid axes with PD drives and feed-forward
  x:
    moving_mass_kg: 600.0
    position_stiffness_n_m: 2.1e7     # ≈ 30 Hz closed loop on the moving mass
    velocity_damping_n_s_m: 1.6e5
    motor_constant_n_a: 200.0
    current_limit_a: 250.0
  y:
    moving_mass_kg: 150.0
    position_stiffness_n_m: 5.3e6
    velocity_damping_n_s_m: 4.0e4
    motor_constant_n_a: 100.0
    current_limit_a: 150.0
  z:
    moving_mass_kg: 60.0
    position_stiffness_n_m: 2.1e6
    velocity_damping_n_s_m: 1.6e4
    motor_constant_n_a: 60.0
    current_limit_a: 60.0

sensors:
  noise_enabled: true
  seed: 12345
  scale_resolution_m: 1.0e-8          # 10 nm, e.g. Heidenhain LC 415 with a 20 µm grating, interpolated
  scale_noise_std_m: 5.0e-9
  accelerometer_noise_std_m_s2: 0.01  # ≈ 300 µg/√Hz over 1 kHz is ≈ 0.01 m/s² rms
  current_noise_std_a: 0.05
