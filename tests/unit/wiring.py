"""Fault-monitor settings for tests of an estimator's wiring on synthetic models.

A synthetic model is no machine (its scale may lag its input by millimetres, its current ignore a*), so the
monitor's flat-line, jump, low-band, innovation and response tests, whose thresholds are measured on the reference
machine, would rightly call its sensors faulty. MONITOR_OFF switches those off; the non-finite test stays on.
tests/unit/test_fault_monitor.py tests the monitor itself.
"""

import math

from compensator_node.fault_monitor import MonitorSettings

MONITOR_OFF = MonitorSettings(false_alarm_probability=0.0, flat_scale_m=math.inf, flat_accelerometer_m_s2=math.inf,
                              flat_current_m_s2=math.inf, band_margin=math.inf, jump_margin=math.inf,
                              response_step_m_s2=math.inf)
