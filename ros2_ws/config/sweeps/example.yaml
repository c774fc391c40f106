# A small sweep: the mousehole and a 5 mm corner, uncompensated and frequency split at three cut-offs.
# Run: hybridpos sweep ros2_ws/config/sweeps/example.yaml   (8 cases; results in reports/sweep/example/)
# Grid search: every combination; parameters that do not apply (cut-off for `none`) do not multiply cases.
search: grid
# config: ../reference_machine.yaml        # machine file, relative to this spec (default: the reference)
# scenario: {timing: {settle_time_s: 0.1}} # config overrides for every case
parameters:
  strategy: [none, frequency_split]
  program:
    - mousehole
    - {kind: corner, radius_mm: 5}
  feed_m_min: [21]
  cutoff_frequency_hz: [2.0, 3.0, 5.0]
  filter_order: [1]
  # at_mm: [[0, 0], [0, -300]]                       # placement; moves the bridge position (y)
  # seed: {min: 1, max: 1000, num: 3, integer: true}  # sensors.seed
  # config.plant.bridge.horizontal.frequency_hz: [15.0, 20.0]
