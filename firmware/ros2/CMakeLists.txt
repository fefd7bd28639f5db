# tclf_ros2: ROS 2 on the wire without ROS (docs/ros2.md). The ROS 2 message types as IDL in the
# DDS form rmw_cyclonedds_cpp uses (module pkg::msg::dds_, struct T_), compiled by idlc into C
# (tclf_ros2_msgs), and the participant that speaks them (tclf_ros2). Built with TCLF_WITH_DDS.
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)

set(idl_dir ${CMAKE_CURRENT_SOURCE_DIR}/idl)
set(idl_files
    builtin_interfaces/msg/Time.idl
    std_msgs/msg/Header.idl
    geometry_msgs/msg/Point.idl
    geometry_msgs/msg/Quaternion.idl
    geometry_msgs/msg/Pose.idl
    geometry_msgs/msg/PoseStamped.idl
    geometry_msgs/msg/PoseWithCovariance.idl
    geometry_msgs/msg/PoseWithCovarianceStamped.idl
    geometry_msgs/msg/Vector3.idl
    geometry_msgs/msg/Twist.idl
    geometry_msgs/msg/TwistWithCovariance.idl
    geometry_msgs/msg/Transform.idl
    geometry_msgs/msg/TransformStamped.idl
    nav_msgs/msg/Path.idl
    nav_msgs/msg/Odometry.idl
    tf2_msgs/msg/TFMessage.idl
    diagnostic_msgs/msg/KeyValue.idl
    diagnostic_msgs/msg/DiagnosticStatus.idl
    diagnostic_msgs/msg/DiagnosticArray.idl
    tclf_msgs/msg/TrajectoryRequestResult.idl)
list(TRANSFORM idl_files PREPEND ${idl_dir}/)
# Final extensibility (XCDR1 on the wire, as rosidl's types), no XTypes TypeInformation in
# discovery (rmw_cyclonedds_cpp announces none either, so endpoints match by type name).
idlc_generate(TARGET tclf_ros2_idl FILES ${idl_files} INCLUDES ${idl_dir} BASE_DIR ${idl_dir}
              DEFAULT_EXTENSIBILITY final NO_TYPE_INFO)
get_target_property(generated tclf_ros2_idl INTERFACE_SOURCES)
list(FILTER generated INCLUDE REGEX "\\.c$")
tclf_add_generated_c_library(tclf_ros2_msgs ${generated})
add_dependencies(tclf_ros2_msgs tclf_ros2_idl_generate)
target_include_directories(tclf_ros2_msgs SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(tclf_ros2_msgs PUBLIC CycloneDDS::ddsc)
add_library(tclf::ros2_msgs ALIAS tclf_ros2_msgs)

tclf_add_library(tclf_ros2 STATIC src/decode.cpp src/encode.cpp src/endpoints.cpp
                                  src/dds_support.cpp src/participant.cpp)
add_library(tclf::ros2 ALIAS tclf_ros2)
target_include_directories(tclf_ros2 PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# tclf_reference: its SlotExchange is the outbox's latest-value hand-over.
target_link_libraries(tclf_ros2 PUBLIC tclf_config tclf_core tclf_reference tclf_ros2_msgs
                                       Boost::headers Threads::Threads)

# tclf_ros2_node: the transport inside tclf-controller ([ros2] mode = "on"): ReferenceFrontEnd
# hands paths and corrections to the loop's ReferenceService and CorrectionService (the interface
# the SIL's scripted client calls too), LoopFeed posts the loop's reports into the Outbox from the
# loop's CycleObserver, ControllerNode builds and runs the three.
tclf_add_library(tclf_ros2_node STATIC src/ros_clock.cpp src/reference_front_end.cpp
                                       src/loop_feed.cpp src/controller_node.cpp)
add_library(tclf::ros2_node ALIAS tclf_ros2_node)
target_link_libraries(tclf_ros2_node PUBLIC tclf_ros2 tclf_loop tclf_reference tclf_localization)

# tclf-ros2-doc --markdown: docs/ros2.md's topic table from kEndpoints (test ros2_topic_table).
tclf_add_executable(tclf_ros2_doc_tool src/ros2_doc_main.cpp)
set_target_properties(tclf_ros2_doc_tool PROPERTIES OUTPUT_NAME tclf-ros2-doc)
target_link_libraries(tclf_ros2_doc_tool PRIVATE tclf_ros2 tclf_version)
