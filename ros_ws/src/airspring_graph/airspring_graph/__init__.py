"""The model of the whole HiL graph, without ROS (spec, reference, linear analysis, paper)."""
