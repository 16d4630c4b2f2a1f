"""Recorded runs: the typestore shared by the recorder and the analyser, reading a
rosbag2 bag, finding its moves, their figures (on the shared sway measure) and the
report.  rosbags only, no rclpy."""
