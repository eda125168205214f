<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (rmw_fastrtps_cpp) profile for camera-sized images between processes on one host.

  Fast DDS's built-in shared-memory transport has a 512 KB segment per participant, smaller than one
  640x480 rgb8 frame (900 KB): such frames go over UDP loopback in 64 KB fragments, and a lost fragment
  loses the frame. This profile gives each participant a 32 MB segment (about 11 frames of 1280x720
  rgb8) and keeps UDP (with 8 MB socket buffers) for other hosts. The publisher's segment is the one
  that counts: export it for every process of the camera pipeline, the camera driver included:

      export FASTRTPS_DEFAULT_PROFILES_FILE=$(circlat dds-profile)

  The launch file sets it for what it launches (argument dds_profile). README "Speed" has the numbers.
-->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>circlat_shm</transport_id>
        <type>SHM</type>
        <segment_size>33554432</segment_size>
        <maxMessageSize>4194304</maxMessageSize>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>circlat_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>8388608</sendBufferSize>
        <receiveBufferSize>8388608</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="circlat_large_images" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>circlat_shm</transport_id>
          <transport_id>circlat_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
