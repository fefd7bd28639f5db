// tclf-nav's path files: CSV and JSON (path_file.hpp).
#include "tclf/nav/path_file.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <optional>
#include <sstream>

#include "tclf/ros2/messages.hpp"

namespace tclf::nav {
namespace {

std::string at(std::string_view source, std::size_t line) {
  return std::string(source) + ":" + std::to_string(line) + ": ";
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::optional<double> to_number(std::string_view s) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double value = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (s.empty() || ec != std::errc{} || end != s.data() + s.size()) return std::nullopt;
  return value;
}

// The rules every path keeps, whatever its format; line_of(i) is where point i was written.
template <class LineOf>
std::expected<PathFile, std::string> checked(PathFile path, std::string_view source,
                                             LineOf line_of) {
  const std::size_t n = path.points.size();
  if (n < 2) {
    return std::unexpected(std::string(source) + ": " + std::to_string(n) +
                           " points; a path needs at least 2");
  }
  if (n > ros2::kMaxPathPoses) {
    return std::unexpected(std::string(source) + ": " + std::to_string(n) +
                           " points; the controller takes at most " +
                           std::to_string(ros2::kMaxPathPoses) + ": split it");
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Waypoint& p = path.points[i];
    if (!std::isfinite(p.t_s) || !std::isfinite(p.x_m) || !std::isfinite(p.y_m) ||
        !std::isfinite(p.theta_rad)) {
      return std::unexpected(at(source, line_of(i)) + "a value is not a finite number");
    }
    if (!path.timed) continue;
    if (i == 0 && p.t_s != 0.0) {
      return std::unexpected(at(source, line_of(i)) + "the first point's t is " +
                             std::to_string(p.t_s) + " s; times are from the path's start: 0");
    }
    if (i > 0 && !(p.t_s > path.points[i - 1].t_s)) {
      return std::unexpected(at(source, line_of(i)) + "t = " + std::to_string(p.t_s) +
                             " s does not increase (the point before is at " +
                             std::to_string(path.points[i - 1].t_s) + " s)");
    }
  }
  return path;
}

// ---------------------------------------------------------------------------------------- CSV

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  for (std::size_t start = 0;;) {
    const std::size_t comma = line.find(',', start);
    out.push_back(trim(line.substr(start, comma - start)));
    if (comma == std::string_view::npos) return out;
    start = comma + 1;
  }
}

struct Columns {
  int t = -1, x = -1, y = -1, theta = -1;
  std::size_t count = 0;
};

std::expected<Columns, std::string> header_columns(const std::vector<std::string_view>& cells,
                                                   const std::string& where) {
  Columns c;
  c.count = cells.size();
  for (std::size_t i = 0; i < cells.size(); ++i) {
    int* slot = cells[i] == "t"       ? &c.t
                : cells[i] == "x"     ? &c.x
                : cells[i] == "y"     ? &c.y
                : cells[i] == "theta" ? &c.theta
                                      : nullptr;
    if (slot == nullptr) {
      return std::unexpected(where + "unknown column '" + std::string(cells[i]) +
                             "': the columns are t,x,y[,theta] (timed) or x,y (untimed)");
    }
    if (*slot >= 0) return std::unexpected(where + "column " + std::string(cells[i]) + " twice");
    *slot = static_cast<int>(i);
  }
  if (c.x < 0 || c.y < 0) return std::unexpected(where + "the header needs columns x and y");
  if (c.theta >= 0 && c.t < 0) {
    return std::unexpected(where + "theta needs t: an untimed path is x,y only");
  }
  return c;
}

Columns default_columns(std::size_t count) {
  Columns c;
  c.count = count;
  if (count == 2) {
    c.x = 0;
    c.y = 1;
  } else {
    c.t = 0;
    c.x = 1;
    c.y = 2;
    if (count == 4) c.theta = 3;
  }
  return c;
}

std::expected<PathFile, std::string> parse_csv(std::string_view text, std::string_view source) {
  PathFile path;
  std::vector<std::size_t> lines;
  std::optional<Columns> columns;
  std::size_t line_no = 0;
  for (std::size_t start = 0; start <= text.size();) {
    const std::size_t end = std::min(text.find('\n', start), text.size());
    std::string_view line = text.substr(start, end - start);
    start = end + 1;
    ++line_no;
    if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) {
      line = line.substr(0, hash);
    }
    line = trim(line);
    if (line.empty()) continue;
    const std::vector<std::string_view> cells = split(line);
    const std::string where = at(source, line_no);
    if (!columns) {
      if (!to_number(cells[0])) {  // a header line
        auto header = header_columns(cells, where);
        if (!header) return std::unexpected(header.error());
        columns = *header;
        continue;
      }
      if (cells.size() < 2 || cells.size() > 4) {
        return std::unexpected(where + std::to_string(cells.size()) +
                               " columns; write x,y (untimed) or t,x,y[,theta] (timed)");
      }
      columns = default_columns(cells.size());
    }
    if (cells.size() != columns->count) {
      return std::unexpected(where + std::to_string(cells.size()) + " columns where the file has " +
                             std::to_string(columns->count));
    }
    double values[4] = {};
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const auto v = to_number(cells[i]);
      if (!v) {
        return std::unexpected(where + "'" + std::string(cells[i]) + "' is not a number");
      }
      values[i] = *v;
    }
    Waypoint p;
    if (columns->t >= 0) p.t_s = values[columns->t];
    p.x_m = values[columns->x];
    p.y_m = values[columns->y];
    if (columns->theta >= 0) p.theta_rad = values[columns->theta];
    path.points.push_back(p);
    lines.push_back(line_no);
  }
  if (columns) {
    path.timed = columns->t >= 0;
    path.has_theta = columns->theta >= 0;
  }
  return checked(std::move(path), source, [&](std::size_t i) { return lines[i]; });
}

