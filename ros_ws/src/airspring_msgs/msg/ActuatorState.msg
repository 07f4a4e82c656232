# Hydraulic actuator of the active air spring (paper Fig. 5, eqs. (5)-(8)).
uint8 STATUS_OK = 0             # following the command
uint8 STATUS_WATCHDOG = 1       # command too old, or the controller reported a watchdog: u = 0
uint8 STATUS_INVALID_INPUT = 2  # command NaN/inf, or the controller reported one: u = 0
std_msgs/Header header   # stamp = tick * sample time (sim time)
uint64 tick              # 1 ms sample index k

float64 delta_f_act      # actuating force dF_Act = (p_0 - p_a) dA_L [N]
float64 y_act            # position of the coupling element y_Act [m]
float64 r_p1             # upper rolling piston radius r_p1 [m]
float64 r_p2             # lower rolling piston radius r_p2 [m]
float64 a_l              # total load-carrying area A_L = A_L1 - A_L2 [m^2]
bool saturated           # true when y_Act is at its end stop
uint8 status             # one of STATUS_*
