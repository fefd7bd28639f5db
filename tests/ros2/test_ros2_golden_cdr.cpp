// Golden CDR bytes, worked out by hand from the XCDR1 rules and the .msg layouts (not from any
// code under test), for one message of each type, checked both ways against Cyclone DDS:
//   - Cyclone's serializer writes exactly these bytes for the sample (CdrCodec::write);
//   - Cyclone's deserializer reads them back into the same sample (read, then written again);
//   - so do the forms ROS 2's rmw_cyclonedds_cpp writes (options 0, no padding at the end);
// and against the transport's own code: its decoders read the golden inputs, its encoders
// produce the golden outputs.
//
// The rules (OMG DDS-XTypes 1.3 §7.4.1 and §7.6.3.1.2; final types, PLAIN_CDR version 1):
//   encapsulation header 00 01 (CDR_LE) then 2 option bytes, which Cyclone DDS sets to the
//   number of padding bytes it adds at the end to make the body a multiple of 4;
//   the body: each primitive aligned to its size (8 for double), counted from the body's start;
//   string = uint32 length counting the NUL, the characters, the NUL; sequence = uint32 count,
//   elements; double[36] = 36 doubles, no count; boolean and octet one byte.
// IEEE 754 binary64, little-endian (the byte with the sign and exponent last):
//   0.0 = 00×8   1.0 = 00 00 00 00 00 00 f0 3f   -2.0 = ... 00 c0   0.5 = ... e0 3f
//   0.25 = ... d0 3f   4.0 = ... 10 40   -1.0 = ... f0 bf   -0.25 = ... d0 bf
//   0.0625 = ... b0 3f   0.125 = ... c0 3f
//   0.6 = 0x3FE3333333333333 = 33 33 33 33 33 33 e3 3f
//   0.8 = 0x3FE999999999999A = 9a 99 99 99 99 99 e9 3f
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>
#include <numbers>

#include "builtin_interfaces/msg/Time.h"
#include "cdr_codec.hpp"
#include "cdr_writer.hpp"
#include "dds_test_support.hpp"
#include "diagnostic_msgs/msg/DiagnosticArray.h"
#include "geometry_msgs/msg/PoseStamped.h"
#include "geometry_msgs/msg/PoseWithCovarianceStamped.h"
#include "geometry_msgs/msg/TransformStamped.h"
#include "geometry_msgs/msg/TwistWithCovariance.h"
#include "nav_msgs/msg/Odometry.h"
#include "nav_msgs/msg/Path.h"
#include "std_msgs/msg/Header.h"
#include "tclf/ros2/decode.hpp"
#include "tclf/ros2/encode.hpp"
#include "tclf/ros2/endpoints.hpp"
#include "tclf_msgs/msg/TrajectoryRequestResult.h"
#include "tf2_msgs/msg/TFMessage.h"

