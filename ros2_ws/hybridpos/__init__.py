"""hybridpos: a laser-cutting gantry with a galvo scanner, emulated as a ROS 2 node graph (see README)."""

__version__ = "0.1.0"
