# The doll's light. Published on /doll/light at every change (reliable, transient_local),
# so a late subscriber still receives the light in force.

uint8 GREEN=1
uint8 RED=2

# stamp: the simulation time at which this light took effect.
std_msgs/Header header
# GREEN or RED.
uint8 state
# Phase index k of the schedule (1-based): green k spans [t_g_k, t_r_k), red k spans [t_r_k, t_g_k+1).
uint32 phase
# When the current light began (t_g_k or t_r_k), seconds of simulation time.
float64 phase_start
# When it next changes (t_r_k or t_g_k+1), seconds of simulation time; inf for the last green.
float64 next_change