namespace {

using namespace tclf::ros2;
using namespace tclf::ros2::test;

// ------------------------------------------------------------------- fragments, written by hand

const Bytes kLe = hex("00 01 00 00");      // CDR_LE, no padding at the end
const Bytes kLePad2 = hex("00 01 00 02");  // CDR_LE, 2 bytes of padding at the end
const Bytes kLePad3 = hex("00 01 00 03");
const Bytes d0 = zeros(8);
const Bytes d1 = hex("00 00 00 00 00 00 f0 3f");
const Bytes dm2 = hex("00 00 00 00 00 00 00 c0");
const Bytes d05 = hex("00 00 00 00 00 00 e0 3f");
const Bytes d025 = hex("00 00 00 00 00 00 d0 3f");
const Bytes d4 = hex("00 00 00 00 00 00 10 40");
const Bytes dm1 = hex("00 00 00 00 00 00 f0 bf");
const Bytes dm025 = hex("00 00 00 00 00 00 d0 bf");
const Bytes d00625 = hex("00 00 00 00 00 00 b0 3f");
const Bytes d0125 = hex("00 00 00 00 00 00 c0 3f");
const Bytes d06 = hex("33 33 33 33 33 33 e3 3f");
const Bytes d08 = hex("9a 99 99 99 99 99 e9 3f");

// Time {sec 1700000000 = 0x6553F100, nanosec 250000000 = 0x0EE6B280}; T1 one second later.
const Bytes kT = hex("00 f1 53 65  80 b2 e6 0e");
const Bytes kT1 = hex("01 f1 53 65  80 b2 e6 0e");
// Strings: length with the NUL, characters, NUL.
const Bytes kMap = hex("04 00 00 00  6d 61 70 00");                         // "map"
const Bytes kOdom = hex("05 00 00 00  6f 64 6f 6d 00");                     // "odom"
const Bytes kBaseLink = hex("0a 00 00 00  62 61 73 65 5f 6c 69 6e 6b 00");  // "base_link"
const Bytes kEmpty = hex("01 00 00 00  00");                                // ""

const Bytes kP = cat({d1, dm2, d05});      // Point (1, -2, 0.5)
const Bytes kQ = cat({d0, d0, d06, d08});  // Quaternion (0, 0, 0.6, 0.8)
const Bytes kV = cat({d025, d4, dm1});     // Vector3 (0.25, 4, -1)
const Bytes kP0 = cat({d1, dm2, d0});      // Point (1, -2, 0)
const Bytes kQ0 = cat({d0, d0, d0, d1});   // Quaternion (0, 0, 0, 1)
// double[36] with [0] = 0.25, [7] = 0.25, [35] = 4 (the (x, y, yaw) variances).
const Bytes kPoseCov = cat({d025, zeros(6 * 8), d025, zeros(27 * 8), d4});
// double[36] with [0] = 0.0625, [35] = 0.125.
const Bytes kTwistCov = cat({d00625, zeros(34 * 8), d0125});
const Bytes kPwc = cat({kP0, kQ0, kPoseCov});  // PoseWithCovariance: 56 + 288 = 344 bytes
const Bytes kTwc = cat({d05, d0, d0, d0, d0, dm025, kTwistCov});  // 48 + 288 = 336 bytes

// ----------------------------------------------------------------------------- the messages

const Bytes kTimeGolden = cat({kLe, kT});
// [0] stamp, [8] "odom" (17 bytes), 3 bytes of padding.
const Bytes kHeaderGolden = cat({kLePad3, kT, kOdom, zeros(3)});
const Bytes kPointGolden = cat({kLe, kP});
const Bytes kQuaternionGolden = cat({kLe, kQ});
const Bytes kVector3Golden = cat({kLe, kV});
const Bytes kPoseGolden = cat({kLe, kP, kQ});
// [0] header: stamp, "odom" to 17; [17] 7 bytes: the Pose's doubles align to 24; [24] pose.
const Bytes kPoseStampedGolden = cat({kLe, kT, kOdom, zeros(7), kP, kQ});
const Bytes kPoseWithCovarianceGolden = cat({kLe, kPwc});
// [0] stamp, [8] "map" to 16: aligned already; [16] pose with covariance.
const Bytes kPoseWithCovarianceStampedGolden = cat({kLe, kT, kMap, kPwc});
const Bytes kTwistGolden = cat({kLe, kV, d0, d0, d05});
const Bytes kTwistWithCovarianceGolden = cat({kLe, kTwc});
const Bytes kTransformGolden = cat({kLe, kV, kQ});
// [0] stamp, [8] "map", [16] child "odom" to 25, [25] 7 bytes to 32, [32] transform.
const Bytes kTransformStampedGolden = cat({kLe, kT, kMap, kOdom, zeros(7), kV, kQ});
// [0] stamp, [8] "map", [16] count 2; [20] poses[0]: stamp, [28] "map" to 36, [36] 4 bytes to
// 40, [40] pose to 96; [96] poses[1]: stamp T1, [104] "" to 109, [109] 3 bytes to 112, [112]
// position (0.25, 4, -1), orientation (0, 0, 0, 1) to 168.
const Bytes kPathGolden = cat({kLe, kT, kMap, hex("02 00 00 00"), kT, kMap, zeros(4), kP, kQ, kT1,
                               kEmpty, zeros(3), kV, kQ0});
// [0] stamp, [8] "odom" to 17, [17] 3 bytes, [20] "base_link" to 34, [34] 6 bytes to 40,
// [40] pose with covariance to 384, [384] twist with covariance to 720.
const Bytes kOdometryGolden = cat({kLe, kT, kOdom, zeros(3), kBaseLink, zeros(6), kPwc, kTwc});
// [0] count 1; [4] stamp, [12] "odom" to 21, [21] 3 bytes, [24] "base_link" to 38, [38] 2
// bytes to 40, [40] translation (1, -2, 0), rotation (0, 0, 0, 1) to 96.
const Bytes kTfOdomTransform = cat({kT, kOdom, zeros(3), kBaseLink, zeros(2), kP0, kQ0});
const Bytes kTfMessageGolden = cat({kLe, hex("01 00 00 00"), kTfOdomTransform});
// Two transforms: odom → base_link as above, then [96] map → odom: stamp, [104] "map", [112]
// "odom" to 121, [121] 7 bytes to 128, [128] translation V, rotation Q to 184.
const Bytes kTfTwoGolden =
    cat({kLe, hex("02 00 00 00"), kTfOdomTransform, kT, kMap, kOdom, zeros(7), kV, kQ});
// [0] "state" to 10, [10] 2 bytes, [12] "IDLE" to 21, 3 bytes of padding.
const Bytes kKeyValueGolden = cat({kLePad3, hex("06 00 00 00  73 74 61 74 65 00"), zeros(2),
                                   hex("05 00 00 00  49 44 4c 45 00"), zeros(3)});
const Bytes kLoopTimingName =
    hex("12 00 00 00  74 63 6c 66 3a 20 6c 6f 6f 70 20 74 69 6d 69 6e 67 00");  // 18 bytes
const Bytes kOverruns = hex("09 00 00 00  6f 76 65 72 72 75 6e 73 00");         // 13 bytes
const Bytes kTclf = hex("05 00 00 00  74 63 6c 66 00");                         // 9 bytes
const Bytes k3 = hex("02 00 00 00  33 00");                                     // "3"
// [0] level 1, [1] 3 bytes, [4] name to 26, [26] 2, [28] "overruns" to 41, [41] 3, [44] "tclf"
// to 53, [53] 3, [56] values 1, [60] key "overruns" to 73, [73] 3, [76] "3" to 82, 2 at the end.
const Bytes kStatusBody = cat({hex("01"), zeros(3), kLoopTimingName, zeros(2), kOverruns, zeros(3),
                               kTclf, zeros(3), hex("01 00 00 00"), kOverruns, zeros(3), k3});
const Bytes kDiagnosticStatusGolden = cat({kLePad2, kStatusBody, zeros(2)});
// [0] stamp, [8] "" to 13, [13] 3 bytes, [16] count 1, [20] the status (its offsets + 20: the
// same padding, 20 being a multiple of 4) to 102, 2 at the end.
const Bytes kDiagnosticArrayGolden =
    cat({kLePad2, kT, kEmpty, zeros(3), hex("01 00 00 00"), kStatusBody, zeros(2)});
// [0] stamp, [8] "map", [16] request_stamp T1, [24] request_seq 7, [28] trajectory_id 0, [32]
// kind 2, [33] accepted 0, [34] reason_code 80, [35] 1 byte, [36] "unknown_frame" to 54, [54]
// 2, [56] "bad frame" to 70, 2 at the end.
const Bytes kResultGolden =
    cat({kLePad2, kT, kMap, kT1, hex("07 00 00 00  00 00 00 00  02 00 50"), zeros(1),
         hex("0e 00 00 00  75 6e 6b 6e 6f 77 6e 5f 66 72 61 6d 65 00"), zeros(2),
         hex("0a 00 00 00  62 61 64 20 66 72 61 6d 65 00"), zeros(2)});

// The form rmw_cyclonedds_cpp writes: options 0, no padding at the end.
Bytes ros_style(const Bytes& golden) {
  Bytes out = golden;
  const std::size_t pad = golden[3];
  out[2] = out[3] = 0;
  out.resize(out.size() - pad);
  return out;
}

// ------------------------------------------------------------------- samples, as C structs

constexpr builtin_interfaces_msg_dds__Time_ kTime{1700000000, 250000000};
constexpr builtin_interfaces_msg_dds__Time_ kTime1{1700000001, 250000000};
constexpr geometry_msgs_msg_dds__Point_ kPoint{1.0, -2.0, 0.5};
constexpr geometry_msgs_msg_dds__Quaternion_ kQuat{0.0, 0.0, 0.6, 0.8};
constexpr geometry_msgs_msg_dds__Vector3_ kVec{0.25, 4.0, -1.0};

void fill_pose_cov(double (&c)[36]) {
  c[0] = 0.25;
  c[7] = 0.25;
  c[35] = 4.0;
}
geometry_msgs_msg_dds__PoseWithCovariance_ pwc() {
  geometry_msgs_msg_dds__PoseWithCovariance_ m{};
  m.pose.position = {1.0, -2.0, 0.0};
  m.pose.orientation = {0.0, 0.0, 0.0, 1.0};
  fill_pose_cov(m.covariance);
  return m;
}
geometry_msgs_msg_dds__TwistWithCovariance_ twc() {
  geometry_msgs_msg_dds__TwistWithCovariance_ m{};
  m.twist.linear = {0.5, 0.0, 0.0};
  m.twist.angular = {0.0, 0.0, -0.25};
  m.covariance[0] = 0.0625;
  m.covariance[35] = 0.125;
  return m;
}
geometry_msgs_msg_dds__TransformStamped_ odom_to_base() {
  geometry_msgs_msg_dds__TransformStamped_ t{};
  t.header = {kTime, s("odom")};
  t.child_frame_id = s("base_link");
  t.transform.translation = {1.0, -2.0, 0.0};
  t.transform.rotation = {0.0, 0.0, 0.0, 1.0};
  return t;
}
geometry_msgs_msg_dds__TransformStamped_ map_to_odom() {
  geometry_msgs_msg_dds__TransformStamped_ t{};
  t.header = {kTime, s("map")};
  t.child_frame_id = s("odom");
  t.transform.translation = kVec;
  t.transform.rotation = kQuat;
  return t;
}

// Storage that the samples' pointers reach (sequences).
geometry_msgs_msg_dds__PoseStamped_ path_poses[2];
geometry_msgs_msg_dds__TransformStamped_ tf_two[2];
diagnostic_msgs_msg_dds__KeyValue_ status_values[1];
diagnostic_msgs_msg_dds__DiagnosticStatus_ statuses[1];

diagnostic_msgs_msg_dds__DiagnosticStatus_ loop_status() {
  status_values[0] = {s("overruns"), s("3")};
  diagnostic_msgs_msg_dds__DiagnosticStatus_ m{};
  m.level = 1;
  m.name = s("tclf: loop timing");
  m.message = s("overruns");
  m.hardware_id = s("tclf");
  m.values = {1, 1, status_values, false};
  return m;
}

struct Case {
  const char* ros_type;
  const dds_topic_descriptor_t* descriptor;
  std::size_t size;  // sizeof the C struct
  std::function<void(void*)> fill;
  const Bytes* golden;
};

void PrintTo(const Case& c, std::ostream* out) { *out << c.ros_type; }

template <class T>
Case make_case(const char* ros_type, const dds_topic_descriptor_t* d, std::function<void(T&)> f,
               const Bytes& golden) {
  return {ros_type, d, sizeof(T), [f](void* p) { f(*static_cast<T*>(p)); }, &golden};
}

std::vector<Case> all_cases() {
  return {
      make_case<builtin_interfaces_msg_dds__Time_>(
          "builtin_interfaces/msg/Time", &builtin_interfaces_msg_dds__Time__desc,
          [](auto& m) { m = kTime; }, kTimeGolden),
      make_case<std_msgs_msg_dds__Header_>(
          "std_msgs/msg/Header", &std_msgs_msg_dds__Header__desc,
          [](auto& m) {
            m = {kTime, s("odom")};
          },
          kHeaderGolden),
      make_case<geometry_msgs_msg_dds__Point_>(
          "geometry_msgs/msg/Point", &geometry_msgs_msg_dds__Point__desc,
          [](auto& m) { m = kPoint; }, kPointGolden),
      make_case<geometry_msgs_msg_dds__Quaternion_>(
          "geometry_msgs/msg/Quaternion", &geometry_msgs_msg_dds__Quaternion__desc,
          [](auto& m) { m = kQuat; }, kQuaternionGolden),
      make_case<geometry_msgs_msg_dds__Vector3_>(
          "geometry_msgs/msg/Vector3", &geometry_msgs_msg_dds__Vector3__desc,
          [](auto& m) { m = kVec; }, kVector3Golden),
      make_case<geometry_msgs_msg_dds__Pose_>(
          "geometry_msgs/msg/Pose", &geometry_msgs_msg_dds__Pose__desc,
          [](auto& m) {
            m = {kPoint, kQuat};
          },
          kPoseGolden),
      make_case<geometry_msgs_msg_dds__PoseStamped_>(
          "geometry_msgs/msg/PoseStamped", &geometry_msgs_msg_dds__PoseStamped__desc,
          [](auto& m) {
            m = {{kTime, s("odom")}, {kPoint, kQuat}};
          },
          kPoseStampedGolden),
      make_case<geometry_msgs_msg_dds__PoseWithCovariance_>(
          "geometry_msgs/msg/PoseWithCovariance", &geometry_msgs_msg_dds__PoseWithCovariance__desc,
          [](auto& m) { m = pwc(); }, kPoseWithCovarianceGolden),
      make_case<geometry_msgs_msg_dds__PoseWithCovarianceStamped_>(
          "geometry_msgs/msg/PoseWithCovarianceStamped",
          &geometry_msgs_msg_dds__PoseWithCovarianceStamped__desc,
          [](auto& m) {
            m.header = {kTime, s("map")};
            m.pose = pwc();
          },
          kPoseWithCovarianceStampedGolden),
      make_case<geometry_msgs_msg_dds__Twist_>(
          "geometry_msgs/msg/Twist", &geometry_msgs_msg_dds__Twist__desc,
          [](auto& m) {
            m = {kVec, {0.0, 0.0, 0.5}};
          },
          kTwistGolden),
      make_case<geometry_msgs_msg_dds__TwistWithCovariance_>(
          "geometry_msgs/msg/TwistWithCovariance",
          &geometry_msgs_msg_dds__TwistWithCovariance__desc, [](auto& m) { m = twc(); },
          kTwistWithCovarianceGolden),
      make_case<geometry_msgs_msg_dds__Transform_>(
          "geometry_msgs/msg/Transform", &geometry_msgs_msg_dds__Transform__desc,
          [](auto& m) {
            m = {kVec, kQuat};
          },
          kTransformGolden),
      make_case<geometry_msgs_msg_dds__TransformStamped_>(
          "geometry_msgs/msg/TransformStamped", &geometry_msgs_msg_dds__TransformStamped__desc,
          [](auto& m) { m = map_to_odom(); }, kTransformStampedGolden),
      make_case<nav_msgs_msg_dds__Path_>(
          "nav_msgs/msg/Path", &nav_msgs_msg_dds__Path__desc,
          [](auto& m) {
            path_poses[0] = {{kTime, s("map")}, {kPoint, kQuat}};
            path_poses[1] = {{kTime1, s("")}, {{0.25, 4.0, -1.0}, {0.0, 0.0, 0.0, 1.0}}};
            m.header = {kTime, s("map")};
            m.poses = {2, 2, path_poses, false};
          },
          kPathGolden),
      make_case<nav_msgs_msg_dds__Odometry_>(
          "nav_msgs/msg/Odometry", &nav_msgs_msg_dds__Odometry__desc,
          [](auto& m) {
            m.header = {kTime, s("odom")};
            m.child_frame_id = s("base_link");
            m.pose = pwc();
            m.twist = twc();
          },
          kOdometryGolden),
      make_case<tf2_msgs_msg_dds__TFMessage_>(
          "tf2_msgs/msg/TFMessage", &tf2_msgs_msg_dds__TFMessage__desc,
          [](auto& m) {
            tf_two[0] = odom_to_base();
            tf_two[1] = map_to_odom();
            m.transforms = {2, 2, tf_two, false};
          },
          kTfTwoGolden),
      make_case<diagnostic_msgs_msg_dds__KeyValue_>(
          "diagnostic_msgs/msg/KeyValue", &diagnostic_msgs_msg_dds__KeyValue__desc,
          [](auto& m) {
            m = {s("state"), s("IDLE")};
          },
          kKeyValueGolden),
      make_case<diagnostic_msgs_msg_dds__DiagnosticStatus_>(
          "diagnostic_msgs/msg/DiagnosticStatus", &diagnostic_msgs_msg_dds__DiagnosticStatus__desc,
          [](auto& m) { m = loop_status(); }, kDiagnosticStatusGolden),
      make_case<diagnostic_msgs_msg_dds__DiagnosticArray_>(
          "diagnostic_msgs/msg/DiagnosticArray", &diagnostic_msgs_msg_dds__DiagnosticArray__desc,
          [](auto& m) {
            statuses[0] = loop_status();
            m.header = {kTime, s("")};
            m.status = {1, 1, statuses, false};
          },
          kDiagnosticArrayGolden),
      make_case<tclf_msgs_msg_dds__TrajectoryRequestResult_>(
          "tclf_msgs/msg/TrajectoryRequestResult",
          &tclf_msgs_msg_dds__TrajectoryRequestResult__desc,
          [](auto& m) {
            m.header = {kTime, s("map")};
            m.request_stamp = kTime1;
            m.request_seq = 7;
            m.trajectory_id = 0;
            m.request_kind = 2;
            m.accepted = false;
            m.reason_code = 80;
            m.reason = s("unknown_frame");
            m.message = s("bad frame");
          },
          kResultGolden),
  };
}

// One participant for the suite (loopback, a domain of the test's own).
class WithParticipant : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    participant_ =
        dds_create_participant(static_cast<dds_domainid_t>(test_domain()), nullptr, nullptr);
  }
  static void TearDownTestSuite() { dds_delete(participant_); }
  void SetUp() override {
    require_loopback_config();
    ASSERT_GT(participant_, 0) << dds_strretcode(participant_);
  }
  static dds_entity_t participant_;
};
dds_entity_t WithParticipant::participant_ = 0;

