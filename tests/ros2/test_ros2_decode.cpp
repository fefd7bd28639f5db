// The decoders of incoming samples (decode.hpp) on what a careless or hostile peer sends: a
// forged length of 10⁶ poses, NaN, frames that are not ours, bad stamps and quaternions,
// every truncation and random corruption, big-endian data, a TFMessage of 1,000 transforms.
// Nothing may crash (UBSan traps in the ci build), allocate, or copy a pose of a refused path.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "alloc_counter.hpp"
#include "cdr_writer.hpp"
#include "tclf/ros2/cdr.hpp"
#include "tclf/ros2/decode.hpp"
#include "test_scale.hpp"

namespace {

using namespace tclf::ros2;
using namespace tclf::ros2::test;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A Path of n poses along x, one second apart, every frame "map".
CdrWriter path(std::uint32_t n, std::string_view frame = "map") {
  CdrWriter w;
  w.header(100, 0, frame).u32(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    w.header(100 + static_cast<std::int32_t>(i), 500, "map").pose(i * 1.0, 0.5, 0, 0, 0, 0, 1);
  }
  return w;
}

struct PathDecode : ::testing::Test {
  std::unique_ptr<PathRequest> out = std::make_unique<PathRequest>();
  DecodeReport decode(const CdrWriter& w, RequestKind kind = RequestKind::timed) {
    return decode_path(w.span(), kind, "map", *out);
  }
};

TEST_F(PathDecode, AGoodPath) {
  const DecodeReport r = decode(path(3));
  ASSERT_EQ(r.status, DecodeStatus::ok);
  ASSERT_EQ(out->count, 3u);
  EXPECT_EQ(out->start, (RosTime{100, 500}));
  EXPECT_EQ(out->poses[2].t_s, 2.0);
  EXPECT_EQ(out->poses[2].x_m, 2.0);
  EXPECT_TRUE(out->poses[2].has_heading);
}

// The count is read before anything else of the poses: a path of 10⁶ poses (whose bytes are not
// even there) is refused, and no pose of the struct is written.
TEST_F(PathDecode, TenToTheSixPosesAreRefusedBeforeAnyIsCopied) {
  out->poses[0].x_m = 42.0;
  out->count = 7;
  CdrWriter w;
  w.header(100, 0, "map").u32(1'000'000);
  const DecodeReport r = decode(w);
  EXPECT_EQ(r.status, DecodeStatus::too_many_points);
  EXPECT_EQ(r.count, 1'000'000u);
  EXPECT_EQ(r.stamp, (RosTime{100, 0}));
  EXPECT_EQ(out->poses[0].x_m, 42.0);
  EXPECT_EQ(out->count, 7u);
  EXPECT_EQ(reason_of(r.status), TransportReason::too_many_points);
  // One more than the capacity, with all its bytes: refused too.
  EXPECT_EQ(decode(path(kMaxPathPoses + 1)).status, DecodeStatus::too_many_points);
  EXPECT_EQ(decode(path(kMaxPathPoses)).status, DecodeStatus::ok);
}

TEST_F(PathDecode, ACountLargerThanTheBytesIsMalformed) {
  CdrWriter w = path(2);
  Bytes b = w.bytes();
  b[4 + 8 + 8] = 5;  // the count (after stamp and "map"): 5 poses, bytes for 2
  CdrWriter forged;
  forged.raw(Bytes(b.begin() + 4, b.end()));
  EXPECT_EQ(decode(forged).status, DecodeStatus::malformed);
}

TEST_F(PathDecode, NotANumberAnywhereIsRefusedWithItsIndex) {
  for (int field = 0; field < 7; ++field) {
    CdrWriter w;
    w.header(1, 0, "map").u32(2);
    w.header(1, 0, "map").pose(0, 0, 0, 0, 0, 0, 1);
    double v[7] = {1, 0, 0, 0, 0, 0, 1};
    v[field] = field % 2 == 0 ? kNaN : std::numeric_limits<double>::infinity();
    w.header(2, 0, "map").pose(v[0], v[1], v[2], v[3], v[4], v[5], v[6]);
    const DecodeReport r = decode(w);
    EXPECT_EQ(r.status, DecodeStatus::non_finite) << field;
    EXPECT_EQ(r.index, 1u);
  }
}

TEST_F(PathDecode, FramesMustBeTheMapFrame) {
  DecodeReport r = decode(path(2, "odom"));
  EXPECT_EQ(r.status, DecodeStatus::unknown_frame);
  EXPECT_STREQ(r.frame.data(), "odom");
  EXPECT_EQ(decode(path(2, "/map")).status, DecodeStatus::ok);  // tf2 drops the leading '/'
  CdrWriter w;
  w.header(1, 0, "map").u32(3);
  w.header(1, 0, "").pose(0, 0, 0, 0, 0, 0, 1);  // a pose may leave its frame empty
  w.header(2, 0, "map").pose(1, 0, 0, 0, 0, 0, 1);
  w.header(3, 0, "base_link").pose(2, 0, 0, 0, 0, 0, 1);
  r = decode(w);
  EXPECT_EQ(r.status, DecodeStatus::unknown_frame);
  EXPECT_EQ(r.index, 2u);
  EXPECT_STREQ(r.frame.data(), "base_link");
  // A frame longer than a Name is reported cut, not overrun.
  r = decode(path(1, std::string(300, 'f')));
  EXPECT_EQ(r.status, DecodeStatus::unknown_frame);
  EXPECT_EQ(std::string(r.frame.data()).size(), kNameCapacity - 1);
}

TEST_F(PathDecode, QuaternionsAndStamps) {
  CdrWriter zero;
  zero.header(1, 0, "map").u32(1).header(1, 0, "map").pose(3, 4, 0, 0, 0, 0, 0);
  ASSERT_EQ(decode(zero, RequestKind::untimed).status, DecodeStatus::ok);
  EXPECT_FALSE(out->poses[0].has_heading);  // no orientation given
  CdrWriter yaw;
  const double h = 0.5 * 2.0;  // yaw 2 rad
  yaw.header(1, 0, "map")
      .u32(1)
      .header(1, 0, "map")
      .pose(0, 0, 0, 0, 0, std::sin(h / 2 * 1.0), std::cos(h / 2 * 1.0));
  ASSERT_EQ(decode(yaw).status, DecodeStatus::ok);
  EXPECT_NEAR(out->poses[0].heading_rad, h, 1e-12);
  CdrWriter longer;
  longer.header(1, 0, "map").u32(1).header(1, 0, "map").pose(0, 0, 0, 0, 0, 0, 2);
  EXPECT_EQ(decode(longer).status, DecodeStatus::bad_value);
  CdrWriter nanosec;
  nanosec.header(1, 0, "map").u32(1).header(1, 1'000'000'000, "map").pose(0, 0, 0, 0, 0, 0, 1);
  EXPECT_EQ(decode(nanosec).status, DecodeStatus::bad_value);
  EXPECT_EQ(decode(nanosec, RequestKind::untimed).status, DecodeStatus::ok);  // not read
}

TEST_F(PathDecode, TimesAreRelativeToTheFirstPoseAcrossSeconds) {
  CdrWriter w;
  w.header(1, 0, "map").u32(3);
  w.header(10, 900'000'000, "map").pose(0, 0, 0, 0, 0, 0, 1);
  w.header(11, 100'000'000, "map").pose(1, 0, 0, 0, 0, 0, 1);
  w.header(9, 0, "map").pose(2, 0, 0, 0, 0, 0, 1);  // backwards: the firmware refuses it, not us
  ASSERT_EQ(decode(w).status, DecodeStatus::ok);
  EXPECT_NEAR(out->poses[1].t_s, 0.2, 1e-12);
  EXPECT_NEAR(out->poses[2].t_s, -1.9, 1e-12);
}

TEST_F(PathDecode, BigEndianDecodesTheSame) {
  CdrWriter be(false);
  be.header(100, 500, "map").u32(1).header(100, 500, "map").pose(1.5, -2.5, 0, 0, 0, 0, 1);
  ASSERT_EQ(be.bytes()[1], 0x00);
  ASSERT_EQ(decode(be).status, DecodeStatus::ok);
  EXPECT_EQ(out->poses[0].x_m, 1.5);
  EXPECT_EQ(out->poses[0].y_m, -2.5);
  EXPECT_EQ(out->start, (RosTime{100, 500}));
}

TEST_F(PathDecode, EveryTruncationIsMalformedNeverACrash) {
  const Bytes full = path(4).bytes();
  for (std::size_t n = 0; n < full.size(); ++n) {
    CdrWriter cut;
    const Bytes prefix(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(n));
    const DecodeReport r =
        decode_path({prefix.data(), prefix.size()}, RequestKind::timed, "map", *out);
    EXPECT_NE(r.status, DecodeStatus::ok) << n;
  }
}

TEST_F(PathDecode, RandomCorruptionNeverCrashesNorAllocates) {
  const Bytes full = path(8).bytes();
  std::mt19937 random(7);
  const int cases = tclf::test::scaled(20000);
  int ok = 0;
  std::size_t largest = 0;
  Bytes b = full;
  tclf::test::AllocationCounter counter;
  for (int i = 0; i < cases; ++i) {
    std::copy(full.begin(), full.end(), b.begin());
    const int flips = 1 + static_cast<int>(random() % 4);
    for (int f = 0; f < flips; ++f) b[random() % b.size()] = static_cast<unsigned char>(random());
    const DecodeReport r = decode_path({b.data(), b.size()}, RequestKind::timed, "map", *out);
    ok += r.status == DecodeStatus::ok;
    largest = std::max(largest, out->count);
  }
  const std::uint64_t allocations = counter.count();
  EXPECT_EQ(allocations, 0u);
  EXPECT_LE(largest, kMaxPathPoses);
  EXPECT_GT(ok, 0);  // some corruptions only change numbers
}

TEST(CdrReader, HeadersAndStrings) {
  // The reader views the bytes: they must outlive it.
  const Bytes xcdr2 = hex("00 07 00 00 00 00 00 00"), pl_cdr = hex("00 03 00 00");
  const Bytes short_header = hex("00 01 00");
  EXPECT_FALSE(CdrReader(xcdr2).ok());
  EXPECT_FALSE(CdrReader(pl_cdr).ok());
  EXPECT_FALSE(CdrReader(short_header).ok());
  std::string_view s;
  const Bytes no_nul = hex("00 01 00 00  03 00 00 00  61 62 63");
  const Bytes inner_nul = hex("00 01 00 00  03 00 00 00  61 00 00");
  const Bytes too_long = hex("00 01 00 00  ff ff ff ff  61 00");
  const Bytes empty = hex("00 01 00 00  00 00 00 00");
  EXPECT_FALSE(CdrReader(no_nul).read_string(s));
  EXPECT_FALSE(CdrReader(inner_nul).read_string(s));
  EXPECT_FALSE(CdrReader(too_long).read_string(s));
  CdrReader empty_reader(empty);
  EXPECT_TRUE(empty_reader.read_string(s));
  EXPECT_TRUE(s.empty());
  const Bytes four = hex("00 01 00 00  01 00 00 00");
  CdrReader sticky(four);
  std::uint32_t v = 0;
  double d = 0;
  EXPECT_FALSE(sticky.read(d));  // 8 bytes wanted, 4 there
  EXPECT_FALSE(sticky.read(v));  // and every read after a failure fails
}

// A TFMessage of n transforms between other frames, with map → odom at index `at` (or none).
CdrWriter tf_message(std::uint32_t n, std::uint32_t at, double x = 1.0) {
  CdrWriter w;
  w.u32(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    if (i == at) {
      w.header(50, 0, "map").str("odom").pose(x, 2.0, 0, 0, 0, 0, 1);
    } else {
      w.header(50, 0, "odom").str("link_" + std::to_string(i)).pose(i, 0, 0, 0, 0, 0, 1);
    }
  }
  return w;
}

TEST(TfDecode, OneThousandTransformsWithoutAllocating) {
  const CdrWriter w = tf_message(1000, 999);
  PoseCorrection c{};
  tclf::test::AllocationCounter counter;
  const DecodeReport r = decode_tf_correction(w.span(), "map", "odom", c);
  EXPECT_EQ(counter.count(), 0u);
  ASSERT_EQ(r.status, DecodeStatus::ok);
  EXPECT_EQ(r.count, 1000u);
  EXPECT_EQ(r.index, 999u);
  EXPECT_EQ(c.x_m, 1.0);
  EXPECT_EQ(decode_tf_correction(tf_message(1000, 5000).span(), "map", "odom", c).status,
            DecodeStatus::not_found);
}

TEST(TfDecode, TheNewestOfSeveralAndNaNOnlyWhenOurs) {
  CdrWriter w;
  w.u32(4);
  w.header(10, 0, "map").str("odom").pose(1, 0, 0, 0, 0, 0, 1);
  w.header(12, 0, "/map").str("/odom").pose(3, 0, 0, 0, 0, 0, 1);
  w.header(11, 0, "map").str("odom").pose(2, 0, 0, 0, 0, 0, 1);
  w.header(13, 0, "odom").str("base_link").pose(kNaN, 0, 0, 0, 0, 0, 1);  // not ours
  PoseCorrection c{};
  ASSERT_EQ(decode_tf_correction(w.span(), "map", "odom", c).status, DecodeStatus::ok);
  EXPECT_EQ(c.x_m, 3.0);
  EXPECT_EQ(c.stamp, (RosTime{12, 0}));
  CdrWriter nan;
  nan.u32(1).header(10, 0, "map").str("odom").pose(kNaN, 0, 0, 0, 0, 0, 1);
  EXPECT_EQ(decode_tf_correction(nan.span(), "map", "odom", c).status, DecodeStatus::non_finite);
  CdrWriter forged;
  forged.u32(0x7fffffff);
  EXPECT_EQ(decode_tf_correction(forged.span(), "map", "odom", c).status, DecodeStatus::malformed);
}

TEST(PoseDecode, FrameAndCovariance) {
  CdrWriter w;
  w.header(5, 0, "odom").pose(1, 2, 0, 0, 0, 0, 1);
  for (int i = 0; i < 36; ++i) w.f64(i);
  PoseCorrection c{};
  EXPECT_EQ(decode_pose_correction(w.span(), "map", c).status, DecodeStatus::unknown_frame);
  CdrWriter good;
  good.header(5, 0, "map").pose(1, 2, 0, 0, 0, 0, 1);
  for (int i = 0; i < 36; ++i) good.f64(i);
  ASSERT_EQ(decode_pose_correction(good.span(), "map", c).status, DecodeStatus::ok);
  // Rows and columns x (0), y (1), yaw (5) of the 6×6.
  EXPECT_EQ(c.covariance, (std::array<double, 9>{0, 1, 5, 6, 7, 11, 30, 31, 35}));
  CdrWriter nan;
  nan.header(5, 0, "map").pose(1, 2, 0, 0, 0, 0, 1);
  for (int i = 0; i < 36; ++i) nan.f64(i == 20 ? kNaN : 0.0);
  EXPECT_EQ(decode_pose_correction(nan.span(), "map", c).status, DecodeStatus::non_finite);
}

}  // namespace
