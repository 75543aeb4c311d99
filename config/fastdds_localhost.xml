<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of suspension_analysis: every participant uses UDPv4 on the loopback
     interface only (127.0.0.1), no shared memory, no other address. Loaded through
     FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE by scripts/env.sh and the tests. The
     project's nodes load a copy with a user-data port of their own on 127.0.0.1 added
     (suspension_analysis.nodes.common.own_data_port: a node restarted after a crash is fed at once). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>loopback_udp</transport_id>
      <type>UDPv4</type>
      <!-- 4 MB socket buffers (Linux doubles them, and caps them at net.core.rmem_max / wmem_max): with
           the default 208 kB a restarted load_estimator's data socket overflowed while the process was
           busy starting (bench_live restart mode: ~1000 datagrams dropped per 24 restarts, each repaired
           on a heartbeat later); 4 MB hold ~4 s of every 1 kHz stream a node takes. -->
      <receiveBufferSize>4194304</receiveBufferSize>
      <sendBufferSize>4194304</sendBufferSize>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="suspension_analysis_loopback" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <!-- Participant announcements every 0.2 s instead of Fast DDS's 3 s: a node restarted after a
               clean stop (SIGINT/SIGTERM) was sometimes discovered only at the next periodic announcement,
               1.3-2.5 s after it was built (bench/bench_live.py, restart mode); with 0.2 s it resumes in
               ~0.5 s. Cost: a few hundred bytes per participant and 0.2 s, on loopback only. -->
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>200000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
      <userTransports>
        <transport_id>loopback_udp</transport_id>
      </userTransports>
    </rtps>
  </participant>
  <!-- Reliable writers repair a lost sample on the next heartbeat, and a reliable reader delivers nothing
       of that writer past the gap until then: with Fast DDS's 3 s period one UDP datagram dropped by a
       busy receiver held a whole stream back for up to 3 s (/suspension/travel behind /imu/data: the load
       estimator took the IMU samples without potentiometers). 50 ms bounds that stall; a heartbeat is a
       few dozen bytes per writer, on loopback only. -->
  <data_writer profile_name="suspension_analysis_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
