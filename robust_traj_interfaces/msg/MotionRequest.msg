# The fields of a PlanMotion request, as a message (see PlanMotion.srv for their meaning).
string plant
string[] parameter_names
float64[] parameter_values
string[] uncertain_parameters
float64 start_position
float64 goal_position
float64 duration
float64 beta
float64 gamma
float64 max_input
float64 sample_period
bool smooth
string sway_measure
string method
bool shortest
string[] range_parameters
float64[] range_half_widths
float64 residual_tolerance
float64 max_speed
string from_plan_id             # re-plan from a running plan: the plan_id of a plan this
                                # planner answered; "" = a move from rest (or from
                                # start_state_*); the new move starts where that plan is at
                                # from_time, with its sensitivities carried
float64 from_time               # s after that plan's start, 0 <= from_time <= its duration
string[] start_state_names      # re-plan from a measured state: every state of the plant by
float64[] start_state_values    # name (crane: th1 th2 dth1 dth2 y dy a), sensitivities zero;
                                # empty = none; not with from_plan_id
float64[] start_positions       # a plant of several inputs (the hoist: cart, hoist): the
float64[] goal_positions        # start and goal, one value per joint (plant's joint order);
                                # empty: start_position/goal_position (0, 0: the scenario's
                                # move); a non-zero scalar is refused for such a plant
float64[] max_inputs            # a plant of several inputs: one bound per input, each > 0
                                # (the planner bounds all or none); empty: max_input for
                                # every input (0: none)
