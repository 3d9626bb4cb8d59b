"""salt_ros: SALT reach-avoid goal filtering for ROS 2 (core library and nodes)."""
