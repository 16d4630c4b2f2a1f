"""The QoS profiles the nodes and their clients share."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Service requests and replies: ROS's default keeps only the last 10, so more concurrent
# callers would lose theirs.
SERVICE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# Subscribing to a latched topic (plans, move_summary): what was published before.
LATCHED_QOS = QoSProfile(depth=50, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
# Subscribing to a latched topic for what is published from now on only (volatile: no
# history), e.g. the summary of an execution about to be sent, never an earlier one's.
LIVE_QOS = QoSProfile(depth=50, durability=DurabilityPolicy.VOLATILE,
                      reliability=ReliabilityPolicy.RELIABLE)
# Publishing a latched topic (move_summary, and plans by default): a late joiner, `ros2
# topic echo --once` and a new bag get the last message only, not an old history.
LAST_ONE_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                          reliability=ReliabilityPolicy.RELIABLE)
# Subscribing to the plant's best-effort streams (sway, joint_states) with a deep history:
# a plant running as fast as it can publishes a move in a fraction of a second.
STREAM_QOS = QoSProfile(depth=20000, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.BEST_EFFORT)
