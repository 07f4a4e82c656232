"""The shared runtime of the HiL graph's nodes: what every node of the loop stands on, whatever
package it is in (docs, "Layout").

* the graph written down once: :mod:`.wiring` (nodes, loop topics, readers), :mod:`.vocabulary`
  (clock mode, wiring, rig backend and server, controller kind), :mod:`.contract` (the topic
  contract checked before a run), :mod:`.cdr` (the loop messages' serialized form);
* a node's per-sample logic as a pure object and its bookkeeping: :mod:`.loopcore`,
  :mod:`.ticks`, the parameter machinery and the shared tables (:mod:`.params`), the shared
  error and sample time (:mod:`.basics`);
* the ROS side of a loop node, in parts: the node base (:mod:`.graph_node`), parameters
  (:mod:`.declare`), QoS (:mod:`.qos`), pacing (:mod:`.pacing`, pure), the wait-set loop
  (:mod:`.waitloop`, the only module that touches private rclpy API), publishing
  (:mod:`.publish`), diagnostics and events (:mod:`.diagnostics`, :mod:`.events`), CPU
  placement (:mod:`.cpus`) and the process lifecycle (:mod:`.lifecycle`);
* the clock and recorder node, ``sim_clock`` (:mod:`.sim_clock`), and its bag writer
  (:mod:`.bagwriter`).
"""
