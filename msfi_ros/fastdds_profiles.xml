<?xml version="1.0" encoding="UTF-8" ?>
<!-- The planner's Fast DDS defaults (msfi_ros/inputs.py use_middleware_profile): every reader and
     writer allocates each sample's payload when it arrives and frees it when it is taken or removed
     (DYNAMIC). rmw_fastrtps's own default keeps each payload buffer at the largest size it has held,
     so a flood of 10 MB messages stayed in the node after the flood (measured +163 MiB after 28 of
     them; +1 MiB with this profile). The QoS set in code (history, depth, reliability, durability)
     still applies on top of it. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_reader profile_name="msfi_reader" is_default_profile="true">
      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
    </data_reader>
    <data_writer profile_name="msfi_writer" is_default_profile="true">
      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
    </data_writer>
  </profiles>
</dds>
