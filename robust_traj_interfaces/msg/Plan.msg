# A plan the planner node returned, published on its latched plan topic.
std_msgs/Header header
string plan_id                  # unique per plan; the trajectory's header.frame_id carries it
MotionRequest request           # as received
MotionRequest resolved          # with every default filled in and all plant parameters
trajectory_msgs/JointTrajectory trajectory
float64 effort
float64 cost
float64 solve_time
string sway_name
string sway_unit
float64 residual_window
float64 predicted_peak_sway
float64 predicted_rms_sway
float64 predicted_residual_sway
float64 predicted_worst_residual_sway
string[] perturbation_labels
float64[] perturbed_residual_sway
