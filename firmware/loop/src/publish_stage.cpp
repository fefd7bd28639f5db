// publish: what the cycle did, for the supervisor and the log. ControllerStatus at its period
// (and at once when the challenge changed), ReferenceStatus (its pages at the same period, and a
// page at once when what it says changed), the telemetry frames, FirmwareVersion
// (version_publisher.hpp), the telemetry record.
#include <algorithm>
#include <array>
#include <limits>

#include "tclf/firmware/faults.hpp"
#include "tclf/firmware/loop_stages.hpp"

namespace tclf::firmware {

namespace {

std::uint32_t saturate_u32(std::uint64_t value) {
  return value > std::numeric_limits<std::uint32_t>::max()
             ? std::numeric_limits<std::uint32_t>::max()
             : static_cast<std::uint32_t>(value);
}

// The localization page's fields: counters that wrap as the bus carries them, the row saturated.
void add_localization(protocol::ReferenceReport& r, const LocalizationStatus& l) {
  r.loc_accepted = static_cast<std::uint16_t>(l.counters.accepted & 0xFFFFU);
  r.loc_refused = static_cast<std::uint8_t>(l.counters.refused_total() & 0xFFU);
  r.loc_refused_in_row = static_cast<std::uint8_t>(
      std::min<std::uint32_t>(l.counters.refused_in_row, protocol::kLocalizationInRowMax));
  r.loc_last_refusal = static_cast<std::uint8_t>(l.counters.last_refusal);
}

protocol::ReferenceReport report_of(const ReferenceStatus& s, const LocalizationStatus& l) {
  protocol::ReferenceReport r;
  add_localization(r, l);
  r.runtime_active = s.runtime_active;
  r.staged = s.staged;
  r.last_refusal = s.last_refusal;
  r.last_refused =
      s.last_refusal != ReferenceReason::ok && s.last_refusal_sequence == s.last_sequence;
  r.t_s = s.t_s;
  r.remaining_s = s.remaining_s;
  r.last_sequence = s.last_sequence;
  r.active_id = s.active_id;
  return r;
}

void add_reference(TelemetryRecord& rec, const ReferenceStatus& s) {
  rec.ref_runtime = s.runtime_active;
  rec.ref_id = s.active_id;
  rec.ref_remaining_s = s.remaining_s;
  rec.ref_staged = s.staged;
  rec.ref_last_sequence = s.last_sequence;
  rec.ref_last_refusal = static_cast<std::uint8_t>(s.last_refusal);
  rec.ref_refusal_sequence = s.last_refusal_sequence;
  rec.ref_stale_requests = s.stale_requests;
}

void add_localization(TelemetryRecord& rec, const LocalizationStatus& s) {
  rec.loc_accepted = s.counters.accepted;
  for (std::size_t k = 0; k < rec.loc_refused.size(); ++k) {
    rec.loc_refused[k] = s.counters.refused[k + 1];  // [0] is CorrectionRefusal::none
  }
  rec.loc_refused_in_row = s.counters.refused_in_row;
  rec.loc_last_refusal = static_cast<std::uint8_t>(s.counters.last_refusal);
  rec.loc_superseded = s.superseded;
  rec.loc_map_to_odom[0] = s.map_to_odom.x_m;
  rec.loc_map_to_odom[1] = s.map_to_odom.y_m;
  rec.loc_map_to_odom[2] = s.map_to_odom.theta_rad;
}

constexpr unsigned page_bit(protocol::ReferencePage page) {
  return 1U << static_cast<unsigned>(page);
}
constexpr unsigned kAllReferencePages = (1U << protocol::kReferencePageCount) - 1U;
// The order in which pending pages go out: the answer first, then the active reference.
constexpr std::array<protocol::ReferencePage, protocol::kReferencePageCount> kReferencePageOrder{
    protocol::ReferencePage::request, protocol::ReferencePage::trajectory,
    protocol::ReferencePage::localization, protocol::ReferencePage::progress};

}  // namespace

PublishStage::PublishStage(const FirmwareConfig& config, TelemetrySink* sink,
                           hal::TimeNs first_status_ns)
    : sink_(sink),
      status_period_ns_(hal::ms_to_ns(config.loop.status_period_ms)),
      next_status_ns_(first_status_ns),
      // Telemetry frames at 10 ms nominal, whatever the period.
      telemetry_divider_(
          static_cast<std::uint64_t>(std::max(1, 10 / std::max(1, config.loop.period_ms)))),
      next_reference_ns_(first_status_ns),
      version_(config, first_status_ns) {}

// Each stream's alive counter is used up only by a frame the bus did not refuse
// (drive::send_with_alive_counter): after a link loss it goes on from the last one sent.
void PublishStage::send_telemetry(const UpdateOutput& cmd, const WriteOutput& sent,
                                  BusWriter& out) {
  const protocol::TelemetryError error{cmd.e(0), cmd.e(1), cmd.e(2)};
  const protocol::TelemetryLyapunov lyapunov{cmd.mu, cmd.lyapunov_v, sent.constraint_g};
  (void)drive::send_with_alive_counter(out, error_counter_, [&error](std::uint8_t counter) {
    return protocol::encode(error, counter);
  });
  (void)drive::send_with_alive_counter(out, lyapunov_counter_, [&lyapunov](std::uint8_t counter) {
    return protocol::encode(lyapunov, counter);
  });
}

// Every status period all pages, one per cycle; a new answer or refusal sends the request page,
// another active reference the trajectory page, a refused pose correction the localization page,
// in this cycle (so a client never waits a period for its answer). A page the bus refused goes
// again next cycle.
void PublishStage::send_reference_status(hal::TimeNs now_ns, const ReferenceStatus& reference,
                                         const LocalizationStatus& localization, BusWriter& out) {
  const protocol::ReferenceReport now = report_of(reference, localization);
  if (now_ns >= next_reference_ns_) {
    reference_pending_ = kAllReferencePages;
    next_reference_ns_ = now_ns + status_period_ns_;
  }
  const protocol::ReferenceReport& was = published_reference_;
  if (now.last_sequence != was.last_sequence || now.last_refusal != was.last_refusal ||
      reference.last_refusal_sequence != published_refusal_sequence_) {
    reference_pending_ |= page_bit(protocol::ReferencePage::request);
  }
  if (now.active_id != was.active_id || now.runtime_active != was.runtime_active) {
    reference_pending_ |= page_bit(protocol::ReferencePage::trajectory);
  }
  if (now.loc_refused != was.loc_refused) {
    reference_pending_ |= page_bit(protocol::ReferencePage::localization);
  }
  for (const protocol::ReferencePage page : kReferencePageOrder) {
    if ((reference_pending_ & page_bit(page)) == 0) continue;
    const protocol::ReferenceStatus msg = protocol::reference_page(now, page);
    if (drive::send_with_alive_counter(
            out, reference_counter_, [&msg](std::uint8_t c) { return protocol::encode(msg, c); })) {
      reference_pending_ &= ~page_bit(page);
      (void)protocol::merge_reference_page(msg, published_reference_);
      if (page == protocol::ReferencePage::request) {
        published_refusal_sequence_ = reference.last_refusal_sequence;
      }
    }
    return;  // one page per cycle
  }
}

void PublishStage::publish(const Cycle& cycle, LoopStats& stats, BusWriter& out) {
  const hal::TimeNs now_ns = cycle.now_ns;
  const UpdateOutput& cmd = cycle.cmd;
  if (stats.cycles % telemetry_divider_ == 0) send_telemetry(cmd, cycle.sent, out);
  // Also at once when the challenge changed, so a supervisor never waits a period for it.
  if (now_ns >= next_status_ns_ || cmd.challenge != published_challenge_) {
    protocol::ControllerStatus status_msg;
    status_msg.state = cmd.state;
    status_msg.fault_bits = to_bus_faults(cmd.reasons);
    status_msg.status_bits = to_bus_status(cmd.status);
    // decode_errors already holds the wrong-CRC frames: each rejected frame counts once.
    status_msg.e2e_error_count =
        saturate_u32(stats.decode_errors + stats.e2e_repeated + stats.e2e_wrong_sequence);
    status_msg.overrun_count = saturate_u32(stats.overruns);
    status_msg.dropped_log_count = saturate_u32(stats.telemetry_dropped);
    status_msg.challenge = cmd.challenge;
    if (drive::send_with_alive_counter(out, status_counter_, [&status_msg](std::uint8_t c) {
          return protocol::encode(status_msg, c);
        })) {
      published_challenge_ = status_msg.challenge;  // else: again next cycle
    }
    next_status_ns_ = now_ns + status_period_ns_;
  }
  send_reference_status(now_ns, cmd.reference, cmd.localization, out);
  version_.publish(now_ns, out);
  if (sink_ != nullptr && !sink_->try_push(record_of(cycle))) ++stats.telemetry_dropped;
}

TelemetryRecord PublishStage::record_of(const Cycle& cycle) {
  const UpdateOutput& cmd = cycle.cmd;
  const WriteOutput& sent = cycle.sent;
  TelemetryRecord rec;
  rec.time_ns = cycle.now_ns;
  rec.t_s = cmd.t_s;
  rec.state = static_cast<std::uint8_t>(cmd.state);
  rec.reasons = cmd.reasons;
  rec.status = cmd.status;
  for (int k = 0; k < 3; ++k) {
    rec.x[k] = cmd.x(k);
    rec.x_d[k] = cmd.ref.x_d(k);
    rec.e[k] = cmd.e(k);
  }
  for (int k = 0; k < 2; ++k) {
    rec.u_r[k] = cmd.ref.u_r(k);
    rec.u_raw[k] = cmd.u_raw(k);
    rec.u[k] = sent.u_sent(k);
  }
  rec.wheel_radps[0] = sent.wheels.left_radps;
  rec.wheel_radps[1] = sent.wheels.right_radps;
  rec.lyapunov_v = cmd.lyapunov_v;
  rec.constraint_g = sent.constraint_g;
  rec.compute_ns = cycle.compute_ns;
  rec.latency_ns = cycle.wake_latency_ns;
  rec.drive_fault = static_cast<std::uint8_t>(cmd.drive_fault);
  rec.drive_fault_code = cmd.drive_fault_code;
  rec.drive_fault_node = cmd.drive_fault_node;
  add_reference(rec, cmd.reference);
  add_localization(rec, cmd.localization);
  return rec;
}

}  // namespace tclf::firmware
