# State and outputs of the linear quarter car (paper Fig. 6) at sample `tick`,
# all deviations from the static operating point.
std_msgs/Header header   # stamp = tick * sample time (sim time)
uint64 tick              # 1 ms sample index k

float64 z_b              # body displacement z_B [m], positive up
float64 dz_b             # body velocity [m/s]
float64 ddz_b            # body acceleration [m/s^2]
float64 z_w              # wheel displacement z_W [m], positive up
float64 dz_w             # wheel velocity [m/s]
float64 z                # suspension compression z = z_W - z_B [m]
float64 dz               # compression rate dz/dt [m/s]
float64 f_w              # wheel-load fluctuation F_W = c_T(z_R - z_W) + d_T(dz_R - dz_W) [N]
float64 f_strut          # strut force acting on the body, deviation from F_0 [N]
