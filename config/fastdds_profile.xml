<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS default profile the orchestrator gives every process of a run
  (FASTRTPS_DEFAULT_PROFILES_FILE, unless the user has set one). The ROS QoS of each topic
  (reliable, keep-last, durability) still come from the code; this only changes how a reliable
  writer acknowledges:

  * no heartbeat piggybacked on the data: otherwise the writers' heartbeats make the readers
    answer with ACKNACKs and re-arm the writers' heartbeat timer about once per sample, which
    wakes the Fast DDS event and shared-memory threads of both processes (measured, README
    "Performance": lockstep about 10-25 % less CPU per sample without it);
  * a periodic heartbeat every 100 ms instead of 3 s: the readers' acknowledgements keep each
    writer's per-reader state short, and a sample a reader has lost (a full shared-memory port)
    is repaired within about 0.1 s instead of 3 s.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="airspring_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
    <qos>
      <disable_heartbeat_piggyback>true</disable_heartbeat_piggyback>
    </qos>
  </data_writer>
</profiles>
