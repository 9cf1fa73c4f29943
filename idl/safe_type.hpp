#pragma once
// The generated TypeSupport with a decoding that cannot take the process down.
//
// fastddsgen's PubSubType::deserialize catches only fastcdr's NotEnoughMemoryException. A payload with a bad
// encapsulation header (or any other malformed field fastcdr rejects with BadParamException) escapes as an
// exception from inside the DataReader and terminates the process: one malformed sample from any participant
// on the domain would kill plant_sim or actuator_gw. Found by tests/fuzz/dds_sample_fuzz.cpp. The wrapper
// turns every fastcdr exception into "not decodable" (false), which Fast DDS handles by dropping the sample.
// The typed layer (idl/dds.hpp) registers every topic type through it.

#include <fastcdr/exceptions/Exception.h>
#include <fastdds/rtps/common/SerializedPayload.h>

namespace hil::dds {

template <class GeneratedPubSubType>
class SafePubSubType : public GeneratedPubSubType {
 public:
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    try {
      return GeneratedPubSubType::deserialize(payload, data);
    } catch (const eprosima::fastcdr::exception::Exception&) {
      return false;
    }
  }
};

}  // namespace hil::dds
