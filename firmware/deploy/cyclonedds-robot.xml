<?xml version="1.0" encoding="UTF-8" ?>
<!-- Cyclone DDS on the wheelchair's network (docs/ros2.md): the robot's own interface, with
     multicast discovery as ROS 2 uses by default, so that Nav2 and the other nodes find tclf.
     Set NetworkInterface to the interface the ROS 2 computers share (here eth0), and start
     tclf with CYCLONEDDS_URI=file:///etc/tclf/cyclonedds-robot.xml. Never used by the tests
     (they run on tests/ros2/cyclonedds-loopback.xml). tclf adds Internal/MaxSampleSize itself
     (ros2.max_sample_size_kib). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="eth0"/></Interfaces>
      <AllowMulticast>default</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
    </Discovery>
  </Domain>
</CycloneDDS>
