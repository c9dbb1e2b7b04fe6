# Ground truth of every robot at step k, published by the world on /world/state.

# stamp: simulation time t_k = step * control period.
std_msgs/Header header
uint64 step
# t_k in seconds exactly as the world computed it (step * control period); header.stamp
# is the same time rounded to nanoseconds. Controllers use this one, so that a game played
# through DDS is bit-identical to the in-process one.
float64 time
# True on the last state of a game, which players do not answer.
bool game_over
RobotState[] robots
