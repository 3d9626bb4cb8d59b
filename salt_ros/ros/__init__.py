"""The ROS 2 side: the nodes, the client, the graph launcher, sessions, replay and bags.

The only package that imports rclpy; it sits on top of the core library.
"""
