# Road excitation under the wheel at sample `tick`, and optionally ahead of it
# (paper eq. (9): z_R with its first two time derivatives).
std_msgs/Header header   # stamp = tick * sample time (sim time)
uint64 tick              # 1 ms sample index k

float64 z_r              # road displacement z_R [m], positive up
float64 dz_r             # road velocity dz_R/dt [m/s]
float64 ddz_r            # road acceleration d2z_R/dt2 [m/s^2]
float64 z_r_next         # z_R at tick+1 [m]: the plant's road at the end of its next step
float64 dz_r_next        # dz_R/dt at tick+1 [m/s]

float64 preview_dt       # spacing of the *_ahead samples [s]; 0 when no preview is sent
float64[] z_r_ahead      # z_R at tick+1 ... tick+n [m]
float64[] dz_r_ahead     # dz_R/dt at tick+1 ... tick+n [m/s]
float64[] ddz_r_ahead    # d2z_R/dt2 at tick+1 ... tick+n [m/s^2]