class GoldenCdr : public WithParticipant, public ::testing::WithParamInterface<Case> {};

// Cyclone writes the hand-made bytes; it reads them (and the rmw form) back into the same sample.
TEST_P(GoldenCdr, CycloneWritesAndReadsTheHandMadeBytes) {
  const Case& c = GetParam();
  CdrCodec codec(participant_, c.descriptor);
  ASSERT_TRUE(codec.ready());
  alignas(8) unsigned char storage[1024]{};
  ASSERT_LE(c.size, sizeof storage);
  c.fill(storage);
  const Bytes written = codec.write(storage);
  EXPECT_EQ(to_hex(written), to_hex(*c.golden)) << c.ros_type << " (- Cyclone, + by hand)";
  for (const Bytes& input : {*c.golden, ros_style(*c.golden)}) {
    alignas(8) unsigned char decoded[1024]{};
    ASSERT_TRUE(codec.read(input, decoded)) << c.ros_type;
    EXPECT_EQ(to_hex(codec.write(decoded)), to_hex(*c.golden)) << c.ros_type;
    codec.free_sample(decoded);
  }
}

// The type name on the wire is ROS 2's: "pkg/msg/T" → "pkg::msg::dds_::T_".
TEST_P(GoldenCdr, TheTypeNameIsRos2s) {
  const Case& c = GetParam();
  std::array<char, kTypeNameCapacity> mangled{};
  ASSERT_TRUE(dds_type_name(c.ros_type, mangled));
  EXPECT_STREQ(c.descriptor->m_typename, mangled.data());
}

