// The SIL's scripted client (sil_script.hpp): [sil] → requests → ReferenceService::submit()
// between cycles → answers.
#include "tclf/sil/sil_script.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace tclf::sil {

namespace {

using firmware::ReferenceRequest;
using firmware::RequestKind;
using firmware::StartMode;

SilError script_error(std::string_view source, std::size_t index, const std::string& what) {
  return SilError{std::string(source) + ": [[sil.request]] #" + std::to_string(index + 1) + ": " +
                  what};
}

std::expected<double, std::string> number_at(const toml::table& t, const char* key, double fallback,
                                             bool required = false) {
  const toml::node* node = t.get(key);
  if (node == nullptr) {
    if (required) return std::unexpected(std::string(key) + " is required");
    return fallback;
  }
  const std::optional<double> value = node->value<double>();
  if (!value) return std::unexpected(std::string(key) + " must be a number");
  return *value;
}

std::expected<std::uint32_t, std::string> count_at(const toml::table& t, const char* key,
                                                   std::uint32_t fallback) {
  const toml::node* node = t.get(key);
  if (node == nullptr) return fallback;
  const std::optional<std::int64_t> value = node->value_exact<std::int64_t>();
  if (!value || *value < 0 || *value > std::numeric_limits<std::uint32_t>::max()) {
    return std::unexpected(std::string(key) + " must be an integer in [0, 4294967295]");
  }
  return static_cast<std::uint32_t>(*value);
}

// mode and kind: cancel needs no kind (it is kind cancel); the others name theirs.
std::expected<void, std::string> read_mode(const toml::table& t, ReferenceRequest& rq) {
  const std::optional<std::string_view> mode = t["mode"].value<std::string_view>();
  if (!mode) return std::unexpected(std::string("mode = \"replace\" | \"append\" | \"cancel\""));
  if (*mode == "replace") {
    rq.mode = StartMode::replace;
  } else if (*mode == "append") {
    rq.mode = StartMode::append;
  } else if (*mode == "cancel") {
    rq.mode = StartMode::cancel;
  } else {
    return std::unexpected("unknown mode \"" + std::string(*mode) +
                           "\": use replace, append or cancel");
  }
  const std::optional<std::string_view> kind = t["kind"].value<std::string_view>();
  if (!kind) {
    if (rq.mode != StartMode::cancel) {
      return std::unexpected(std::string("kind = \"path\" | \"timed\" (mode cancel: omit it)"));
    }
    rq.kind = RequestKind::cancel;
  } else if (*kind == "path" || *kind == "timed" || *kind == "cancel") {
    rq.kind = *kind == "path"    ? RequestKind::path
              : *kind == "timed" ? RequestKind::timed
                                 : RequestKind::cancel;
  } else {
    return std::unexpected("unknown kind \"" + std::string(*kind) +
                           "\": use path or timed (or omit it for a cancel)");
  }
  return {};
}

// One point: path [x, y]; timed [t, x, y] or [t, x, y, heading]. Values as written (NaN too).
std::expected<void, std::string> read_point(const toml::node& node, std::size_t i,
                                            ReferenceRequest& rq) {
  const toml::array* a = node.as_array();
  const bool timed = rq.kind == RequestKind::timed;
  const std::size_t n = a == nullptr ? 0 : a->size();
  std::array<double, 4> v{};
  bool ok = timed ? (n == 3 || n == 4) : n == 2;
  for (std::size_t k = 0; ok && k < n; ++k) {
    const std::optional<double> value = (*a)[k].value<double>();
    ok = value.has_value();
    if (ok) v[k] = *value;
  }
  if (!ok) {
    return std::unexpected(
        "points[" + std::to_string(i) + "] must be " +
        (timed ? "[t_s, x_m, y_m] or [t_s, x_m, y_m, heading_rad]" : "[x_m, y_m]"));
  }
  if (i >= kMaxReferencePoints) return {};  // counted, not stored: the service refuses it
  if (timed) {
    rq.points_timed[i] = {v[0], v[1], v[2], v[3], n == 4};
  } else {
    rq.points_path[i] = {v[0], v[1]};
  }
  return {};
}

std::expected<void, std::string> read_points(const toml::table& t, ScriptedRequest& s) {
  ReferenceRequest& rq = *s.request;
  const toml::node* node = t.get("points");
  if (rq.kind == RequestKind::cancel) {
    if (node != nullptr) return std::unexpected(std::string("a cancel has no points"));
    return {};
  }
  const toml::array* points = node == nullptr ? nullptr : node->as_array();
  if (points == nullptr) return std::unexpected(std::string("points = [[...], ...] is required"));
  for (std::size_t i = 0; i < points->size(); ++i) {
    if (auto r = read_point(*points->get(i), i, rq); !r) return r;
  }
  s.points_given = points->size();
  rq.count = points->size();
  return {};
}

constexpr std::array<std::string_view, 9> kRequestKeys{
    "at_s", "mode", "kind", "id", "sequence", "cruise_mps", "end_mps", "points", "comment"};

std::expected<ScriptedRequest, std::string> read_request(const toml::table& t, std::size_t index,
                                                         std::uint32_t sequence) {
  for (const auto& [key, node] : t) {
    if (std::find(kRequestKeys.begin(), kRequestKeys.end(), key.str()) == kRequestKeys.end()) {
      return std::unexpected("unknown key " + std::string(key.str()) +
                             " (allowed: at_s, mode, kind, id, sequence, cruise_mps, end_mps, "
                             "points, comment)");
    }
  }
  ScriptedRequest s;
  s.request = std::make_unique<ReferenceRequest>();
  ReferenceRequest& rq = *s.request;
  auto at = number_at(t, "at_s", 0.0, true);
  if (!at) return std::unexpected(at.error());
  if (!(std::isfinite(*at) && *at >= 0.0)) return std::unexpected(std::string("at_s must be >= 0"));
  s.at_s = *at;
  if (auto r = read_mode(t, rq); !r) return std::unexpected(r.error());
  auto id = count_at(t, "id", static_cast<std::uint32_t>(index + 1));
  auto seq = count_at(t, "sequence", sequence);
  auto cruise = number_at(t, "cruise_mps", rq.cruise_mps);
  auto end = number_at(t, "end_mps", rq.end_mps);
  if (!id) return std::unexpected(id.error());
  if (!seq) return std::unexpected(seq.error());
  if (!cruise) return std::unexpected(cruise.error());
  if (!end) return std::unexpected(end.error());
  rq.trajectory_id = *id;
  rq.sequence = *seq;
  rq.cruise_mps = *cruise;
  rq.end_mps = *end;
  if (auto r = read_points(t, s); !r) return std::unexpected(r.error());
  return s;
}

std::expected<void, SilError> read_requests(const toml::array& list, std::string_view source,
                                            SilScript& script) {
  std::uint32_t sequence = 1;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const toml::table* t = list.get(i)->as_table();
    if (t == nullptr) return std::unexpected(script_error(source, i, "must be a table"));
    auto request = read_request(*t, i, sequence);
    if (!request) return std::unexpected(script_error(source, i, request.error()));
    sequence = request->request->sequence + 1;
    script.requests.push_back(std::move(*request));
  }
  std::stable_sort(
      script.requests.begin(), script.requests.end(),
      [](const ScriptedRequest& a, const ScriptedRequest& b) { return a.at_s < b.at_s; });
  return {};
}

}  // namespace

