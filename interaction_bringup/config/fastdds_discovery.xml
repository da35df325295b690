<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile that pipeline.launch.py gives its nodes (launch argument
  dds_profile; doc/real_nao.md). Two changes from Fast DDS's defaults: each participant re-announces
  itself every 0.5 s instead of every 3 s, and one not heard from for 3 s (any traffic counts) is
  taken for dead after 3 s instead of 20 s.

  Why: a process that starts late (a node respawned after a crash) finds an existing publisher
  only when that publisher's participant next announces itself. With the default 3 s period a
  respawned retarget waited 0.1-3.3 s for the robot's joint_states (measured, idle machine), so a
  SIGKILLed node answered again after 1.4-4.1 s; with 0.5 s, 1.0-2.1 s. The cost is one small
  discovery datagram per participant per 0.5 s. Give the robot's driver (naoqi_driver2) the same
  file (FASTRTPS_DEFAULT_PROFILES_FILE) for the same bound on a real NAO.

  Why the lease: a process that dies (SIGKILL, or a node's fast exit, which skips the DDS
  goodbye) stays in its peers' discovery for the whole lease, and every publisher keeps
  serialising and sending to its dead readers. Measured with the benchmark's graph run (layouts started
  one after another): the last layout's CPU per frame 4.6-6.9 ms and NAO command p99 5.6-8.9 ms
  with the 20 s lease, 3.8-4.6 ms and 4.9-6.4 ms with 3 s; stalls with lost frames in the first
  layout after a previous run went away.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="interaction_learning_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>3</sec>
            <nanosec>0</nanosec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
