# The referee's verdict on one robot, published by the world on /world/verdicts
# (reliable, transient_local, so a late subscriber hears every verdict so far).

uint8 ELIMINATED=1
uint8 FINISHED=2
uint8 FAULT=3

# stamp: the simulation time of the verdict.
std_msgs/Header header
uint16 id
# ELIMINATED (moved during red), FINISHED (crossed the finish line) or FAULT (player
# missed its deadline; see the world's fault policy).
uint8 kind
uint64 step
# Speed |v_i| measured at the verdict, m/s.
float64 speed
string reason
