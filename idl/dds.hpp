#pragma once
// The typed publish/subscribe layer every process uses instead of Fast DDS boilerplate.
//
//   hil::dds::Participant participant("plant_sim");          // domain and QoS profiles: see ParticipantOptions
//   hil::dds::Writer<hil::msg::SensorFrame> out(participant, hil::dds::topics::kSensors);
//   hil::dds::Reader<hil::msg::ActuatorCommand> in(participant, hil::dds::topics::kCommand);
//   out.write(frame);
//   hil::msg::ActuatorCommand cmd;
//   if (in.take(cmd, std::chrono::milliseconds(10))) { ... }
//
// QoS comes from the XML profiles file (deploy/dds/profiles.xml): a writer of topic "mpc/command" uses the
// data_writer profile "mpc/command", a reader the data_reader profile "mpc/command". A topic without a
// profile is an error at construction (std::runtime_error naming topic and file), never a silent default.
//
// Participant, Writer and Reader own their DDS entities and delete them in the destructor; none is copyable.
// take() may be called from one thread per Reader; write() from any thread (Fast DDS serialises writers).

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <fastdds/dds/core/status/PublicationMatchedStatus.hpp>
#include <fastdds/dds/core/status/SubscriptionMatchedStatus.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include "idl/registry.hpp"
#include "idl/health.hpp"
#include "idl/hil_typesPubSubTypes.h"
#include "idl/safe_type.hpp"

namespace hil::dds {

// Topic names of the design (docs/architecture.md, "Topics and the typed publish/subscribe layer").
namespace topics {
inline constexpr std::string_view kModelInfo = "model/info";
inline constexpr std::string_view kSensors = "plant/sensors";
inline constexpr std::string_view kTruth = "plant/truth";
inline constexpr std::string_view kEstimate = "estimator/state";
inline constexpr std::string_view kCommand = "mpc/command";
inline constexpr std::string_view kActuatorState = "actuators/state";
inline constexpr std::string_view kMpcDiagnostics = "mpc/diagnostics";
inline constexpr std::string_view kHealth = "system/health";
// The cylinder-health events of actuator_gw (HealthEvent with `actuators` set), also on system/health: the
// one channel the mpc takes cylinders out of the problem on. Under DDS Security only actuator_gw may publish
// it, so no other identity can switch cylinders off (system/health is open to every process).
inline constexpr std::string_view kActuatorHealth = "actuators/health";
inline constexpr std::string_view kFault = "system/fault";
}  // namespace topics

// Maps a generated type to its TypeSupport: the generated one behind SafePubSubType (idl/safe_type.hpp).
template <class T>
struct TypeTraits;
#define HIL_DDS_TYPE(T)                                  \
  template <>                                            \
  struct TypeTraits<hil::msg::T> {                       \
    using PubSubType = SafePubSubType<hil::msg::T##PubSubType>; \
    static constexpr std::string_view kName = "hil::msg::" #T; \
  }
HIL_DDS_TYPE(ModelInfo);
HIL_DDS_TYPE(SensorFrame);
HIL_DDS_TYPE(PlantTruth);
HIL_DDS_TYPE(StateEstimate);
HIL_DDS_TYPE(ActuatorCommand);
HIL_DDS_TYPE(ActuatorState);
HIL_DDS_TYPE(MpcDiagnostics);
HIL_DDS_TYPE(HealthEvent);
HIL_DDS_TYPE(FaultCommand);
#undef HIL_DDS_TYPE

struct ParticipantOptions {
  // DDS domain; -1 means: the environment variable HIL_DOMAIN_ID, else 0.
  int domain_id = -1;
  // QoS profiles file; empty means: HIL_DDS_PROFILES, else deploy/dds/profiles.xml found from the
  // executable's directory (build/bin/../../deploy/dds) or the working directory.
  std::string profiles_file;
  // Participant profile in the profiles file; the default one may be replaced through the environment
  // variable HIL_DDS_PARTICIPANT_PROFILE (hil-launch sets hil_participant_udp: UDP only, no shared memory).
  std::string participant_profile = "hil_participant";
  // DDS Security material (a directory made by deploy/security/make-pki); empty means: the environment
  // variable HIL_DDS_SECURITY_DIR, and when that is unset or empty security is off. With security on the
  // participant authenticates as <dir>/<name>.cert.pem (+ .key.pem, CA ca.cert.pem) and is governed by
  // <dir>/governance.p7s and <dir>/<name>.permissions.p7s; a missing file is a std::runtime_error naming it.
  // A writer or reader the permissions do not allow cannot be created (std::runtime_error at construction).
  std::string security_dir;
};

// The security directory the options select ("" when security is off); see ParticipantOptions.
std::string resolve_security_dir(const std::string& requested);

// Resolves the profiles file as ParticipantOptions documents; throws if none is found.
std::string resolve_profiles_file(const std::string& requested);
int resolve_domain_id(int requested);

class Participant final {
 public:
  explicit Participant(const std::string& name, ParticipantOptions options = {});
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  const std::string& name() const { return name_; }
  int domain_id() const { return domain_id_; }
  const std::string& profiles_file() const { return profiles_file_; }
  // DDS Security: the material directory, empty when security is off.
  const std::string& security_dir() const { return security_dir_; }
  bool secure() const { return !security_dir_.empty(); }
  // Remote participants that failed authentication against this one (security on only; each failure is also
  // logged as a warning): a participant without security, or one whose certificate is not from our CA.
  int rejected_participants() const;

