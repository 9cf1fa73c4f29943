#include "idl/dds.hpp"
#include "idl/reader_profiles.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <spdlog/spdlog.h>

namespace hil::dds {
namespace fdds = eprosima::fastdds::dds;
using eprosima::fastrtps::types::ReturnCode_t;

namespace {

std::filesystem::path executable_dir() {
  std::error_code ec;
  auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::path(".") : exe.parent_path();
}

// Fast DDS keeps loaded profiles process-wide; load each file once.
void load_profiles_once(const std::string& file) {
  static std::mutex mutex;
  static std::map<std::string, bool> loaded;
  std::lock_guard<std::mutex> lock(mutex);
  if (loaded.count(file)) return;
  if (fdds::DomainParticipantFactory::get_instance()->load_XML_profiles_file(file) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("DDS QoS profiles: cannot load '" + file + "' (not valid Fast DDS XML)");
  }
  loaded[file] = true;
}

std::string& reader_profile_prefix() {
  static std::string prefix;
  return prefix;
}

// XML profile name of a topic's writer/reader: the topic name itself.
std::string profile_for(const std::string& topic_name) {
  return topic_name.rfind("test/", 0) == 0 ? std::string("test/echo") : topic_name;
}

// DDS Security (OMG DDS Security 1.1 builtin plugins of Fast DDS): counts and logs remote participants that
// fail authentication against this one.
class SecurityListener final : public fdds::DomainParticipantListener {
 public:
  explicit SecurityListener(std::string name) : name_(std::move(name)) {}
  void onParticipantAuthentication(fdds::DomainParticipant*,
                                   eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) override {
    if (info.status == eprosima::fastrtps::rtps::ParticipantAuthenticationInfo::UNAUTHORIZED_PARTICIPANT) {
      ++rejected_;
      spdlog::warn("dds security: '{}' rejected remote participant {} (authentication failed)", name_,
                   guid_text(info.guid));
    } else {
      spdlog::debug("dds security: '{}' authenticated remote participant {}", name_, guid_text(info.guid));
    }
  }
  int rejected() const { return rejected_.load(); }