// A truncated sample is refused by Cyclone (what a reader drops and counts).
TEST_P(GoldenCdr, CycloneRefusesTruncatedBytes) {
  const Case& c = GetParam();
  CdrCodec codec(participant_, c.descriptor);
  alignas(8) unsigned char storage[1024]{};
  c.fill(storage);
  ASSERT_FALSE(codec.write(storage).empty());
  const Bytes unpadded = ros_style(*c.golden);
  Bytes cut(unpadded.begin(), unpadded.end() - 1);
  alignas(8) unsigned char decoded[1024]{};
  EXPECT_FALSE(codec.read(cut, decoded)) << c.ros_type;
}

INSTANTIATE_TEST_SUITE_P(AllTypes, GoldenCdr, ::testing::ValuesIn(all_cases()),
                         [](const ::testing::TestParamInfo<Case>& param_info) {
                           std::string name = param_info.param.ros_type;
                           std::string out;
                           for (const char ch : name) out += std::isalnum(ch) ? ch : '_';
                           return out;
                         });

TEST(GoldenTypeNames, AreTheLiteralStrings) {
  EXPECT_STREQ(nav_msgs_msg_dds__Path__desc.m_typename, "nav_msgs::msg::dds_::Path_");
  EXPECT_STREQ(tf2_msgs_msg_dds__TFMessage__desc.m_typename, "tf2_msgs::msg::dds_::TFMessage_");
  EXPECT_STREQ(tclf_msgs_msg_dds__TrajectoryRequestResult__desc.m_typename,
               "tclf_msgs::msg::dds_::TrajectoryRequestResult_");
}

