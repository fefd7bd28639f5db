#pragma once
// The SIL's scripted client: run-time reference requests at set times, read from the scenario
// file's [sil] table (docs/sil-scenarios.md), sent to the firmware's ReferenceService (the one
// interface a transport calls, reference_service.hpp) between two loop cycles, i.e. never inside
// the simulated real-time step. Each answer (accepted, or the refusal's reason and message) is
// kept for the summary and the files the SIL writes.
//
//   [sil]
//   duration_s = 60                   # optional: the run's length (--duration overrides it)
//   [[sil.request]]
//   at_s = 2.0                        # SIL clock (the CSV's t_s), as [[sim.faults]] at_s
//   mode = "append"                   # replace | append | cancel
//   kind = "path"                     # path | timed (cancel: omit it)
//   id = 1                            # trajectory_id, reported back (default: 1, 2, ... by order)
//   sequence = 1                      # optional: default one more than the previous request's
//   cruise_mps = 0.6                  # path: cruise speed; end_mps: speed at its last point
//   points = [[2.0, 0.0], [2.5, 0.0]] # path: [x, y]; timed: [t, x, y] or [t, x, y, heading]
#include <cstdint>
#include <cstdio>
#include <expected>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/firmware/reference/reference_channel.hpp"
#include "tclf/firmware/reference/reference_request.hpp"
#include "tclf/firmware/reference/reference_service.hpp"
#include "tclf/sil/sil_runner.hpp"

namespace tclf::sil {

struct ScriptedRequest {
  double at_s = 0.0;
  // About 33 KB (512 timed and 512 path points): on the heap, built at start-up.
  std::unique_ptr<firmware::ReferenceRequest> request;
  std::size_t points_given = 0;  // may exceed the capacity: the service refuses too_many_points
};

struct SilScript {
  double duration_s = 0.0;                // 0: not stated
  std::vector<ScriptedRequest> requests;  // by at_s (file order among equal times)
};

// [sil] of the scenario's TOML text; no [sil]: an empty script. Refuses unknown keys, a missing
// at_s or mode, an unknown mode or kind, points of the wrong shape; values themselves (NaN, too
// many points, speeds outside E) go to the service as written, which refuses them with a reason.
std::expected<SilScript, SilError> parse_sil_script(std::string_view toml_text,
                                                    std::string_view source);

// The client: the service on the loop's channel, the script, the answers.
class RequestClient {
 public:
  static std::expected<RequestClient, SilError> create(const firmware::FirmwareConfig& config,
                                                       firmware::ReferenceChannel& channel,
                                                       SilScript script);
  RequestClient(RequestClient&&) noexcept = default;
  RequestClient& operator=(RequestClient&&) noexcept = default;
  RequestClient(const RequestClient&) = delete;
  RequestClient& operator=(const RequestClient&) = delete;

  [[nodiscard]] bool empty() const { return script_.requests.empty(); }
  [[nodiscard]] double duration_s() const { return script_.duration_s; }
  // Between two cycles: submit() every request due at SIL time t_s, in order (state: the
  // controller's, for the record).
  void send_due(double t_s, firmware::ControllerState state);
  // Per cycle, once a trace file is open: the loop's reference status.
  [[nodiscard]] bool open_trace(const std::string& path);
  void trace(double t_s, const firmware::CycleReport& report);
  [[nodiscard]] const std::vector<RequestAnswer>& answers() const { return answers_; }

 private:
  RequestClient(std::unique_ptr<firmware::ReferenceService> service, SilScript script)
      : service_(std::move(service)), script_(std::move(script)) {}

  std::unique_ptr<firmware::ReferenceService> service_;
  SilScript script_;
  std::size_t next_ = 0;
  std::vector<RequestAnswer> answers_;
  struct FileCloser {
    void operator()(std::FILE* file) const { std::fclose(file); }
  };
  std::unique_ptr<std::FILE, FileCloser> trace_;
};

// The answers as a JSON array, and as a CSV file (one row per request).
std::string answers_json(const std::vector<RequestAnswer>& answers);
bool write_answers_csv(const std::string& path, const std::vector<RequestAnswer>& answers);

}  // namespace tclf::sil
