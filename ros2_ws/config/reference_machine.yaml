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
  max_lag_cycles: 2            # lockstep: scanner_node's lag; realtime: most cycles behind the wall clock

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
  centripetal_acceleration_m_s2: 100.0  # v²/r on arcs: r = 2 mm at 21 m/min needs 61, r = 18 mm at 50 m/min 39

scanner:                       # galvo head with focus shifter, e.g. SCANLAB intelliSCAN/hurrySCAN 30 + varioSCAN class
  field_half_width_m: [0.020, 0.020, 0.005]   # x, y, z (DESIGN §6)
  mode: ideal                  # ideal: massless, infinitely fast, field-limited (the paper) | dynamic: the model below
  # dynamic: x'' + 2 zeta w x' + w^2 x = w^2 u(t - delay) per axis; tracking error (lag at constant speed)
  # delay + 2 zeta / w = 0.33 ms for x, y (30 mm aperture galvos: 0.3-0.4 ms) and 1.2 ms for the focus shifter z
  natural_frequency_hz: [800.0, 800.0, 200.0]
  damping_ratio: [0.7, 0.7, 0.7]
  delay_s: 0.00005             # command transport: RTC list processing and five 10 us XY2-100 frames

plant:                         # the reference laser gantry (DESIGN §6); seed §2.2 for the model structure
  structure: flexible          # flexible | rigid (compliance welded: drive tests, baseline)
  z_slide_model: condensed     # condensed | three_body (verification: 3 bodies, rotational springs)
  max_mode_step: 0.5           # ω_max · physics_period_s allowed for the stiffest element (≈ 12 steps/period)
  bridge:                      # lightweight welded-aluminium/CFRP bridge with both X carriages and forcers
    mass_kg: 600.0             # m_B
    span_m: 2.4                # L between the X guides (wider than the ±1.0 m Y travel)
    q_min: 0.3                 # Q(a) clamp near the supports (m_B − m_x/Q_min > 0); reached at |y| > 0.81 m
    horizontal:                # first horizontal (x) bending mode at the centre, bridge alone (FE)
      frequency_hz: 23.318       # calibrated by `hybridpos calibrate` (uncompensated mousehole 2.5 mm)
      modal_mass_kg: 150.0     # m_0x (half the beam mass, simply supported first mode)
      damping_n_s_m: 2500.0    # ≈ 4 % of critical in the coupled mode at the centre, constant (seed §2.2)
    vertical:                  # first vertical (z) bending mode at the centre
      frequency_hz: 34.977       # kept at 1.5 × horizontal by calibration
      modal_mass_kg: 110.0     # m_0z < m_0x (the x-mode body carries the z-mode body)
      damping_n_s_m: 2500.0
  y_slide:
    mass_kg: 80.0              # carriage with 4 guide carriages for Z, Z motor forcer
  z_slide:                     # ram with the scanner head (e.g. SCANLAB intelliSCAN 30 class, ≈ 10 kg) at its end
    mass_kg: 50.0
    length_m: 0.9
    width_m: 0.2
    focal_distance_m: 0.3      # scanner head to focal point (F-theta/focusing optics working distance)
    joint_stiffness_n_m_rad: 5.0e9     # c_φ (seed §2.2, Fig. 4)
    joint_damping_n_m_s_rad: 2.0e3
  guides:                      # effective stiffness at the carriage, e.g. Bosch Rexroth / THK profile rails
    gantry_y:                  # c_gy: 4 × size-45 carriages laterally, with the gantry's rocking compliance
      stiffness_n_m: 6.0e8
      damping_n_s_m: 4.0e4     # ≈ 3 % of critical on the X moving mass
    gantry_z:                  # c_gz: 4 × size-45 carriages, preload class C2 (≈ 400 N/µm each)
      stiffness_n_m: 1.5e9
      damping_n_s_m: 6.0e4
    y_slide_x:                 # c_yx: 4 × size-35 carriages, tilt of the carriage pair included
      stiffness_n_m: 4.0e8
      damping_n_s_m: 1.4e4
    y_slide_z:                 # c_yz
      stiffness_n_m: 5.0e8
      damping_n_s_m: 1.5e4
    z_slide_x:                 # c_zx: ram on 4 × size-25 carriages, effective at the ram (tilt dominates)
      stiffness_n_m: 2.0e8
      damping_n_s_m: 4.7e3
    z_slide_y:                 # c_zy
      stiffness_n_m: 2.0e8
      damping_n_s_m: 4.7e3
  drives:                      # direct drives (linear motors) with cascade control, e.g. Siemens SINAMICS S120
    x:                         # 2 × Siemens 1FN3 linear motors (gantry drive), ≈ 2 × 27.5 kN peak
      position_gain_1_s: 50.0          # K_v (3 m/min/mm)
      velocity_gain_n_s_m: 1.8e5       # K_vp ≈ 40 Hz velocity loop on the 730 kg X mass
      integral_time_s: 0.015           # T_n
      current_bandwidth_hz: 1500.0     # closed current loop (16 kHz PWM drives: 1–2 kHz)
      motor_constant_n_a: 250.0        # K_M (two forcers)
      current_limit_a: 220.0           # 55 kN: r = 2 mm at 21 m/min needs 730 kg · 61 m/s² + friction ≈ 45 kN
      velocity_feedforward: 1.0
      acceleration_feedforward: 1.0
    y:                         # 1 × Siemens 1FN3 linear motor, ≈ 11 kN peak
      position_gain_1_s: 50.0
      velocity_gain_n_s_m: 4.9e4       # ≈ 60 Hz on the 130 kg Y mass
      integral_time_s: 0.012
      current_bandwidth_hz: 1500.0
      motor_constant_n_a: 120.0
      current_limit_a: 90.0            # 10.8 kN ≥ 130 kg · 61 m/s² + friction ≈ 8.5 kN
      velocity_feedforward: 1.0
      acceleration_feedforward: 1.0
    z:                         # small linear motor with pneumatic counterbalance
      position_gain_1_s: 50.0
      velocity_gain_n_s_m: 1.9e4       # ≈ 60 Hz on the 50 kg ram
      integral_time_s: 0.012
      current_bandwidth_hz: 1500.0
      motor_constant_n_a: 80.0
      current_limit_a: 40.0
      velocity_feedforward: 1.0
      acceleration_feedforward: 1.0
  friction:                    # Eq. (4) with Table 2 (identified on a gantry axis), used on every axis
    x: {static_n: 650.0, kinetic_n: 360.2932, stribeck_velocity_m_s: 0.1637, form_factor: 1.0555, viscous_n_s_m: 608.2003}
    y: {static_n: 650.0, kinetic_n: 360.2932, stribeck_velocity_m_s: 0.1637, form_factor: 1.0555, viscous_n_s_m: 608.2003}
    z: {static_n: 650.0, kinetic_n: 360.2932, stribeck_velocity_m_s: 0.1637, form_factor: 1.0555, viscous_n_s_m: 608.2003}

