# The doll's whole schedule, known to every robot (paper, Assumption 3).
# Published once on /doll/schedule, latched (reliable, transient_local).

std_msgs/Header header
# t_g_k for k = 1..K, seconds of simulation time; green_times[0] = 0.
float64[] green_times
# t_r_k for k = 1..K, seconds of simulation time; the last one is inf.
float64[] red_times
