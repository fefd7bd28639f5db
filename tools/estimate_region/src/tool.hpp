#pragma once
// Shared by the two modes of tclf-estimate-region (one trajectory, or the envelope E): the
// options, the rounding of alpha_max as written, and the editing of the TOML file.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "tclf/firmware/certificate.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/validated_config.hpp"
#include "tclf/region/envelope_region.hpp"
#include "tclf/region/region.hpp"

namespace tclf::region::tool {

namespace fw = tclf::firmware;

enum class Mode { estimate, certify, alpha_only, check };

struct Options {
  std::string config;
  std::string out;
  bool envelope = false;  // --envelope: alpha_max(E) of [envelope] instead of [trajectory]'s
  GridOptions grid{};
  ValidationOptions validation{};
  EnvelopeGridOptions envelope_grid{};
  EnvelopeValidationOptions envelope_validation{};
  Mode mode = Mode::estimate;
  std::string grid_options;  // the options that shape alpha_max, as given (for the certificate)
};

struct Estimate {
  double alpha_max = 0.0;
  int inside_failures = 0;
};

// alpha_max as written into the file: 6 significant digits, rounded down (never above the
// estimate).
inline double rounded_down(double alpha) {
  if (!(alpha > 0.0)) return 0.0;
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", alpha);
  double value = std::strtod(text, nullptr);
  if (value > alpha) {
    const double step = std::pow(10.0, std::floor(std::log10(alpha)) - 5.0);
    std::snprintf(text, sizeof text, "%.6g", value - step);
    value = std::strtod(text, nullptr);
  }
  return value;
}

// Sets `key = value` inside [section] of the TOML text (replacing the key's line, or adding it
// after the line of `after`, else after the last line of the table; a missing table is added at
// the end), keeping every comment and every other line as it is.
inline std::string with_key(const std::string& text, const std::string& section,
                            const std::string& key, const std::string& value,
                            const std::string& after = "") {
  const std::string header = "[" + section + "]";
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  const auto starts = [](const std::string& line, const std::string& word) {
    return line.rfind(word, 0) == 0 &&
           line.find_first_not_of(' ', word.size()) != std::string::npos &&
           line[line.find_first_not_of(' ', word.size())] == '=';
  };
  std::size_t begin = lines.size();
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].rfind(header, 0) == 0) begin = i;
  }
  const std::string entry = key + " = " + value;
  if (begin == lines.size()) {
    lines.push_back("");
    lines.push_back(header);
    lines.push_back(entry);
  } else {
    std::size_t end = begin + 1;
    std::size_t last = begin;  // last key line of the table
    bool done = false;
    for (; end < lines.size() && lines[end].rfind('[', 0) != 0; ++end) {
      if (starts(lines[end], key)) {
        lines[end] = entry;
        done = true;
        break;
      }
      if (!lines[end].empty() && lines[end][0] != '#') last = end;
    }
    for (std::size_t i = begin + 1; !done && !after.empty() && i < end; ++i) {
      if (starts(lines[i], after)) last = i;
    }
    if (!done) lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(last + 1), entry);
  }
  std::string out;
  for (const std::string& line : lines) out += line + "\n";
  return out;
}

inline bool read_file(const std::string& path, std::string& text) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::stringstream ss;
  ss << in.rdbuf();
  text = ss.str();
  return true;
}

// Where a certificate goes: [safety] (W of the trajectory) or [envelope] (W by envelope).
struct CertifyTarget {
  const char* section;   // "safety" or "envelope"
  const char* mode_key;  // the key set to "certified": region or mode
  std::size_t (*format_line)(const fw::FirmwareConfig&, std::string_view, char*, std::size_t);
  std::expected<void, fw::CertificateError> (*check)(const fw::FirmwareConfig&, const char*);
};

// Writes the mode key, alpha_max, then the certificate computed from the file as re-read (so the
// fingerprints are those of the values the firmware will parse), checks the result as the
// firmware does, and only then writes the file. 0, or 1 with the reason printed.
int certify_into(const Options& opt, double alpha_max, const CertifyTarget& target);

int trajectory_mode(const Options& opt, const fw::ValidatedConfig& validated);
int envelope_mode(const Options& opt, const fw::ValidatedConfig& validated);

}  // namespace tclf::region::tool
