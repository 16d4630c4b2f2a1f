"""The planning service's body, free of ROS: a request resolved against its scenario,
planned (or shaped), sampled, re-simulated, checked by the verification gate and answered
with its predicted figures."""
