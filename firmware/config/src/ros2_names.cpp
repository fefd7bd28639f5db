#include "tclf/firmware/ros2_names.hpp"

#include <cstring>

#include "tclf/firmware/config_schema.hpp"

namespace tclf::firmware {

namespace {

using Unexpected = std::unexpected<tclf::Error>;

constexpr bool is_alnum(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
}
constexpr bool is_digit(char c) { return c >= '0' && c <= '9'; }

// The tokens between '/' of a topic or namespace: none empty (no "//"), none starting with a
// digit, only [A-Za-z0-9_].
const char* token_problem(std::string_view path) {
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t end = std::min(path.find('/', start), path.size());
    const std::string_view token = path.substr(start, end - start);
    if (token.empty()) return "has an empty token (\"//\" or a '/' at the end)";
    if (is_digit(token.front())) return "has a token starting with a digit";
    for (const char c : token) {
      if (!is_alnum(c) && c != '_') return "may hold only A-Z, a-z, 0-9, '_' and '/'";
    }
    start = end + 1;
  }
  return nullptr;
}

const char* topic_problem(std::string_view text) {
  if (text.empty()) return "is empty";
  if (text.find('{') != std::string_view::npos || text.find('}') != std::string_view::npos) {
    return "uses a {substitution}, which tclf does not expand";
  }
  if (text.find('~', 1) != std::string_view::npos) return "has '~' after its first character";
  if (text == "~") return nullptr;
  if (text.starts_with("~")) {
    if (text[1] != '/') return "must continue \"~/\" after '~'";
    return token_problem(text.substr(2));
  }
  return token_problem(text.starts_with("/") ? text.substr(1) : text);
}

const char* namespace_problem(std::string_view text) {
  if (text.empty() || text == "/") return nullptr;  // the root namespace
  if (!text.starts_with("/")) return "must be \"\" or start with '/' (absolute)";
  return token_problem(text.substr(1));
}

const char* node_problem(std::string_view text) {
  if (text.empty()) return "is empty";
  if (is_digit(text.front())) return "starts with a digit";
  for (const char c : text) {
    if (!is_alnum(c) && c != '_') return "may hold only A-Z, a-z, 0-9 and '_'";
  }
  return nullptr;
}

const char* frame_problem(std::string_view text) {
  if (text.empty()) return "is empty";
  if (text.front() == '/') return "starts with '/' (tf2 frame ids have none)";
  for (const char c : text) {
    if (c <= ' ' || c > '~') return "has white space or a character outside printable ASCII";
  }
  return nullptr;
}

// Appends text to out at *length; false when it does not fit (with the NUL).
bool append(Ros2Topic& out, std::size_t& length, std::string_view text) {
  if (length + text.size() + 1 > out.size()) return false;
  if (text.empty()) return true;  // data() may be null
  std::memcpy(out.data() + length, text.data(), text.size());
  length += text.size();
  out[length] = '\0';
  return true;
}

std::string_view view(const Ros2Name& name) { return {name.data()}; }

}  // namespace

const char* ros2_name_problem(Ros2NameKind kind, std::string_view text) {
  switch (kind) {
    case Ros2NameKind::topic:
      return topic_problem(text);
    case Ros2NameKind::namespace_name:
      return namespace_problem(text);
    case Ros2NameKind::node:
      return node_problem(text);
    case Ros2NameKind::frame:
      return frame_problem(text);
  }
  return "is of an unknown kind";
}

bool resolve_ros2_topic(std::string_view node_namespace, std::string_view node,
                        std::string_view topic, Ros2Topic& out) {
  std::size_t length = 0;
  out[0] = '\0';
  if (topic.starts_with("/")) return append(out, length, topic);
  const std::string_view ns = node_namespace == "/" ? std::string_view{} : node_namespace;
  if (!append(out, length, ns)) return false;
  if (topic.starts_with("~")) {
    if (!append(out, length, "/") || !append(out, length, node)) return false;
    topic.remove_prefix(1);  // "~" alone is the node's own name; "~/x" continues with "/x"
    return append(out, length, topic);
  }
  return append(out, length, "/") && append(out, length, topic);
}

bool dds_topic_name(std::string_view fully_qualified, Ros2Topic& out) {
  std::size_t length = 0;
  out[0] = '\0';
  return append(out, length, "rt") && append(out, length, fully_qualified);
}

std::expected<void, Error> check_ros2_name_length(const ConfigKey& row, const Ros2Name& name) {
  const std::size_t length = strnlen(name.data(), name.size());
  if (length < static_cast<std::size_t>(row.min) || length > static_cast<std::size_t>(row.max)) {
    return Unexpected(Error::make(ErrorCode::invalid_argument, "%s.%s must be %d to %d characters",
                                  row.section, row.key, static_cast<int>(row.min),
                                  static_cast<int>(row.max)));
  }
  return {};
}

std::expected<void, Error> read_ros2_name(const ConfigKey& row, std::string_view text,
                                          Ros2Name& out) {
  if (text.size() < static_cast<std::size_t>(row.min) ||
      text.size() > static_cast<std::size_t>(row.max)) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "%s.%s = \"%.*s\" must be %d to %d characters", row.section,
                                  row.key, static_cast<int>(text.size()), text.data(),
                                  static_cast<int>(row.min), static_cast<int>(row.max)));
  }
  out.fill('\0');
  if (!text.empty()) std::memcpy(out.data(), text.data(), text.size());
  return {};
}

