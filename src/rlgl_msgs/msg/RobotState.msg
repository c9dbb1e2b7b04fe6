# One robot's state at a step, as the world measures it, with the static limits a
# neighbour needs to build its share of the pair constraint (eq:second-const).

uint8 PLAYING=0
uint8 ELIMINATED=1
uint8 FINISHED=2

uint16 id
# Position p_i and velocity v_i in the playground frame (z unused, 0).
geometry_msgs/Point position
geometry_msgs/Vector3 velocity
# PLAYING, ELIMINATED or FINISHED.
uint8 status
# U_i, the acceleration bound, m/s^2.
float64 accel_limit
# V_i, the velocity bound, m/s.
float64 speed_limit
# r0, the disk radius, m.
float64 radius
