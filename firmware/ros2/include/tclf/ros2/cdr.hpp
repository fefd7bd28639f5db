#pragma once
// A bounds-checked reader of XCDR1 (OMG DDS-XTypes 1.3 §7.4.1, "PLAIN_CDR", the encoding ROS 2
// uses for final types), over a serialized sample as it is on the wire: a 4-byte encapsulation
// header (identifier 0x0000 CDR_BE or 0x0001 CDR_LE, then 2 option bytes) and the body.
//   - a primitive of n bytes (1, 2, 4, 8) is aligned to n, counted from the start of the body;
//   - a string is a uint32 length that counts the terminating NUL, the characters, the NUL;
//   - a sequence is a uint32 element count, then the elements; a fixed array has no count.
// Every read checks that the bytes are there; the first failure sticks (ok() turns false) and
// every later read fails, so a decoder reads on and checks once. Nothing is copied or allocated.
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string_view>

namespace tclf::ros2 {

class CdrReader {
 public:
  // False ok() when the header is missing or not XCDR1 (XCDR2 and parameter lists are refused).
  explicit CdrReader(std::span<const unsigned char> sample) {
    if (sample.size() < 4 || sample[0] != 0x00 || sample[1] > 0x01) {
      ok_ = false;
      return;
    }
    swap_ = (sample[1] == 0x01) != (std::endian::native == std::endian::little);
    body_ = sample.subspan(4);
  }

  [[nodiscard]] bool ok() const { return ok_; }
  [[nodiscard]] std::size_t remaining() const { return ok_ ? body_.size() - position_ : 0; }

  bool read(std::uint8_t& value) { return primitive(value); }
  bool read(std::int32_t& value) { return primitive(value); }
  bool read(std::uint32_t& value) { return primitive(value); }
  bool read(double& value) { return primitive(value); }
  // A view of the string's characters inside the sample (without the NUL).
  bool read_string(std::string_view& value) {
    std::uint32_t length = 0;
    if (!primitive(length)) return false;
    if (length == 0) {  // not what a ROS 2 writer sends, but an empty string all the same
      value = {};
      return true;
    }
    if (length > remaining()) return fail();
    const char* chars = reinterpret_cast<const char*>(body_.data() + position_);
    if (chars[length - 1] != '\0' || std::memchr(chars, '\0', length - 1) != nullptr) {
      return fail();  // not NUL-terminated, or a NUL inside
    }
    value = {chars, length - 1};
    position_ += length;
    return true;
  }
  // A sequence's element count; fails when even elements of min_element_bytes each could not
  // fit in what is left (so a forged count is refused before anything is read).
  bool read_sequence_length(std::uint32_t& count, std::size_t min_element_bytes) {
    if (!primitive(count)) return false;
    if (min_element_bytes > 0 && count > remaining() / min_element_bytes) return fail();
    return true;
  }
  bool align(std::size_t n) {
    const std::size_t padded = (position_ + n - 1) / n * n;
    if (!ok_ || padded > body_.size()) return fail();
    position_ = padded;
    return true;
  }

 private:
  bool fail() {
    ok_ = false;
    return false;
  }
  template <class T>
  bool primitive(T& value) {
    if (!align(sizeof(T)) || sizeof(T) > remaining()) return fail();
    unsigned char bytes[sizeof(T)];
    std::memcpy(bytes, body_.data() + position_, sizeof(T));
    if (swap_) {
      for (std::size_t i = 0; i < sizeof(T) / 2; ++i) {
        const unsigned char b = bytes[i];
        bytes[i] = bytes[sizeof(T) - 1 - i];
        bytes[sizeof(T) - 1 - i] = b;
      }
    }
    std::memcpy(&value, bytes, sizeof(T));
    position_ += sizeof(T);
    return true;
  }

  std::span<const unsigned char> body_{};
  std::size_t position_ = 0;
  bool swap_ = false;
  bool ok_ = true;
};

}  // namespace tclf::ros2