namespace {

struct NamedRow {
  const char* key;
  const Ros2Name* name;
  Ros2NameKind kind;
};

std::expected<void, Error> check_forms(const Ros2Config& r) {
  using K = Ros2NameKind;
  const NamedRow rows[] = {
      {"namespace", &r.node_namespace, K::namespace_name},
      {"node_name", &r.node_name, K::node},
      {"timed_path_topic", &r.timed_path_topic, K::topic},
      {"untimed_path_topic", &r.untimed_path_topic, K::topic},
      {"timed_path_append_topic", &r.timed_path_append_topic, K::topic},
      {"untimed_path_append_topic", &r.untimed_path_append_topic, K::topic},
      {"tf_topic", &r.tf_topic, K::topic},
      {"pose_topic", &r.pose_topic, K::topic},
      {"odom_topic", &r.odom_topic, K::topic},
      {"diagnostics_topic", &r.diagnostics_topic, K::topic},
      {"results_topic", &r.results_topic, K::topic},
      {"map_frame", &r.map_frame, K::frame},
      {"odom_frame", &r.odom_frame, K::frame},
      {"base_frame", &r.base_frame, K::frame},
  };
  for (const NamedRow& row : rows) {
    if (const char* problem = ros2_name_problem(row.kind, view(*row.name))) {
      return Unexpected(Error::make(ErrorCode::invalid_argument, "ros2.%s = \"%s\" %s", row.key,
                                    row.name->data(), problem));
    }
  }
  const std::string_view map = view(r.map_frame), odom = view(r.odom_frame);
  const std::string_view base = view(r.base_frame);
  if (map == odom || map == base || odom == base) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "ros2.map_frame = \"%s\", ros2.odom_frame = \"%s\" and "
                                  "ros2.base_frame = \"%s\" must be three different frames",
                                  r.map_frame.data(), r.odom_frame.data(), r.base_frame.data()));
  }
  return {};
}

// Two endpoints of tclf on one topic would read their own output or mix two inputs; the one
// exception is tf, read (map → odom) and written (odom → base) on the same topic.
std::expected<void, Error> check_topics_distinct(const Ros2Config& r) {
  const bool tf_in = r.correction_source == Ros2CorrectionSource::tf;
  const bool pose_in = r.correction_source == Ros2CorrectionSource::pose;
  const bool tf_used = tf_in || r.publish_odom_tf == Ros2Switch::on;
  const NamedRow rows[] = {
      {"timed_path_topic", &r.timed_path_topic, Ros2NameKind::topic},
      {"untimed_path_topic", &r.untimed_path_topic, Ros2NameKind::topic},
      {"timed_path_append_topic", &r.timed_path_append_topic, Ros2NameKind::topic},
      {"untimed_path_append_topic", &r.untimed_path_append_topic, Ros2NameKind::topic},
      {"tf_topic", tf_used ? &r.tf_topic : nullptr, Ros2NameKind::topic},
      {"pose_topic", pose_in ? &r.pose_topic : nullptr, Ros2NameKind::topic},
      {"odom_topic", &r.odom_topic, Ros2NameKind::topic},
      {"diagnostics_topic", &r.diagnostics_topic, Ros2NameKind::topic},
      {"results_topic", &r.results_topic, Ros2NameKind::topic},
  };
  const std::string_view ns = view(r.node_namespace), node = view(r.node_name);
  Ros2Topic a{}, b{};
  for (std::size_t i = 0; i < std::size(rows); ++i) {
    for (std::size_t j = i + 1; j < std::size(rows) && rows[i].name != nullptr; ++j) {
      if (rows[j].name == nullptr) continue;
      if (!resolve_ros2_topic(ns, node, view(*rows[i].name), a) ||
          !resolve_ros2_topic(ns, node, view(*rows[j].name), b)) {
        return Unexpected(Error::make(ErrorCode::invalid_argument,
                                      "ros2.%s or ros2.%s is longer than 255 characters with "
                                      "ros2.namespace and ros2.node_name",
                                      rows[i].key, rows[j].key));
      }
      if (std::string_view(a.data()) == std::string_view(b.data())) {
        return Unexpected(Error::make(ErrorCode::invalid_argument,
                                      "ros2.%s and ros2.%s are both the topic %s: give each its "
                                      "own",
                                      rows[i].key, rows[j].key, a.data()));
      }
    }
  }
  return {};
}

}  // namespace

std::expected<void, Error> validate_ros2(const Ros2Config& ros2, const LoopConfig& loop) {
  if (auto forms = check_forms(ros2); !forms) return forms;
  if (auto topics = check_topics_distinct(ros2); !topics) return topics;
  if (ros2.odom_period_ms < loop.period_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "ros2.odom_period_ms = %d is shorter than loop.period_ms = %d: "
                                  "the loop makes no odometry that often",
                                  ros2.odom_period_ms, loop.period_ms));
  }
  return {};
}

}  // namespace tclf::firmware
