<?xml version="1.0" encoding="UTF-8" ?>
<!-- The planner's Fast DDS defaults (msfi_ros/inputs.py use_middleware_profile). This is the base:
     the node writes it at start with a reader profile added for each bounded topic (targets/tle and
     sun_vector: DYNAMIC payloads, each allocated when a sample arrives and freed once taken, and at
     most tle_reader_samples samples held; inputs.py profile_text).
     Every other reader (the service's and the action's requests) reuses its payloads
     (DYNAMIC_REUSABLE): with DYNAMIC, a run of 50 MB requests stalled after 15-18 of them (the next
     took 15-36 s, then none came; 33 MB ones did not), and rmw_fastrtps's own default
     (PREALLOCATED_WITH_REALLOC) keeps each buffer at the largest size it has held. Writers: DYNAMIC.
     The QoS set in code (history, depth, reliability, durability) still applies on top of it. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_reader profile_name="msfi_reader" is_default_profile="true">
      <historyMemoryPolicy>DYNAMIC_REUSABLE</historyMemoryPolicy>
    </data_reader>
    <data_writer profile_name="msfi_writer" is_default_profile="true">
      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
    </data_writer>
  </profiles>
</dds>
