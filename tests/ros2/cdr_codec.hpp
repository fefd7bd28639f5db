#pragma once
// Cyclone DDS's own serializer and deserializer for one idlc-generated type, used as the
// reference the hand-made golden bytes are checked against: write() sends a sample through a
// writer to a reader of the same participant and returns the serialized sample the reader got
// (what a writer puts on the wire: encapsulation header, XCDR1 body, padding); read() turns bytes
// into a sample through the reader's sertype (the path a received sample takes), false when
// Cyclone refuses them.
#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>

#include <string>

#include "dds_test_support.hpp"

namespace tclf::ros2::test {

class CdrCodec {
 public:
  CdrCodec(dds_entity_t participant, const dds_topic_descriptor_t* descriptor)
      : descriptor_(descriptor) {
    std::string name = std::string("rt/tclf_test/golden/") + descriptor->m_typename;
    for (char& c : name) c = c == ':' ? '_' : c;  // DDS topic names take no ':'
    topic_ = dds_create_topic(participant, descriptor, name.c_str(), nullptr, nullptr);
    dds_qos_t* qos = dds_create_qos();
    dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
    dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
    writer_ = dds_create_writer(participant, topic_, qos, nullptr);
    reader_ = dds_create_reader(participant, topic_, qos, nullptr);
    dds_delete_qos(qos);
  }
  ~CdrCodec() {
    if (sertype_ != nullptr) ddsi_serdata_unref(typed_);
  }
  CdrCodec(const CdrCodec&) = delete;
  CdrCodec& operator=(const CdrCodec&) = delete;

  [[nodiscard]] bool ready() const { return topic_ > 0 && writer_ > 0 && reader_ > 0; }

  Bytes write(const void* sample) {
    Bytes out;
    if (dds_write(writer_, sample) != DDS_RETCODE_OK) return out;
    ddsi_serdata* serdata = nullptr;
    dds_sample_info_t info;
    const bool got =
        wait_until([&] { return dds_takecdr(reader_, &serdata, 1, &info, DDS_ANY_STATE) == 1; });
    if (!got) return out;
    out.resize(ddsi_serdata_size(serdata));
    ddsi_serdata_to_ser(serdata, 0, out.size(), out.data());
    if (sertype_ == nullptr) {
      typed_ = serdata;  // keeps the sertype alive
      sertype_ = serdata->type;
    } else {
      ddsi_serdata_unref(serdata);
    }
    return out;
  }

  // Call write() once first (it learns the reader's sertype). The sample must be zeroed; free it
  // with free_sample.
  bool read(const Bytes& bytes, void* sample) {
    if (sertype_ == nullptr) return false;
    ddsrt_iovec_t iov{};
    iov.iov_base = const_cast<unsigned char*>(bytes.data());
    iov.iov_len = static_cast<ddsrt_iov_len_t>(bytes.size());
    ddsi_serdata* serdata = ddsi_serdata_from_ser_iov(sertype_, SDK_DATA, 1, &iov, bytes.size());
    if (serdata == nullptr) return false;
    const bool ok = ddsi_serdata_to_sample(serdata, sample, nullptr, nullptr);
    ddsi_serdata_unref(serdata);
    return ok;
  }
  void free_sample(void* sample) { dds_sample_free(sample, descriptor_, DDS_FREE_CONTENTS); }

 private:
  const dds_topic_descriptor_t* descriptor_;
  dds_entity_t topic_ = 0;
  dds_entity_t writer_ = 0;
  dds_entity_t reader_ = 0;
  ddsi_serdata* typed_ = nullptr;
  const ddsi_sertype* sertype_ = nullptr;
};

}  // namespace tclf::ros2::test