std::expected<SilScript, SilError> parse_sil_script(std::string_view toml_text,
                                                    std::string_view source) {
  toml::parse_result parsed = toml::parse(toml_text);
  if (!parsed) {
    return std::unexpected(
        SilError{std::string(source) + ": " + std::string(parsed.error().description())});
  }
  SilScript script;
  const toml::table* sil = parsed.table()["sil"].as_table();
  if (sil == nullptr) return script;
  for (const auto& [key, node] : *sil) {
    if (key.str() != "duration_s" && key.str() != "request") {
      return std::unexpected(SilError{std::string(source) + ": [sil] unknown key " +
                                      std::string(key.str()) + " (allowed: duration_s, request)"});
    }
  }
  if (const toml::node* d = sil->get("duration_s"); d != nullptr) {
    const std::optional<double> v = d->value<double>();
    if (!v || !(std::isfinite(*v) && *v > 0.0)) {
      return std::unexpected(
          SilError{std::string(source) + ": [sil] duration_s must be a number > 0"});
    }
    script.duration_s = *v;
  }
  if (const toml::node* r = sil->get("request"); r != nullptr) {
    const toml::array* list = r->as_array();
    if (list == nullptr) {
      return std::unexpected(SilError{std::string(source) +
                                      ": [sil] request must be an array of tables "
                                      "([[sil.request]])"});
    }
    if (auto read = read_requests(*list, source, script); !read) {
      return std::unexpected(read.error());
    }
  }
  return script;
}

std::expected<RequestClient, SilError> RequestClient::create(const firmware::FirmwareConfig& config,
                                                             firmware::ReferenceChannel& channel,
                                                             SilScript script) {
  auto service = firmware::ReferenceService::create(config, channel);
  if (!service) {
    return std::unexpected(
        SilError{"reference service: " + std::string(service.error().message())});
  }
  return RequestClient(std::make_unique<firmware::ReferenceService>(std::move(*service)),
                       std::move(script));
}

