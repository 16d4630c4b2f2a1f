# What a plant did with one trajectory it received: the figures it measured for an executed
# move (published when its residual window ends), or why it did not execute it.
std_msgs/Header header
string plan_id                  # the trajectory's header.frame_id ("" if it had none)
string execution_id             # unique per trajectory this plant received
builtin_interfaces/Time trajectory_stamp  # the trajectory's header.stamp, as received
# status_code: what happened, for a client to act on without parsing text
int8 DONE=0                     # executed and measured (a replacement: the whole spliced move)
int8 REPLACED=1                 # executed up to its switch time, then replaced by a later
                                # trajectory (whose summary measures the spliced move)
int8 INVALID=-1                 # malformed: sizes, non-finite values, times not strictly
                                # increasing from 0, too many points
int8 WRONG_PLANT=-2             # for another joint, or a plan made for another plant
int8 START_MISMATCH=-3          # its first point is not where (or not as) the plant will be
int8 NOT_AT_REST=-4             # its last point is not at rest
int8 INCONSISTENT=-5            # positions, velocities and accelerations contradict each other
int8 LIMIT=-6                   # a point, or the reference between points, beyond a limit
int8 LATE=-7                    # a replacement that arrived after its switch time
int8 NOT_JOINING=-8             # a replacement that does not join the running move (another
                                # move runs, or position/velocity differ at the switch)
int8 QUEUE_FULL=-9              # queue_size moves are waiting already
int8 FAILED=-10                 # the plant's simulation stopped during the move
string status                   # "done": executed and measured; "refused": not executed;
                                # "replaced": cut at its switch time by a replacement;
                                # "failed": the plant's simulation stopped during the move
int8 status_code                # one of the constants above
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
