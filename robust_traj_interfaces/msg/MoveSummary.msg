# What a plant did with one trajectory it received: the figures it measured for an executed
# move (published when its residual window ends), or why it did not execute it.
std_msgs/Header header
string plan_id                  # the trajectory's header.frame_id ("" if it had none)
string execution_id             # unique per trajectory this plant received
builtin_interfaces/Time trajectory_stamp  # the trajectory's header.stamp, as received
string status                   # "done": executed and measured; "refused": not executed;
                                # "failed": the plant's simulation stopped during the move
string message                  # why, when not "done"
string plant
string[] parameter_names        # the simulated plant's parameters
float64[] parameter_values
string sway_name                # the measure of the figures below
string sway_unit
float64 start_time              # s, simulation time
float64 duration                # s, the trajectory's length
float64 residual_window         # s
float64 transient_peak_sway     # max |sway| during the move
float64 transient_rms_sway
float64 residual_peak_sway      # max |sway| over the residual window after the move
bool has_prediction             # true when the planner's Plan for plan_id was received
float64 predicted_peak_sway
float64 predicted_residual_sway
float64 predicted_worst_residual_sway
