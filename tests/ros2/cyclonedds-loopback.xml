<?xml version="1.0" encoding="UTF-8" ?>
<!-- Cyclone DDS for every tclf test: loopback only. No multicast; discovery by unicast to the
     peer 127.0.0.1 (participant indices 0 to 20 of the domain), so no packet leaves lo.
     tests/ros2/CMakeLists.txt points CYCLONEDDS_URI at this file for each DDS test. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <Peers><Peer Address="127.0.0.1"/></Peers>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
    </Discovery>
  </Domain>
</CycloneDDS>