  // Registers T (once) and returns the topic, creating it on first use.
  template <class T>
  eprosima::fastdds::dds::Topic* topic(std::string_view topic_name) {
    register_type(eprosima::fastdds::dds::TypeSupport(new typename TypeTraits<T>::PubSubType()),
                  std::string(TypeTraits<T>::kName));
    return find_or_create_topic(std::string(topic_name), std::string(TypeTraits<T>::kName));
  }
  eprosima::fastdds::dds::DataWriter* create_writer(eprosima::fastdds::dds::Topic* topic);
  eprosima::fastdds::dds::DataReader* create_reader(eprosima::fastdds::dds::Topic* topic);
  void delete_writer(eprosima::fastdds::dds::DataWriter* writer);
  void delete_reader(eprosima::fastdds::dds::DataReader* reader);

 private:
  void register_type(eprosima::fastdds::dds::TypeSupport type, const std::string& type_name);
  eprosima::fastdds::dds::Topic* find_or_create_topic(const std::string& topic_name, const std::string& type_name);

  std::string name_;
  int domain_id_ = 0;
  std::string profiles_file_;
  std::string security_dir_;
  std::unique_ptr<eprosima::fastdds::dds::DomainParticipantListener> security_listener_;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
};

template <class T>
class Writer final {
 public:
  Writer(Participant& participant, std::string_view topic_name)
      : participant_(participant), topic_name_(topic_name) {
    writer_ = participant_.create_writer(participant_.topic<T>(topic_name));
  }
  ~Writer() { participant_.delete_writer(writer_); }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Publishes one sample; false when Fast DDS refuses it (for example a full history of a reliable writer).
  bool write(const T& sample) { return writer_->write(const_cast<T*>(&sample)); }
  // Number of readers currently matched.
  int matched() const {
    eprosima::fastdds::dds::PublicationMatchedStatus status;
    writer_->get_publication_matched_status(status);
    return status.current_count;
  }
  // Waits until at least `count` readers are matched; false on timeout.
  bool wait_for_readers(int count, std::chrono::milliseconds timeout) const;
  // Blocks until every reliable sample has been acknowledged by all matched readers (or timeout).
  bool wait_for_acknowledgments(std::chrono::milliseconds timeout) const {
    return writer_->wait_for_acknowledgments(to_duration(timeout)) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK;
  }
  const std::string& topic_name() const { return topic_name_; }

  static eprosima::fastrtps::Duration_t to_duration(std::chrono::nanoseconds d) {
    return eprosima::fastrtps::Duration_t(static_cast<int32_t>(d.count() / 1000000000),
                                          static_cast<uint32_t>(d.count() % 1000000000));
  }