sensors:
  noise_enabled: true
  seed: 12345
  scale_resolution_m: 1.0e-8          # 10 nm: Heidenhain LC 415 (20 µm grating, interpolated)
  scale_noise_std_m: 5.0e-9           # interpolation noise of the exposed/sealed scale, ≈ 5 nm rms
  accelerometer_noise_density_m_s2_rthz: 2.2e-4   # 22.5 µg/√Hz: Analog Devices ADXL355 (3-axis MEMS)
  accelerometer_bandwidth_hz: 1000.0  # ADXL355 at 4 kHz ODR, digital low-pass ≈ ODR/4
  accelerometer_bias_m_s2: [0.02, -0.015, 0.01]   # residual zero-g offset after calibration (±25 mg spec)
  accelerometer_resolution_m_s2: 7.65e-5  # ADXL355 at ±4 g: 20 bits, 7.8 µg/LSB
  current_noise_std_a: 0.05           # drive current measurement noise
  current_resolution_a: 0.0269        # 14-bit ADC over ±220 A (SINAMICS-class power unit)

kerf:                          # tool table of kerf compensation: G41/G42 D1 offsets by kerf_width_m[0] / 2, D2 by [1] / 2
  kerf_width_m: [0.0002, 0.0003, 0.0005]   # fibre laser kerfs: thin sheet, 3 mm and 10 mm steel
