#pragma once
// What the DDS tests share: the loopback-only configuration check (every test runs with
// CYCLONEDDS_URI pointing at tests/ros2/cyclonedds-loopback.xml, set by tests/ros2/CMakeLists.txt),
// a domain id of the test's own (so that tests of other runs on this machine do not meet), hex
// byte strings, and waiting for something with a bound.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace tclf::ros2::test {

using Bytes = std::vector<unsigned char>;

// A string literal as the char* of a generated C struct (idlc's strings are char*; the
// serializer only reads them).
inline char* s(const char* text) { return const_cast<char*>(text); }

// The configuration every DDS test must run with: loopback, no multicast.
inline void require_loopback_config() {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  ASSERT_NE(uri, nullptr) << "CYCLONEDDS_URI is not set: run the DDS tests through ctest, which "
                             "points it at tests/ros2/cyclonedds-loopback.xml";
  std::string path(uri);
  ASSERT_TRUE(path.starts_with("file://")) << uri;
  std::ifstream file(path.substr(7));
  std::stringstream text;
  text << file.rdbuf();
  ASSERT_NE(text.str().find("<AllowMulticast>false</AllowMulticast>"), std::string::npos) << uri;
  ASSERT_NE(text.str().find("<Peer Address=\"127.0.0.1\"/>"), std::string::npos) << uri;
}

// TCLF_TEST_DDS_DOMAIN, or one derived from the process id (1 .. 200): two test processes of
// different runs rarely share one, and within a test every participant uses the same.
inline int test_domain() {
  if (const char* text = std::getenv("TCLF_TEST_DDS_DOMAIN"); text != nullptr) {
    return std::atoi(text);
  }
  return 1 + static_cast<int>(getpid() % 200);
}

// "00 01 0a ..." (white space ignored) to bytes.
inline Bytes hex(std::string_view text) {
  Bytes out;
  int high = -1;
  for (const char c : text) {
    int v = -1;
    if (c >= '0' && c <= '9') v = c - '0';
    if (c >= 'a' && c <= 'f') v = c - 'a' + 10;
    if (c >= 'A' && c <= 'F') v = c - 'A' + 10;
    if (v < 0) continue;
    if (high < 0) {
      high = v;
    } else {
      out.push_back(static_cast<unsigned char>(high * 16 + v));
      high = -1;
    }
  }
  EXPECT_EQ(high, -1) << "odd number of hex digits in " << text;
  return out;
}

inline Bytes zeros(std::size_t n) { return Bytes(n, 0); }

inline Bytes cat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& part : parts) out.insert(out.end(), part.begin(), part.end());
  return out;
}

inline std::string to_hex(const Bytes& bytes) {
  std::string out;
  char byte[4];
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    std::snprintf(byte, sizeof byte, "%02x", bytes[i]);
    out += byte;
    out += (i % 16 == 15) ? '\n' : ' ';
  }
  return out;
}

// Polls until pred() or timeout (a bound against a hang, not a speed requirement).
template <class Pred>
bool wait_until(Pred pred, std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

}  // namespace tclf::ros2::test
