<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of suspension_analysis: every participant uses UDPv4 on the loopback
     interface only (127.0.0.1), no shared memory, no other address. Loaded through
     FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE by scripts/env.sh and the tests. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>loopback_udp</transport_id>
      <type>UDPv4</type>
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
          <!-- A participant unheard of for 1 s is dropped (Fast DDS's default: 20 s). A node killed without
               a goodbye (SIGKILL, a crash) stays matched until then, and a new instance started while it
               is still known receives its first sample only ~3 s after its endpoints matched (measured:
               bench/bench_live.py restart mode, and a bare rclpy subscriber the same); started after the
               lease ran out it is served at once (first output 0.05 s after the node is built). 1 s is
               five announcements (leaseAnnouncement below): a participant is dropped by mistake only if
               it misses five in a row on loopback. -->
          <leaseDuration>
            <sec>1</sec>
            <nanosec>0</nanosec>
          </leaseDuration>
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
</profiles>