void RequestClient::send_due(double t_s, firmware::ControllerState state) {
  while (next_ < script_.requests.size() && script_.requests[next_].at_s <= t_s) {
    const ScriptedRequest& s = script_.requests[next_++];
    const ReferenceRequest& rq = *s.request;
    // The state the service checks against: the loop's last snapshot (published every cycle).
    const firmware::ReferenceAnswer answer = service_->submit(rq);
    RequestAnswer a;
    a.at_s = t_s;
    a.sequence = rq.sequence;
    a.trajectory_id = rq.trajectory_id;
    a.mode = firmware::to_string(rq.mode);
    a.kind = firmware::to_string(rq.kind);
    a.points = s.points_given;
    a.state = firmware::to_string(state);
    a.accepted = answer.has_value();
    const ReferenceReason reason = answer ? ReferenceReason::ok : answer.error().reason;
    a.reason = to_string(reason);
    a.reason_code = static_cast<int>(reason);
    if (!answer) a.message = std::string(answer.error().message());
    answers_.push_back(std::move(a));
  }
}

bool RequestClient::open_trace(const std::string& path) {
  trace_.reset(std::fopen(path.c_str(), "w"));
  if (trace_ == nullptr) return false;
  std::fprintf(trace_.get(),
               "t_s,state,runtime_active,active_id,t_ref_s,remaining_s,staged,last_sequence,"
               "last_refusal,last_refusal_sequence,stale_requests,x_d,y_d\n");
  return true;
}

void RequestClient::trace(double t_s, const firmware::CycleReport& report) {
  if (trace_ == nullptr) return;
  const firmware::ReferenceStatus& r = report.reference;
  // x_d = x − e (CycleReport: e = x − x_d): the reference the loop tracked this cycle.
  std::fprintf(trace_.get(), "%.3f,%s,%d,%u,%.3f,%.3f,%d,%u,%s,%u,%u,%.6f,%.6f\n", t_s,
               firmware::to_string(report.state), r.runtime_active ? 1 : 0,
               static_cast<unsigned>(r.active_id), r.t_s, r.remaining_s, r.staged ? 1 : 0,
               static_cast<unsigned>(r.last_sequence), to_string(r.last_refusal),
               static_cast<unsigned>(r.last_refusal_sequence),
               static_cast<unsigned>(r.stale_requests), report.pose[0] - report.error[0],
               report.pose[1] - report.error[1]);
}

namespace {

std::string json_string(std::string_view text) {
  std::string out = "\"";
  for (const char c : text) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buffer[8];
      std::snprintf(buffer, sizeof buffer, "\\u%04x", static_cast<unsigned>(c));
      out += buffer;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string csv_string(std::string_view text) {
  std::string out = "\"";
  for (const char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

}  // namespace

std::string answers_json(const std::vector<RequestAnswer>& answers) {
  std::string out = "[";
  for (const RequestAnswer& a : answers) {
    char head[160];
    std::snprintf(head, sizeof head,
                  "{\"at_s\": %.3f, \"sequence\": %u, \"id\": %u, \"points\": %zu, "
                  "\"accepted\": %s, \"reason_code\": %d, ",
                  a.at_s, static_cast<unsigned>(a.sequence), static_cast<unsigned>(a.trajectory_id),
                  a.points, a.accepted ? "true" : "false", a.reason_code);
    out += (out.size() > 1 ? ", " : "") + std::string(head);
    out += "\"mode\": " + json_string(a.mode) + ", \"kind\": " + json_string(a.kind) +
           ", \"state\": " + json_string(a.state) + ", \"reason\": " + json_string(a.reason) +
           ", \"message\": " + json_string(a.message) + "}";
  }
  return out + "]";
}

bool write_answers_csv(const std::string& path, const std::vector<RequestAnswer>& answers) {
  std::FILE* file = std::fopen(path.c_str(), "w");
  if (file == nullptr) return false;
  std::fprintf(file,
               "at_s,sequence,id,mode,kind,points,state,accepted,reason,reason_code,message\n");
  for (const RequestAnswer& a : answers) {
    std::fprintf(file, "%.3f,%u,%u,%s,%s,%zu,%s,%d,%s,%d,%s\n", a.at_s,
                 static_cast<unsigned>(a.sequence), static_cast<unsigned>(a.trajectory_id),
                 a.mode.c_str(), a.kind.c_str(), a.points, a.state.c_str(), a.accepted ? 1 : 0,
                 a.reason.c_str(), a.reason_code, csv_string(a.message).c_str());
  }
  return std::fclose(file) == 0;
}

}  // namespace tclf::sil
