<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the snake suite: snake_node_kit.runner sets FASTRTPS_DEFAULT_PROFILES_FILE
  (the variable Fast DDS 2.14, Jazzy's, reads) to this file for every node unless
  FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE is set already (your own
  profile) or SNAKE_FASTDDS_PROFILE=0 (Fast DDS's defaults).

  * Transports stay Fast DDS's own (shared memory between processes of one machine, UDPv4;
    FASTDDS_BUILTIN_TRANSPORTS, when set, decides). The UDP socket buffers are 4 MiB (the
    kernel's default is 208 KiB; net.core.rmem_max / wmem_max cap them): at 1 kHz the suite
    sends thousands of small samples per second, and a full socket buffer drops them.
  * Writers announce their samples (heartbeat) every 50 ms instead of every 3 s, so a reliable
    reader that missed a sample asks for it while the writer still holds it: the per-period
    streams keep 1000 samples (1 s at 1 kHz, snake_msgs_py.conventions.QOS_STREAM_PUBLISHER),
    which a 3 s heartbeat outlives.
  * Every participant announces itself every 0.5 s instead of every 3 s (Fast DDS's default).
    A participant that misses another's initial announcements finds it at that one's next
    periodic announcement: 1.0-2.9 s after start with the default were measured here, so a
    new snake-goal could finish before it had seen the recorder. With 0.5 s, a short-lived
    participant of the suite sees every running one within about one period;
    snake_bringup.goal_cli.SETTLE_S (2 periods) counts on it.
  ROS QoS (reliability, durability, history, depth) still comes from the nodes.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="snake_participant" is_default_profile="true">
      <rtps>
        <sendSocketBufferSize>4194304</sendSocketBufferSize>
        <listenSocketBufferSize>4194304</listenSocketBufferSize>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="snake_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
