#pragma once
// A plain DDS participant playing the ROS 2 side in tests: writers and readers of the generated
// types on "rt/..." topics with the QoS a ROS 2 node would use, written here apart from the
// transport's own QoS code.
#include <dds/dds.h>

#include <functional>
#include <string>

#include "dds_test_support.hpp"

namespace tclf::ros2::test {

struct PeerQos {
  bool reliable = true;
  bool transient_local = false;
  int depth = 10;
};

class Peer {
 public:
  explicit Peer(int domain)
      : participant_(
            dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr)) {}
  ~Peer() {
    if (participant_ > 0) dds_delete(participant_);
  }
  Peer(const Peer&) = delete;
  Peer& operator=(const Peer&) = delete;
  [[nodiscard]] bool ok() const { return participant_ > 0; }
  [[nodiscard]] dds_entity_t participant() const { return participant_; }

  dds_entity_t writer(const std::string& topic, const dds_topic_descriptor_t* type,
                      PeerQos q = {}) {
    return make(topic, type, q, true);
  }
  dds_entity_t reader(const std::string& topic, const dds_topic_descriptor_t* type,
                      PeerQos q = {}) {
    return make(topic, type, q, false);
  }

  // Waits until the writer has a matched reader (the transport's), or the reader a writer.
  static bool matched(dds_entity_t entity, bool writer) {
    return wait_until([&] {
      if (writer) {
        dds_publication_matched_status_t s{};
        return dds_get_publication_matched_status(entity, &s) == 0 && s.current_count > 0;
      }
      dds_subscription_matched_status_t s{};
      return dds_get_subscription_matched_status(entity, &s) == 0 && s.current_count > 0;
    });
  }

  // Takes samples (loaned) until f returns true for one of them or the time is up.
  template <class T>
  static bool take_until(dds_entity_t reader, const std::function<bool(const T&)>& f,
                         std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
    return wait_until(
        [&] {
          void* samples[8] = {};
          dds_sample_info_t infos[8];
          const dds_return_t n = dds_take(reader, samples, infos, 8, 8);
          bool found = false;
          for (dds_return_t i = 0; i < n && !found; ++i) {
            if (infos[i].valid_data) found = f(*static_cast<const T*>(samples[i]));
          }
          if (n > 0) dds_return_loan(reader, samples, n);
          return found;
        },
        timeout);
  }

 private:
  dds_entity_t make(const std::string& topic, const dds_topic_descriptor_t* type, PeerQos q,
                    bool writer) {
    const dds_entity_t t = dds_create_topic(participant_, type, topic.c_str(), nullptr, nullptr);
    if (t < 0) return t;
    dds_qos_t* qos = dds_create_qos();
    dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, q.depth);
    dds_qset_reliability(qos, q.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                         DDS_SECS(1));
    dds_qset_durability(
        qos, q.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
    const dds_entity_t e = writer ? dds_create_writer(participant_, t, qos, nullptr)
                                  : dds_create_reader(participant_, t, qos, nullptr);
    dds_delete_qos(qos);
    return e;
  }

  dds_entity_t participant_;
};

}  // namespace tclf::ros2::test
