# 8 robots on a 16 m field for 24 s (seed 1): one elimination at 7 s, five finishes and some
# infeasible QPs, so a short node-graph game still exercises every verdict and QP outcome.
# Every key not given keeps the paper's value.
n_robots: 8
seed: 1
length: 16.0
finish_y: 8.0
duration: 24.0
