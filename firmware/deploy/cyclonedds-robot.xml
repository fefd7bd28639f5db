<?xml version="1.0" encoding="UTF-8" ?>
<!-- Cyclone DDS on the wheelchair's network (docs/ros2.md), installed as
     /etc/tclf/cyclonedds-robot.xml: start tclf-controller with
     CYCLONEDDS_URI=file:///etc/tclf/cyclonedds-robot.xml (the unit's Environment= line).
     Without CYCLONEDDS_URI tclf stays on loopback.
     Discovery is unicast to the listed peers, with no multicast: a ROS 2 node with default
     settings finds tclf from tclf's announcement to it and answers it directly. List one Peer
     per computer whose ROS 2 nodes talk to tclf (127.0.0.1: nodes on the chair's own computer,
     e.g. Nav2), and set NetworkInterface to the interface those computers share.
     Never used by the tests (they run on tests/ros2/cyclonedds-loopback.xml). tclf adds
     Internal/MaxSampleSize itself (ros2.max_sample_size_kib). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="eth0"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <Peers>
        <Peer Address="127.0.0.1"/>
      </Peers>
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
    </Discovery>
  </Domain>
</CycloneDDS>
