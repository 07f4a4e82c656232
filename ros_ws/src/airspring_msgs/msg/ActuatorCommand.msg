# Controller output: the actuator force demand u_Act (paper eq. (12)).
uint8 STATUS_OK = 0             # computed from fresh inputs
uint8 STATUS_WATCHDOG = 1       # an input was too old: u_act forced to 0
uint8 STATUS_INVALID_INPUT = 2  # an input was NaN/inf: u_act forced to 0

std_msgs/Header header   # stamp = tick * sample time (sim time)
uint64 tick              # 1 ms sample index k

float64 u_act            # actuator force demand u_Act [N]
float64 u_unsat          # demand before output saturation [N]
bool saturated           # true when |u_unsat| exceeded the output limit
uint8 status             # one of STATUS_*
