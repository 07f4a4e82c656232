# Measurement returned by the test rig (single-axis testing machine).
uint8 STATUS_RUNNING = 0     # following the set-point
uint8 STATUS_SAFE_HOLD = 1   # safe state: holding the last position
uint8 STATUS_SAFE_RAMP = 2   # safe state: ramping to zero compression
uint8 STATUS_STOPPED = 3     # safe state reached: at zero compression, not following

uint16 FAULT_NONE = 0
uint16 FAULT_TRAVEL_LIMIT = 1     # set-point outside the travel limit (clipped)
uint16 FAULT_FORCE_LIMIT = 2      # measured force outside the force limit
uint16 FAULT_STALE_COMMAND = 3    # set-point older than the watchdog limit
uint16 FAULT_INVALID_COMMAND = 4  # set-point NaN or infinite
uint16 FAULT_EMERGENCY_STOP = 5   # emergency stop requested
uint16 FAULT_ACTUATOR = 6         # the actuator reported a watchdog or invalid input
uint16 FAULT_LINK_LOST = 7        # the rig controller stopped answering over the rig link
uint16 FAULT_FOREIGN_WRITER = 8   # a loop input had a second writer (refused; run failed)

std_msgs/Header header   # stamp = tick * sample time (sim time)
uint64 tick              # 1 ms sample index k

float64 z_meas           # measured compression applied by the machine [m]
float64 f_meas           # measured axial force F of the air spring, filtered, absolute (F_0 included) [N]
float64 f_static         # static force F_0 at z = 0 the measurement refers to [N]
uint8 status             # one of STATUS_*
uint16 fault_code        # one of FAULT_* (the first fault that caused the safe state)