 private:
  Participant& participant_;
  std::string topic_name_;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
};

// A file descriptor (an eventfd) that becomes readable when a reader has new data, so that a loop waiting on
// other descriptors (CAN sockets in ppoll) wakes for a sample at once instead of polling the reader. Set by
// Fast DDS's on_data_available (a Fast DDS thread); read it (8 bytes) to clear. Readiness is a hint: take()
// all samples after every wake-up, and expect a spurious one now and then.
class DataAvailableSignal final : public eprosima::fastdds::dds::DataReaderListener {
 public:
  DataAvailableSignal();  // throws std::runtime_error when eventfd() fails
  ~DataAvailableSignal() override;
  DataAvailableSignal(const DataAvailableSignal&) = delete;
  DataAvailableSignal& operator=(const DataAvailableSignal&) = delete;
  int fd() const { return fd_; }
  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override;

 private:
  int fd_ = -1;
};

// Samples a reader will never deliver, Fast DDS's totals since the reader was made: lost (a writer sent a GAP
// for them: its history had dropped them before they reached this reader) and rejected (the reader's history
// or resource limits refused them).
struct ReaderLoss {
  int32_t lost = 0, rejected = 0;
};

template <class T>
class Reader final {
 public:
  Reader(Participant& participant, std::string_view topic_name)
      : participant_(participant), topic_name_(topic_name) {
    reader_ = participant_.create_reader(participant_.topic<T>(topic_name));
  }
  ~Reader() { participant_.delete_reader(reader_); }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  // Takes the next valid sample without waiting; false if there is none.
  bool take(T& sample) {
    eprosima::fastdds::dds::SampleInfo info;
    while (reader_->take_next_sample(&sample, &info) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) {
        last_source_ns_ = info.source_timestamp.to_ns();
        last_reception_ns_ = info.reception_timestamp.to_ns();
        note_clock_delta(last_reception_ns_ - last_source_ns_);
        return true;
      }
    }
    return false;
  }
  // The smallest reception_timestamp - source_timestamp of the samples taken so far (ns; nullopt before the
  // first): the writer's CLOCK_REALTIME to this reader's plus the shortest transit. With the same figure of a
  // topic going the other way between the two hosts it gives their clock offset, (d_there - d_back) / 2 to
  // within half the shortest round trip (docs/rig-guest.md, "The two hosts' clocks").
  std::optional<int64_t> min_clock_delta_ns() const { return min_clock_delta_ns_; }
  // The last sample taken: when its writer wrote it (source_timestamp, the writer's CLOCK_REALTIME) and when
  // this participant's receive thread got it (reception_timestamp, this host's CLOCK_REALTIME); ns, 0 before
  // the first. Their difference is the sample's transit plus the two hosts' clock offset.
  int64_t last_source_ns() const { return last_source_ns_; }
  int64_t last_reception_ns() const { return last_reception_ns_; }
  // Waits up to `timeout` for a sample, then takes it; false on timeout.
  bool take(T& sample, std::chrono::nanoseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      if (take(sample)) return true;
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) return false;
      reader_->wait_for_unread_message(Writer<T>::to_duration(deadline - now));
    }
  }
  int matched() const {
    eprosima::fastdds::dds::SubscriptionMatchedStatus status;
    reader_->get_subscription_matched_status(status);
    return status.current_count;
  }
  bool wait_for_writers(int count, std::chrono::milliseconds timeout) const;
  const std::string& topic_name() const { return topic_name_; }

  // Samples this reader will never deliver (ReaderLoss).
  ReaderLoss loss() const {
    eprosima::fastdds::dds::SampleLostStatus l;
    eprosima::fastdds::dds::SampleRejectedStatus r;
    reader_->get_sample_lost_status(l);
    reader_->get_sample_rejected_status(r);
    return {l.total_count, static_cast<int32_t>(r.total_count)};
  }

  // The descriptor that becomes readable when this reader has new data (DataAvailableSignal); made on the
  // first call. Samples that arrived before are not signalled: take() once after asking for it.
  int data_available_fd() {
    if (!signal_) {
      signal_ = std::make_unique<DataAvailableSignal>();
      reader_->set_listener(signal_.get(), eprosima::fastdds::dds::StatusMask::data_available());
    }
    return signal_->fd();
  }

 private:
  Participant& participant_;
  std::string topic_name_;
  void note_clock_delta(int64_t d) {
    if (!min_clock_delta_ns_ || d < *min_clock_delta_ns_) min_clock_delta_ns_ = d;
  }

  std::unique_ptr<DataAvailableSignal> signal_;  // outlives reader_: the destructor deletes reader_ first
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  std::optional<int64_t> min_clock_delta_ns_;
  int64_t last_source_ns_ = 0, last_reception_ns_ = 0;
};