// --------------------------------------------------------------------------------------- JSON

// Just what a path file needs: objects, arrays, numbers and key strings (no escapes but \" and
// \\); anything else is refused with its line.
class Json {
 public:
  Json(std::string_view text, std::string_view source) : text_(text), source_(source) {}

  std::expected<PathFile, std::string> parse() {
    PathFile path;
    skip();
    bool wrapped = false;
    if (peek() == '{') {  // {"points": [...]}
      ++pos_;
      std::string key;
      if (!string(key)) return fail("expected \"points\"");
      if (key != "points") return fail("unknown key \"" + key + "\"; the object holds \"points\"");
      if (!expect(':')) return fail("expected ':'");
      wrapped = true;
    }
    if (!expect('[')) return fail("expected '[' (an array of points)");
    skip();
    if (peek() == ']') {
      ++pos_;
    } else {
      for (;;) {
        lines_.push_back(line());
        auto p = point(path);
        if (!p) return std::unexpected(p.error());
        path.points.push_back(*p);
        if (expect(',')) continue;
        if (expect(']')) break;
        return fail("expected ',' or ']' after a point");
      }
    }
    if (wrapped && !expect('}')) return fail("expected '}'");
    skip();
    if (pos_ != text_.size()) return fail("text after the path");
    return checked(std::move(path), source_, [&](std::size_t i) { return lines_[i]; });
  }

 private:
  std::expected<Waypoint, std::string> point(PathFile& path) {
    if (!expect('{')) return fail("expected a point {\"x\": .., \"y\": ..}");
    Waypoint p;
    bool seen_t = false, seen_x = false, seen_y = false, seen_theta = false;
    for (bool first = true;; first = false) {
      if (expect('}')) {
        if (!first) break;
        return fail("an empty point: it needs x and y");
      }
      if (!first && !expect(',')) return fail("expected ',' or '}' in a point");
      std::string key;
      if (!string(key)) return fail("expected a key (t, x, y or theta)");
      if (!expect(':')) return fail("expected ':' after \"" + key + "\"");
      double v = 0.0;
      if (!number(v)) return fail("\"" + key + "\" must be a number");
      bool* seen = key == "t"       ? &seen_t
                   : key == "x"     ? &seen_x
                   : key == "y"     ? &seen_y
                   : key == "theta" ? &seen_theta
                                    : nullptr;
      if (seen == nullptr) return fail("unknown key \"" + key + "\"; a point has t, x, y, theta");
      if (*seen) return fail("\"" + key + "\" twice in a point");
      *seen = true;
      (key == "t" ? p.t_s : key == "x" ? p.x_m : key == "y" ? p.y_m : p.theta_rad) = v;
    }
    if (!seen_x || !seen_y) return fail("a point needs x and y");
    if (seen_theta && !seen_t) return fail("theta needs t: an untimed path is x, y only");
    if (path.points.empty()) {
      path.timed = seen_t;
      path.has_theta = seen_theta;
    } else if (seen_t != path.timed || seen_theta != path.has_theta) {
      return fail("every point must have the same keys as the first (t and theta, or not)");
    }
    return p;
  }

  bool string(std::string& out) {
    skip();
    if (peek() != '"') return false;
    for (++pos_; pos_ < text_.size(); ++pos_) {
      char c = text_[pos_];
      if (c == '"') {
        ++pos_;
        return true;
      }
      if (c == '\\' && pos_ + 1 < text_.size()) c = text_[++pos_];
      out.push_back(c);
    }
    return false;
  }
  bool number(double& out) {
    skip();
    std::size_t end = pos_;
    while (end < text_.size() &&
           std::string_view("+-.eE0123456789").find(text_[end]) != std::string_view::npos) {
      ++end;
    }
    const auto v = to_number(text_.substr(pos_, end - pos_));
    if (!v) return false;
    out = *v;
    pos_ = end;
    return true;
  }
  bool expect(char c) {
    skip();
    if (peek() != c) return false;
    ++pos_;
    return true;
  }
  void skip() {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
  }
  [[nodiscard]] char peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
  [[nodiscard]] std::size_t line() const {
    std::size_t n = 1;
    for (std::size_t i = 0; i < pos_ && i < text_.size(); ++i) n += text_[i] == '\n';
    return n;
  }
  std::unexpected<std::string> fail(const std::string& what) const {
    return std::unexpected(at(source_, line()) + what);
  }

  std::string_view text_;
  std::string_view source_;
  std::size_t pos_ = 0;
  std::vector<std::size_t> lines_;
};

}  // namespace

std::expected<PathFile, std::string> parse_path_text(std::string_view text, PathFormat format,
                                                     std::string_view source) {
  if (format == PathFormat::csv) return parse_csv(text, source);
  return Json(text, source).parse();
}

std::expected<PathFile, std::string> read_path_file(const char* path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) return std::unexpected(std::string("cannot read ") + path);
  std::stringstream text;
  text << file.rdbuf();
  const std::string content = text.str();
  if (content.size() > (std::size_t{1} << 20)) {
    return std::unexpected(std::string(path) + ": larger than 1 MiB; a path has at most " +
                           std::to_string(ros2::kMaxPathPoses) + " points");
  }
  const std::string_view name(path);
  PathFormat format = PathFormat::csv;
  if (name.ends_with(".json")) {
    format = PathFormat::json;
  } else if (!name.ends_with(".csv")) {
    const std::string_view start = trim(content);
    if (!start.empty() && (start.front() == '[' || start.front() == '{')) format = PathFormat::json;
  }
  return parse_path_text(content, format, name);
}

}  // namespace tclf::nav