 private:
  static std::string guid_text(const eprosima::fastrtps::rtps::GUID_t& guid) {
    std::ostringstream out;
    out << guid;
    return out.str();
  }
  std::string name_;
  std::atomic<int> rejected_{0};
};

// Adds the builtin authentication, access control and crypto plugins with the material of participant
// `name` in `dir` (deploy/security/make-pki) to the participant's properties.
void add_security_properties(const std::string& dir, const std::string& name, fdds::DomainParticipantQos& qos) {
  namespace fs = std::filesystem;
  auto file = [&](const std::string& leaf) {
    const fs::path path = fs::path(dir) / leaf;
    if (!fs::is_regular_file(path))
      throw std::runtime_error("DDS Security: participant '" + name + "' has no '" + path.string() +
                               "' (HIL_DDS_SECURITY_DIR=" + dir + "); make it with deploy/security/make-pki " +
                               dir + " " + name + ", or unset HIL_DDS_SECURITY_DIR to run without security");
    return "file://" + fs::absolute(path).string();  // Fast DDS: file://<path>
  };
  auto& props = qos.properties().properties();
  auto set = [&](const std::string& key, const std::string& value) { props.emplace_back(key, value); };
  set("dds.sec.auth.plugin", "builtin.PKI-DH");
  set("dds.sec.auth.builtin.PKI-DH.identity_ca", file("ca.cert.pem"));
  set("dds.sec.auth.builtin.PKI-DH.identity_certificate", file(name + ".cert.pem"));
  set("dds.sec.auth.builtin.PKI-DH.private_key", file(name + ".key.pem"));
  set("dds.sec.access.plugin", "builtin.Access-Permissions");
  set("dds.sec.access.builtin.Access-Permissions.permissions_ca", file("ca.cert.pem"));
  set("dds.sec.access.builtin.Access-Permissions.governance", file("governance.p7s"));
  set("dds.sec.access.builtin.Access-Permissions.permissions", file(name + ".permissions.p7s"));
  set("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

}  // namespace

std::string resolve_security_dir(const std::string& requested) {
  namespace fs = std::filesystem;
  std::string dir = requested;
  if (dir.empty()) {
    if (const char* env = std::getenv("HIL_DDS_SECURITY_DIR"); env && *env) dir = env;
  }
  if (dir.empty()) return dir;
  if (!fs::is_directory(dir))
    throw std::runtime_error("DDS Security: HIL_DDS_SECURITY_DIR='" + dir +
                             "' is not a directory; make it with deploy/security/make-pki " + dir);
  return fs::absolute(dir).string();
}

std::string resolve_profiles_file(const std::string& requested) {
  namespace fs = std::filesystem;
  if (!requested.empty()) {
    if (!fs::exists(requested)) throw std::runtime_error("DDS QoS profiles: file '" + requested + "' does not exist");
    return fs::absolute(requested).string();
  }
  if (const char* env = std::getenv("HIL_DDS_PROFILES"); env && *env) {
    if (!fs::exists(env))
      throw std::runtime_error(std::string("DDS QoS profiles: HIL_DDS_PROFILES='") + env + "' does not exist");
    return fs::absolute(env).string();
  }
  for (const fs::path& candidate : {executable_dir() / "../../deploy/dds/profiles.xml",
                                    fs::path("deploy/dds/profiles.xml")}) {
    if (fs::exists(candidate)) return fs::canonical(candidate).string();
  }
  throw std::runtime_error(
      "DDS QoS profiles: deploy/dds/profiles.xml not found; set HIL_DDS_PROFILES or pass --dds-profiles");
}

int resolve_domain_id(int requested) {
  if (requested >= 0) return requested;
  if (const char* env = std::getenv("HIL_DOMAIN_ID"); env && *env) {
    char* end = nullptr;
    long id = std::strtol(env, &end, 10);
    if (*end != '\0' || id < 0 || id > 232)
      throw std::runtime_error(std::string("HIL_DOMAIN_ID='") + env + "' is not a DDS domain id (0..232)");
    return static_cast<int>(id);
  }
  return 0;
}

Participant::Participant(const std::string& name, ParticipantOptions options) : name_(name) {
  profiles_file_ = resolve_profiles_file(options.profiles_file);
  domain_id_ = resolve_domain_id(options.domain_id);
  load_profiles_once(profiles_file_);
  if (const char* env = std::getenv("HIL_DDS_PARTICIPANT_PROFILE"); env && *env && options.participant_profile == "hil_participant")
    options.participant_profile = env;
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  fdds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile(options.participant_profile, qos) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("DDS QoS profiles: no participant profile '" + options.participant_profile + "' in " +
                             profiles_file_);
  }
  qos.name(name);
  security_dir_ = resolve_security_dir(options.security_dir);
  if (!security_dir_.empty()) {
    add_security_properties(security_dir_, name, qos);
    security_listener_ = std::make_unique<SecurityListener>(name);
  }
  participant_ = factory->create_participant(static_cast<fdds::DomainId_t>(domain_id_), qos,
                                             security_listener_.get(), fdds::StatusMask::none());
  if (!participant_) {
    if (!security_dir_.empty())
      throw std::runtime_error("DDS Security: cannot create participant '" + name + "' with the material in " +
                               security_dir_ + " (certificate not signed by ca.cert.pem, subject not in " + name +
                               ".permissions.p7s, a bad signature or no permission for domain " +
                               std::to_string(domain_id_) + "; the Fast DDS log above says which)");
    throw std::runtime_error("DDS: cannot create participant '" + name + "'");
  }
  publisher_ = participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  if (!publisher_ || !subscriber_) throw std::runtime_error("DDS: cannot create publisher/subscriber for " + name);
  spdlog::debug("dds: participant '{}' on domain {} (profiles {}, security {})", name, domain_id_, profiles_file_,
                security_dir_.empty() ? std::string("off") : security_dir_);
}

int Participant::rejected_participants() const {
  return security_listener_ ? static_cast<const SecurityListener*>(security_listener_.get())->rejected() : 0;
}

Participant::~Participant() {
  if (!participant_) return;
  participant_->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

void Participant::register_type(fdds::TypeSupport type, const std::string& type_name) {
  if (participant_->find_type(type_name).empty()) {
    if (type.register_type(participant_, type_name) != ReturnCode_t::RETCODE_OK)
      throw std::runtime_error("DDS: cannot register type " + type_name);
  }
}

fdds::Topic* Participant::find_or_create_topic(const std::string& topic_name, const std::string& type_name) {
  if (auto* desc = participant_->lookup_topicdescription(topic_name)) {
    if (desc->get_type_name() != type_name)
      throw std::runtime_error("DDS: topic '" + topic_name + "' already has type " + desc->get_type_name());
    return static_cast<fdds::Topic*>(desc);
  }
  auto* topic = participant_->create_topic(topic_name, type_name, fdds::TOPIC_QOS_DEFAULT);
  if (!topic) throw std::runtime_error("DDS: cannot create topic '" + topic_name + "'");
  return topic;
}

fdds::DataWriter* Participant::create_writer(fdds::Topic* topic) {
  fdds::DataWriterQos qos;
  const auto profile = profile_for(topic->get_name());
  if (publisher_->get_datawriter_qos_from_profile(profile, qos) != ReturnCode_t::RETCODE_OK)
    throw std::runtime_error("DDS QoS profiles: no data_writer profile '" + profile + "' in " + profiles_file_);
  auto* writer = publisher_->create_datawriter(topic, qos);
  if (!writer) {
    if (secure())
      throw std::runtime_error("DDS Security: participant '" + name_ + "' may not publish '" + topic->get_name() +
                               "' (" + security_dir_ + "/" + name_ + ".permissions.p7s does not allow it)");
    throw std::runtime_error("DDS: cannot create writer for '" + topic->get_name() + "'");
  }
  return writer;
}

void set_reader_profile_prefix(const std::string& prefix) { reader_profile_prefix() = prefix; }

fdds::DataReader* Participant::create_reader(fdds::Topic* topic) {
  fdds::DataReaderQos qos;
  const auto profile = profile_for(topic->get_name());
  if (subscriber_->get_datareader_qos_from_profile(profile, qos) != ReturnCode_t::RETCODE_OK)
    throw std::runtime_error("DDS QoS profiles: no data_reader profile '" + profile + "' in " + profiles_file_);
  // A process's own profile of the topic (idl/reader_profiles.hpp) changes its history and memory only: the
  // reliability and durability stay the topic's, so the reader matches the topic's writers whatever the run
  // made of them (hil-launch's dds_best_effort, a user's profiles file).
  fdds::DataReaderQos own;
  if (!reader_profile_prefix().empty() &&
      subscriber_->get_datareader_qos_from_profile(reader_profile_prefix() + profile, own) ==
          ReturnCode_t::RETCODE_OK) {
    own.reliability() = qos.reliability();
    own.durability() = qos.durability();
    qos = own;
  }
  auto* reader = subscriber_->create_datareader(topic, qos);
  if (!reader) {
    if (secure())
      throw std::runtime_error("DDS Security: participant '" + name_ + "' may not subscribe '" + topic->get_name() +
                               "' (" + security_dir_ + "/" + name_ + ".permissions.p7s does not allow it)");
    throw std::runtime_error("DDS: cannot create reader for '" + topic->get_name() + "'");
  }
  return reader;
}

void Participant::delete_writer(fdds::DataWriter* writer) {
  if (writer) publisher_->delete_datawriter(writer);
}
void Participant::delete_reader(fdds::DataReader* reader) {
  if (reader) subscriber_->delete_datareader(reader);
}

namespace detail {
bool wait_until(const std::function<bool()>& predicate, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!predicate()) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}
}  // namespace detail

std::optional<std::string> RejectionWatch::poll(const Participant& participant) {
  const int now = participant.rejected_participants();
  if (now <= seen_) return std::nullopt;
  const int fresh = now - seen_;
  seen_ = now;
  return "DDS Security: " + std::to_string(fresh) + " remote participant(s) rejected (authentication failed; " +
         std::to_string(now) + " in all): nothing they publish reaches '" + participant.name() + "'";
}

HealthReporter::HealthReporter(Participant& participant, std::string source)
    : source_(std::move(source)), writer_(participant, topics::kHealth) {}

void HealthReporter::report(uint64_t stamp_ns, hil::msg::Severity severity, uint32_t code, const std::string& text,
                            const std::vector<std::string>& actuators) {
  const hil::msg::HealthEvent e = health_event(stamp_ns, source_, severity, code, text, actuators);
  writer_.write(e);
  log_health(e);
}

bool await_readers_impl(const std::string& topic, const std::function<int()>& matched, const ReaderWait& wait,
                        HealthReporter& health) {
  const int count = wait.count;
  if (count <= 0) return true;
  const auto t0 = std::chrono::steady_clock::now();
  spdlog::info("{}: waiting up to {:.1f} s for {} {} reader(s)", health.source(), wait.timeout_s, count, topic);
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(wait.timeout_s * 1e3));
  if (detail::wait_until([&] { return matched() >= count; }, timeout)) {
    spdlog::info("{}: {} reader(s) of {} matched after {:.3f} s", health.source(), matched(), topic,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    return true;
  }
  std::ostringstream s;
  s << "start-up: " << matched() << " of " << count << " expected " << topic << " readers matched within "
    << wait.timeout_s << " s; publishing anyway (a reader that matches later gets the writer's history only)";
  health.report(0, hil::msg::SEVERITY_WARNING, wait.health_code, s.str());
  return false;
}

DataAvailableSignal::DataAvailableSignal() : fd_(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)) {
  if (fd_ < 0) throw std::runtime_error(std::string("DataAvailableSignal: eventfd failed: ") + std::strerror(errno));
}

DataAvailableSignal::~DataAvailableSignal() {
  if (fd_ >= 0) ::close(fd_);
}

void DataAvailableSignal::on_data_available(eprosima::fastdds::dds::DataReader*) {
  const uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(fd_, &one, sizeof one);  // EAGAIN only at a counter near 2^64
}

}  // namespace hil::dds
