#pragma once
// Small JSON text helpers shared by the benchmark programs that write their own JSON.
#include <cmath>
#include <cstdio>
#include <string>
#include <string_view>

namespace tclf::bench {

// A string value's body: quotes and backslashes escaped, control characters blanked.
inline std::string json_escape(std::string_view text) {
  std::string out;
  for (const char c : text) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out;
}

// A number, or null for NaN/Inf (JSON has no non-finite numbers).
inline std::string json_number(double value) {
  if (!std::isfinite(value)) return "null";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.6g", value);
  return buffer;
}

}  // namespace tclf::bench
