# Set-point sent from the virtual quarter car to the test rig.
std_msgs/Header header   # stamp = tick * sample time (sim time)
uint64 tick              # 1 ms sample index k

float64 z_set            # compression set-point z = z_W - z_B [m]
float64 dz_set           # compression rate of the set-point [m/s]
