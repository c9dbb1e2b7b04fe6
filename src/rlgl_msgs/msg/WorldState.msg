# Ground truth of every robot at step k, published by the world on /world/state.

# stamp: simulation time t_k = step * control period.
std_msgs/Header header
uint64 step
RobotState[] robots
