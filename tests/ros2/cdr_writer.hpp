#pragma once
// A small XCDR1 writer for building test samples that no well-behaved writer would send (NaN,
// forged counts, bad frames, big-endian). Test code, apart from the transport's reader; it is
// checked against the hand-made golden bytes (test_ros2_decode.cpp, WriterMatchesTheGolden).
#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <string_view>

#include "dds_test_support.hpp"

namespace tclf::ros2::test {

class CdrWriter {
 public:
  explicit CdrWriter(bool little_endian = true) : little_(little_endian) {
    bytes_ = {0x00, static_cast<unsigned char>(little_endian ? 0x01 : 0x00), 0x00, 0x00};
  }
  CdrWriter& u8(std::uint8_t v) { return put(v); }
  CdrWriter& u32(std::uint32_t v) { return put(v); }
  CdrWriter& i32(std::int32_t v) { return put(v); }
  CdrWriter& f64(double v) { return put(v); }
  CdrWriter& str(std::string_view s) {
    u32(static_cast<std::uint32_t>(s.size() + 1));
    bytes_.insert(bytes_.end(), s.begin(), s.end());
    bytes_.push_back(0);
    return *this;
  }
  CdrWriter& raw(const Bytes& b) {
    bytes_.insert(bytes_.end(), b.begin(), b.end());
    return *this;
  }
  CdrWriter& align(std::size_t n) {
    while ((bytes_.size() - 4) % n != 0) bytes_.push_back(0);
    return *this;
  }
  // std_msgs/Header.
  CdrWriter& header(std::int32_t sec, std::uint32_t nanosec, std::string_view frame) {
    return i32(sec).u32(nanosec).str(frame);
  }
  // geometry_msgs/Pose or Transform: 7 doubles after aligning to 8.
  CdrWriter& pose(double x, double y, double z, double qx, double qy, double qz, double qw) {
    align(8);
    for (const double v : {x, y, z, qx, qy, qz, qw}) f64(v);
    return *this;
  }
  [[nodiscard]] const Bytes& bytes() const { return bytes_; }
  [[nodiscard]] std::span<const unsigned char> span() const {
    return {bytes_.data(), bytes_.size()};
  }

 private:
  template <class T>
  CdrWriter& put(T v) {
    align(sizeof(T));
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (little_ != (std::endian::native == std::endian::little)) {
      for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
    }
    bytes_.insert(bytes_.end(), b, b + sizeof(T));
    return *this;
  }
  bool little_;
  Bytes bytes_;
};

}  // namespace tclf::ros2::test
