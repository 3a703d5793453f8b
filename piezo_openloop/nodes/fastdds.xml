<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS (rmw_fastrtps, ROS 2 Jazzy) profile of this package's node processes
     (nodes/common.py ros_environment_defaults; a FASTRTPS_DEFAULT_PROFILES_FILE set by
     the user wins).  A reliable writer's heartbeat every 0.1 s instead of Fast DDS's
     3 s: a reader acknowledges the last samples at the next heartbeat, so a node that
     flushes before it exits (wait_for_all_acked) waited about a second for it. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="piezo_openloop_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