// ----------------------------------------------------------- the transport's decoders and encoders

std::span<const unsigned char> span_of(const Bytes& b) { return {b.data(), b.size()}; }

TEST(GoldenDecoders, PathTimedAndUntimed) {
  auto path = std::make_unique<PathRequest>();
  for (const Bytes& input : {kPathGolden, ros_style(kPathGolden)}) {
    const DecodeReport report = decode_path(span_of(input), RequestKind::timed, "map", *path);
    ASSERT_EQ(report.status, DecodeStatus::ok) << to_string(report.status);
    EXPECT_EQ(report.stamp, (RosTime{1700000000, 250000000}));
    ASSERT_EQ(path->count, 2u);
    EXPECT_EQ(path->stamp, (RosTime{1700000000, 250000000}));
    EXPECT_EQ(path->start, (RosTime{1700000000, 250000000}));
    EXPECT_EQ(path->poses[0].x_m, 1.0);
    EXPECT_EQ(path->poses[0].y_m, -2.0);
    EXPECT_TRUE(path->poses[0].has_heading);
    EXPECT_NEAR(path->poses[0].heading_rad, 2.0 * std::atan2(0.6, 0.8), 1e-15);
    EXPECT_EQ(path->poses[0].t_s, 0.0);
    EXPECT_EQ(path->poses[1].x_m, 0.25);
    EXPECT_EQ(path->poses[1].y_m, 4.0);
    EXPECT_EQ(path->poses[1].heading_rad, 0.0);
    EXPECT_EQ(path->poses[1].t_s, 1.0);
  }
  const DecodeReport untimed =
      decode_path(span_of(kPathGolden), RequestKind::untimed, "map", *path);
  ASSERT_EQ(untimed.status, DecodeStatus::ok);
  EXPECT_EQ(path->poses[1].t_s, 0.0);
  EXPECT_EQ(path->start, RosTime{});
}

