"""ROS 2 nodes: thin plumbing (parameters, topics, services, actions) over the core library."""