namespace detail {
bool wait_until(const std::function<bool()>& predicate, std::chrono::milliseconds timeout);
}

template <class T>
bool Writer<T>::wait_for_readers(int count, std::chrono::milliseconds timeout) const {
  return detail::wait_until([&] { return matched() >= count; }, timeout);
}
template <class T>
bool Reader<T>::wait_for_writers(int count, std::chrono::milliseconds timeout) const {
  return detail::wait_until([&] { return matched() >= count; }, timeout);
}

// A process's voice on system/health: publishes a HealthEvent with the process's name as source and logs
// the text (warning and above as warnings/errors, info as info), so the two never disagree.
//   hil::dds::HealthReporter health(participant, "estimator");
//   health.report(stamp_ns, hil::msg::SEVERITY_ERROR, 6001, "frame 12 rejected: values: length 3, expected 72");
class HealthReporter final {
 public:
  HealthReporter(Participant& participant, std::string source);
  // `actuators`: the building-file names of the actuators the event is about (HealthEvent::actuators).
  void report(uint64_t stamp_ns, hil::msg::Severity severity, uint32_t code, const std::string& text,
              const std::vector<std::string>& actuators = {});
  // Waits until the matched readers have every event (call before exiting); false on timeout.
  bool flush(std::chrono::milliseconds timeout) const { return writer_.wait_for_acknowledgments(timeout); }
  const std::string& source() const { return source_; }

 private:
  std::string source_;
  Writer<hil::msg::HealthEvent> writer_;
};

// Start-up of a process whose output others consume and hil-recorder records: await_readers waits up to
// `timeout_s` until `writer` has `count` matched readers, so that no consumer and not the record misses the
// first samples (discovery between two participants can lag by seconds on a loaded machine). `count` 0 does
// not wait. On timeout it reports `health_code` as a WARNING naming the topic and the counts, and returns
// false: the process goes on, and a reader that matches later still gets the writer's transient-local
// history. The mains fill it from the command line with idl/reader_wait_cli.hpp.
//   hil::dds::ReaderWait wait{.health_code = kHealthMpcReadersMissing};
//   hil::dds::add_reader_wait_options(app, wait, "--wait-command-readers", ...);
//   hil::dds::await_readers(w_cmd, wait, health);
struct ReaderWait {
  int count = 0;
  double timeout_s = 30.0;
  uint32_t health_code = 0;
};
bool await_readers_impl(const std::string& topic, const std::function<int()>& matched, const ReaderWait& wait,
                        HealthReporter& health);
template <class T>
bool await_readers(const Writer<T>& writer, const ReaderWait& wait, HealthReporter& health) {
  return await_readers_impl(writer.topic_name(), [&] { return writer.matched(); }, wait, health);
}

// Health codes of the DDS layer itself (docs/security.md), reported by any process: the registry's
// (idl/registry.hpp): kHealthWriterDenied (9001), kHealthParticipantRejected (9002).
using namespace hil::codes::dds;

// Turns Participant::rejected_participants() into health events: poll() returns the text of one event when
// remote participants were rejected since the last call (security on only), else nothing. Call it from the
// loop that publishes the process's health:
//   if (auto text = rejections.poll(participant)) health.report(stamp_ns, SEVERITY_ERROR, kHealthParticipantRejected, *text);
class RejectionWatch final {
 public:
  std::optional<std::string> poll(const Participant& participant);

 private:
  int seen_ = 0;
};

// Simulation time in nanoseconds <-> seconds.
inline double stamp_to_s(uint64_t stamp_ns) { return static_cast<double>(stamp_ns) * 1e-9; }
inline uint64_t s_to_stamp(double t_s) { return static_cast<uint64_t>(t_s * 1e9 + 0.5); }

}  // namespace hil::dds
