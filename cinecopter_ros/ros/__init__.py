"""ROS 2 adapters shared by the nodes and the command line (QoS of the contract, node runner, message conversion)."""
