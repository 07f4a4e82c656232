<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS default profile the orchestrator gives every process of a run
  (FASTRTPS_DEFAULT_PROFILES_FILE, unless the user has set one). The ROS QoS of each topic
  (reliable, keep-last, durability) still come from the code; this only changes how a reliable
  writer acknowledges:

  * no heartbeat piggybacked on the data: otherwise the writers' heartbeats make the readers
    answer with ACKNACKs and re-arm the writers' heartbeat timer about once per sample, which
    wakes the Fast DDS event and shared-memory threads of both processes (measured, docs
    "Performance": lockstep about 18 % less CPU per sample without it, the mean of an
    4 + 4 runs with and without it, in alternating rounds: 793 against 972 us);
  * a periodic heartbeat every 100 ms instead of 3 s: a sample a reader has lost (a full
    shared-memory port) is repaired within about 0.1 s instead of 3 s; in the same A/B it was
    a little faster than piggyback off alone (a mean of 2.37x against 2.18x over 4 runs
    each, with overlapping ranges), probably because
    the readers' acknowledgements keep each writer's per-reader state short;
  * every participant announces itself every 250 ms instead of every 3 s (leaseAnnouncement;
    the lease stays 20 s): a process that joins a running graph (an operator's verb, the live
    view, a stranger the recorder must name) learns of the graph's participants from their
    next announcement, and waited 1.7-2.6 s for it (measured, issue 23: a parameter client
    saw /controller 1.7-2.6 s after it started; with 250 ms, 0.1-0.3 s). Seven participants
    announcing four times a second are a few dozen small datagrams a second on localhost.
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
  <participant profile_name="airspring_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
