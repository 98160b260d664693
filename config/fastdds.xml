<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for the processes of hover_afsmc, loaded when no profile file of
  your own is set (FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE).

  A reliable writer learns that a reader has its last samples only at its next
  heartbeat, every 3 s by default; a plant ending a run waits for that acknowledgment
  before it exits.  A heartbeat every 100 ms bounds that wait; it costs a few small
  messages per second per reader.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="hover_afsmc_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
