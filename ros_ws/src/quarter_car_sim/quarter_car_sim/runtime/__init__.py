"""The ROS side of a loop node, in parts: parameters (:mod:`.declare`), QoS (:mod:`.qos`),
pacing (:mod:`.pacing`, pure), the wait-set loop (:mod:`.waitloop`, the only module that
touches private rclpy API), diagnostics and events (:mod:`.diagnostics`) and the process
lifecycle (:mod:`.lifecycle`)."""
