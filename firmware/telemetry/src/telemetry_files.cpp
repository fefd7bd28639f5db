#include "tclf/firmware/telemetry_files.hpp"

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cinttypes>
#include <cstring>
#include <ctime>

namespace tclf::firmware {
namespace {

constexpr std::string_view kPrefix = "telemetry-";
constexpr std::string_view kSuffix = ".csv";

// "20261224T101530Z": ISO 8601 basic format, UTC.
void utc_stamp(char* out, std::size_t size) {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  if (gmtime_r(&now, &utc) == nullptr || std::strftime(out, size, "%Y%m%dT%H%M%SZ", &utc) == 0) {
    std::snprintf(out, size, "unknown-time");
  }
}

}  // namespace

std::optional<std::uint64_t> telemetry_file_sequence(std::string_view name) {
  if (!name.starts_with(kPrefix) || !name.ends_with(kSuffix)) return std::nullopt;
  name.remove_prefix(kPrefix.size());
  name.remove_suffix(kSuffix.size());
  std::uint64_t sequence = 0;
  const char* const end = name.data() + name.size();
  const auto [stop, error] = std::from_chars(name.data(), end, sequence);
  if (error != std::errc{} || stop == name.data() || (stop != end && *stop != '-')) {
    return std::nullopt;
  }
  return sequence;
}

std::expected<std::vector<TelemetryFile>, Error> list_telemetry_files(
    const std::string& directory) {
  DIR* dir = ::opendir(directory.c_str());
  if (dir == nullptr) {
    return std::unexpected(Error::make(ErrorCode::io, "cannot read telemetry directory %s: %s",
                                       directory.c_str(), std::strerror(errno)));
  }
  std::vector<TelemetryFile> files;
  while (const dirent* entry = ::readdir(dir)) {
    if (auto sequence = telemetry_file_sequence(entry->d_name)) {
      files.push_back({*sequence, entry->d_name});
    }
  }
  ::closedir(dir);
  std::sort(files.begin(), files.end(),
            [](const TelemetryFile& a, const TelemetryFile& b) { return a.sequence < b.sequence; });
  return files;
}

std::expected<void, Error> TelemetryFileSet::open_first() {
  close();
  const char* dir = options_.directory.c_str();
  struct stat st {};
  const char* why = nullptr;
  if (::stat(dir, &st) != 0) {
    why = std::strerror(errno);
  } else if (!S_ISDIR(st.st_mode)) {
    why = "not a directory";
  } else if (::access(dir, W_OK | X_OK) != 0) {
    why = std::strerror(errno);
  }
  if (why != nullptr) {
    return std::unexpected(Error::make(
        ErrorCode::io,
        "telemetry directory %s: %s (--log DIR needs an existing directory this user may write; "
        "the unit's LogsDirectory=tclf makes /var/log/tclf)",
        dir, why));
  }
  auto files = list_telemetry_files(options_.directory);
  if (!files) return std::unexpected(files.error());
  next_sequence_ = files->empty() ? 1 : files->back().sequence + 1;
  if (auto kept = keep_single_file_log(); !kept) return kept;
  return open_next();
}

// A regular DIR/telemetry.csv (written before there was rotation, or by hand) becomes the next
// file of the sequence instead of being replaced by the link.
std::expected<void, Error> TelemetryFileSet::keep_single_file_log() {
  const std::string link = options_.directory + "/" + kTelemetryLinkName;
  struct stat st {};
  if (::lstat(link.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return {};
  char name[64];
  std::snprintf(name, sizeof name, "telemetry-%06" PRIu64 "-earlier.csv", next_sequence_);
  const std::string kept = options_.directory + "/" + name;
  if (::rename(link.c_str(), kept.c_str()) != 0) {
    return std::unexpected(Error::make(ErrorCode::io, "cannot move %s to %s: %s", link.c_str(),
                                       kept.c_str(), std::strerror(errno)));
  }
  ++next_sequence_;
  return {};
}

std::expected<void, Error> TelemetryFileSet::open_next() {
  char stamp[32];
  utc_stamp(stamp, sizeof stamp);
  char name[64];
  std::snprintf(name, sizeof name, "telemetry-%06" PRIu64 "-%s.csv", next_sequence_, stamp);
  const std::string path = options_.directory + "/" + name;
  std::FILE* file = std::fopen(path.c_str(), "wx");  // x: O_EXCL, never another's file
  if (file == nullptr) {
    return std::unexpected(Error::make(ErrorCode::io, "cannot create telemetry file %s: %s",
                                       path.c_str(), std::strerror(errno)));
  }
  ++next_sequence_;
  close();
  file_ = file;
  link_current(name);
  prune();
  return {};
}

void TelemetryFileSet::close() {
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
}

// symlink then rename: the link always names a file, never a half-made link.
void TelemetryFileSet::link_current(const char* name) const {
  const std::string link = options_.directory + "/" + kTelemetryLinkName;
  const std::string temporary = options_.directory + "/.telemetry.csv.new";
  (void)::unlink(temporary.c_str());
  if (::symlink(name, temporary.c_str()) != 0 || ::rename(temporary.c_str(), link.c_str()) != 0) {
    warn("cannot update the link", link.c_str(), errno);
    (void)::unlink(temporary.c_str());
  }
}

void TelemetryFileSet::prune() const {
  auto files = list_telemetry_files(options_.directory);
  if (!files) {
    if (options_.warn != nullptr) options_.warn(files.error().text.data());
    return;
  }
  const std::size_t keep = std::max<std::uint32_t>(options_.keep_files, 1);
  for (std::size_t i = 0; i + keep < files->size(); ++i) {
    const std::string path = options_.directory + "/" + (*files)[i].name;
    if (::unlink(path.c_str()) != 0)
      warn("cannot delete the old telemetry file", path.c_str(), errno);
  }
}

void TelemetryFileSet::warn(const char* what, const char* path, int error) const {
  if (options_.warn == nullptr) return;
  char message[320];
  std::snprintf(message, sizeof message, "%s %s: %s", what, path, std::strerror(error));
  options_.warn(message);
}

}  // namespace tclf::firmware
