"""The composed graph: every node of the HiL graph in one process (:mod:`.compose`)."""