TEST(GoldenDecoders, TheMapToOdomTransformOutOfTwo) {
  PoseCorrection c{};
  const DecodeReport report = decode_tf_correction(span_of(kTfTwoGolden), "map", "odom", c);
  ASSERT_EQ(report.status, DecodeStatus::ok);
  EXPECT_EQ(report.index, 1u);
  EXPECT_EQ(c.kind, CorrectionKind::map_to_odom);
  EXPECT_EQ(c.stamp, (RosTime{1700000000, 250000000}));
  EXPECT_EQ(c.x_m, 0.25);
  EXPECT_EQ(c.y_m, 4.0);
  EXPECT_NEAR(c.heading_rad, 2.0 * std::atan2(0.6, 0.8), 1e-15);
  EXPECT_EQ(decode_tf_correction(span_of(kTfMessageGolden), "map", "odom", c).status,
            DecodeStatus::not_found);
}

TEST(GoldenDecoders, PoseWithCovarianceStamped) {
  PoseCorrection c{};
  for (const Bytes& input :
       {kPoseWithCovarianceStampedGolden, ros_style(kPoseWithCovarianceStampedGolden)}) {
    ASSERT_EQ(decode_pose_correction(span_of(input), "map", c).status, DecodeStatus::ok);
    EXPECT_EQ(c.kind, CorrectionKind::base_in_map);
    EXPECT_EQ(c.x_m, 1.0);
    EXPECT_EQ(c.y_m, -2.0);
    EXPECT_EQ(c.heading_rad, 0.0);
    EXPECT_EQ(c.covariance, (std::array<double, 9>{0.25, 0, 0, 0, 0.25, 0, 0, 0, 4.0}));
  }
}

