"""sim_node: see node.py for the ROS node and the core modules beside it."""