// The test-side writer (test_ros2_decode.cpp builds its samples with it) writes the golden Path.
TEST(GoldenTestWriter, WritesTheGoldenPath) {
  CdrWriter w;
  w.header(1700000000, 250000000, "map").u32(2);
  w.header(1700000000, 250000000, "map").pose(1.0, -2.0, 0.5, 0.0, 0.0, 0.6, 0.8);
  w.header(1700000001, 250000000, "").pose(0.25, 4.0, -1.0, 0.0, 0.0, 0.0, 1.0);
  EXPECT_EQ(to_hex(w.bytes()), to_hex(kPathGolden));
}

class GoldenEncoders : public WithParticipant {};

OdometrySample odometry_sample() {
  OdometrySample o;
  o.stamp = {1700000000, 250000000};
  o.x_m = 1.0;
  o.y_m = -2.0;
  o.heading_rad = 0.0;
  o.v_mps = 0.5;
  o.omega_radps = -0.25;
  o.pose_variance = {0.25, 0.25, 0.0, 0.0, 0.0, 4.0};
  o.twist_variance = {0.0625, 0.0, 0.0, 0.0, 0.0, 0.125};
  return o;
}

TEST_F(GoldenEncoders, OdometryAndItsTransform) {
  CdrCodec odom(participant_, &nav_msgs_msg_dds__Odometry__desc);
  OdometryMessage m;
  encode_odometry(odometry_sample(), "odom", "base_link", m);
  EXPECT_EQ(to_hex(odom.write(&m.msg)), to_hex(kOdometryGolden));
  CdrCodec tf(participant_, &tf2_msgs_msg_dds__TFMessage__desc);
  TfMessage t;
  encode_odom_tf(odometry_sample(), "odom", "base_link", t);
  EXPECT_EQ(to_hex(tf.write(&t.msg)), to_hex(kTfMessageGolden));
}

TEST_F(GoldenEncoders, RequestResult) {
  CdrCodec codec(participant_, &tclf_msgs_msg_dds__TrajectoryRequestResult__desc);
  RequestResult r;
  r.stamp = {1700000000, 250000000};
  r.request_stamp = {1700000001, 250000000};
  r.request_seq = 7;
  r.kind = RequestKind::untimed;
  r.reason_code = 80;
  copy_text(r.reason, "unknown_frame");
  copy_text(r.message, "bad frame");
  ResultMessage m;
  encode_result(r, "map", m);
  EXPECT_EQ(to_hex(codec.write(&m.msg)), to_hex(kResultGolden));
}

TEST_F(GoldenEncoders, DiagnosticArray) {
  CdrCodec codec(participant_, &diagnostic_msgs_msg_dds__DiagnosticArray__desc);
  DiagnosticsMessage m;
  m.begin({1700000000, 250000000});
  ASSERT_TRUE(m.add_status(DiagLevel::warn, "tclf: loop timing", "overruns", "tclf"));
  ASSERT_TRUE(m.add_value("overruns", "3"));
  EXPECT_EQ(to_hex(codec.write(&m.msg())), to_hex(kDiagnosticArrayGolden));
}

}  // namespace
