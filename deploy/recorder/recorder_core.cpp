// hil-recorder's logic (deploy/recorder/recorder_core.hpp; docs/recorder.md).
#include "deploy/recorder/recorder_core.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "idl/dds.hpp"
#include "model/building.hpp"
#include "model/model_identity.hpp"

namespace hil::record {
namespace t = hil::dds::topics;

namespace {
constexpr const char* kStateUnits =
    "x = (p, q): momenta p (N s; N m s for rotations), then displacements q (m; rad for rotations) of the free "
    "DOFs, or modal coordinates for a reduced model; names in model_info/state_names";

void common(TopicWriter& tab, uint64_t stamp_ns, uint64_t seq, double wall_s) {
  tab.scalar("t_s", hil::dds::stamp_to_s(stamp_ns));
  tab.scalar("seq", static_cast<double>(seq));
  tab.scalar("wall_s", wall_s);
}
std::vector<double> to_double(const std::vector<bool>& v) { return {v.begin(), v.end()}; }
std::vector<double> to_double(const std::vector<uint8_t>& v) { return {v.begin(), v.end()}; }

template <class... F>
struct Overload : F... {
  using F::operator()...;
};
template <class... F>
Overload(F...) -> Overload<F...>;

std::size_t text_bytes(const std::vector<std::string>& v) {
  std::size_t n = 0;
  for (const auto& s : v) n += s.size() + 32;
  return n;
}
}  // namespace

std::vector<TopicSpec> record_topics() {
  const ColumnSpec t_s{"t_s", ColumnKind::kScalar, "s (simulation time of the sample's stamp)"};
  const ColumnSpec seq{"seq", ColumnKind::kScalar, "1"};
  const ColumnSpec wall_s{"wall_s", ColumnKind::kScalar, "s (recorder's wall clock since its start, at reception)"};
  auto scalar = [](const char* n, const char* u) { return ColumnSpec{n, ColumnKind::kScalar, u}; };
  auto vec = [](const char* n, const char* u) { return ColumnSpec{n, ColumnKind::kVector, u}; };
  auto text = [](const char* n, std::size_t size) { return ColumnSpec{n, ColumnKind::kText, "", size}; };
  auto texts = [](const char* n, const char* u, std::size_t size) { return ColumnSpec{n, ColumnKind::kTextVector, u, size}; };
  return {
      {std::string(t::kModelInfo),
       {text("building_name", 128), text("building_hash", 32), text("matrix_hash", 32), scalar("n_dof", "1"),
        scalar("n_state", "1"), scalar("n_actuators", "1"), scalar("n_sensors", "1"),
        texts("actuator_names", "", 64), vec("force_max_N", "N"), texts("sensor_names", "", 64),
        scalar("control_period_s", "s"), scalar("sensor_period_s", "s"),
        texts("dof_names", "node id and component (ux uy uz m; rx ry rz rad), from --building", 32),
        texts("state_names", "p or q and the DOF, in the order of x, from --building", 34),
        texts("sensor_units", "the unit of each sensor's value in plant_sensors/values, from --building", 8)}},
      {std::string(t::kSensors),
       {t_s, seq, wall_s, vec("values", "per sensor: model_info/sensor_units"), vec("valid", "1 (1 valid, 0 not)")}},
      {std::string(t::kTruth),
       {t_s, seq, wall_s, vec("x", kStateUnits), scalar("hamiltonian_J", "J"), scalar("supplied_J", "J"),
        scalar("dissipated_J", "J"), scalar("external_J", "J"), scalar("lateness_s", "s")}},
      {std::string(t::kEstimate),
       {t_s, seq, wall_s, vec("x", kStateUnits), vec("std_dev", "as x"), scalar("residual", "1"),
        scalar("solve_us", "us"), text("method", 32)}},
      {std::string(t::kCommand),
       {t_s, seq, wall_s, vec("force_N", "N"), scalar("valid_until_s", "s"),
        vec("plan_force_N", "N (planned rows of force_N's length, period-major)"), scalar("plan_step_s", "s")}},
      {std::string(t::kActuatorState),
       {t_s, seq, wall_s, vec("force_N", "N"), vec("stroke_m", "m"),
        vec("status", "1 (status bits, idl/actuator_status.hpp)")}},
      {std::string(t::kMpcDiagnostics),
       {t_s, seq, wall_s, scalar("solve_us", "us"), scalar("iterations", "1"), scalar("cost", "1"),
        scalar("active_set_size", "1"), scalar("status", "1"), scalar("overrun", "1 (1: the solve overran)")}},
      {std::string(t::kHealth),
       {t_s, wall_s, text("source", 64), scalar("severity", "1 (0 info, 1 warning, 2 error, 3 fatal)"),
        scalar("code", "1 (docs/registry.md)"), text("text", 4096), text("actuators", 512)}},
      {std::string(t::kFault),
       {t_s, wall_s, text("target", 128), text("kind", 64), vec("parameters", "as the fault kind defines them"),
        scalar("duration_s", "s")}},
  };
}

BuildingNames building_names(const std::string& path) {
  BuildingNames n;
  const hil::model::Building b = hil::model::parse_building_file(path);
  const hil::model::PhModel m = hil::model::assemble_model(b);
  n.file_hash = hil::model::file_hash(path);
  for (const hil::model::DofLabel& d : m.dofs)
    n.dofs.push_back("node " + std::to_string(b.node_ids.at(static_cast<size_t>(d.node))) + " " +
                     hil::model::component_name(d.component));
  for (const char* pq : {"p ", "q "})
    for (const std::string& d : n.dofs) n.state.push_back(pq + d);
  for (const hil::model::SensorInfo& s : m.sensors) {
    const bool rot = s.component >= 3;
    switch (s.kind) {
      case hil::model::SensorKind::kStroke: n.sensor_units.push_back("m"); break;
      case hil::model::SensorKind::kStrokeRate: n.sensor_units.push_back("m/s"); break;
      case hil::model::SensorKind::kDisplacement: n.sensor_units.push_back(rot ? "rad" : "m"); break;
      case hil::model::SensorKind::kVelocity: n.sensor_units.push_back(rot ? "rad/s" : "m/s"); break;
      case hil::model::SensorKind::kStrain: n.sensor_units.push_back("1"); break;
    }
  }
  return n;
}

std::string_view topic_of(const Message& m) {
  static constexpr std::string_view kTopics[] = {t::kModelInfo, t::kSensors,        t::kTruth,
                                                 t::kEstimate,  t::kCommand,        t::kActuatorState,
                                                 t::kMpcDiagnostics, t::kHealth,    t::kFault};
  static_assert(std::size(kTopics) == std::variant_size_v<Message>);
  return kTopics[m.index()];
}

std::size_t approx_bytes(const Message& m) {
  constexpr std::size_t kOverhead = 256;
  return kOverhead + std::visit(Overload{
      [](const msg::ModelInfo& x) {
        return text_bytes(x.actuator_names()) + text_bytes(x.sensor_names()) + 8 * x.force_max_N().size();
      },
      [](const msg::SensorFrame& x) { return 8 * x.values().size() + x.valid().size() / 8; },
      [](const msg::PlantTruth& x) { return 8 * x.x().size(); },
      [](const msg::StateEstimate& x) { return 8 * (x.x().size() + x.std_dev().size()) + x.method().size(); },
      [](const msg::ActuatorCommand& x) { return 8 * x.force_N().size(); },
      [](const msg::ActuatorState& x) { return 8 * (x.force_N().size() + x.stroke_m().size()) + x.status().size(); },
      [](const msg::MpcDiagnostics&) { return std::size_t{0}; },
      [](const msg::HealthEvent& x) { return x.text().size() + x.source().size() + text_bytes(x.actuators()); },
      [](const msg::FaultCommand& x) { return x.target().size() + x.kind().size() + 8 * x.parameters().size(); },
  }, m);
}

// ---- SampleQueue

SampleQueue::SampleQueue(std::size_t capacity_bytes) : capacity_(capacity_bytes) {}

bool SampleQueue::push(Taken&& sample) {
  const std::size_t cost = approx_bytes(sample.message);
  std::lock_guard lock(mutex_);
  if (bytes_ + cost > capacity_) {
    ++dropped_[std::string(topic_of(sample.message))];
    return false;
  }
  items_.emplace_back(std::move(sample), cost);
  bytes_ += cost;
  high_water_ = std::max(high_water_, bytes_);
  return true;
}

std::size_t SampleQueue::pop_all(std::vector<Taken>& out) {
  std::deque<std::pair<Taken, std::size_t>> items;
  {
    std::lock_guard lock(mutex_);
    items.swap(items_);
    bytes_ = 0;
  }
  out.reserve(out.size() + items.size());
  for (auto& [sample, cost] : items) out.push_back(std::move(sample));
  return items.size();
}

std::int64_t SampleQueue::dropped(std::string_view topic) const {
  std::lock_guard lock(mutex_);
  const auto it = dropped_.find(topic);
  return it == dropped_.end() ? 0 : it->second;
}
std::map<std::string, std::int64_t, std::less<>> SampleQueue::dropped_all() const {
  std::lock_guard lock(mutex_);
  return dropped_;
}
std::size_t SampleQueue::bytes() const {
  std::lock_guard lock(mutex_);
  return bytes_;
}
std::size_t SampleQueue::high_water_bytes() const {
  std::lock_guard lock(mutex_);
  return high_water_;
}

// ---- TakeLoop

TakeLoop::TakeLoop(std::function<void()> take_pass, std::vector<int> wake_fds, int poll_ms)
    : take_pass_(std::move(take_pass)), wake_fds_(std::move(wake_fds)), poll_ms_(std::max(1, poll_ms)) {
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) throw std::runtime_error("hil-recorder: eventfd failed");
}

TakeLoop::~TakeLoop() {
  stop();
  ::close(wake_fd_);
}

void TakeLoop::start() {
  std::lock_guard lock(mutex_);
  if (running_ || stop_) return;
  running_ = true;
  thread_ = std::thread([this] { run(); });
}

void TakeLoop::run() {
  std::vector<pollfd> fds;
  for (int fd : wake_fds_) fds.push_back({fd, POLLIN, 0});
  fds.push_back({wake_fd_, POLLIN, 0});
  for (;;) {
    std::uint64_t generation;
    bool stopping;
    {
      std::lock_guard lock(mutex_);
      generation = requested_;
      stopping = stop_;
    }
    take_pass_();  // every sample that came before `generation` was requested
    {
      std::lock_guard lock(mutex_);
      done_ = generation;
      ++passes_;
    }
    cv_.notify_all();
    if (stopping) return;
    if (::poll(fds.data(), fds.size(), poll_ms_) > 0) {
      for (pollfd& p : fds) {
        if (p.revents & POLLIN) {
          std::uint64_t v;
          [[maybe_unused]] const ssize_t n = ::read(p.fd, &v, sizeof v);
        }
        p.revents = 0;
      }
    }
  }
}

void TakeLoop::sync() {
  std::unique_lock lock(mutex_);
  if (!running_) {
    lock.unlock();
    take_pass_();
    return;
  }
  const std::uint64_t mine = ++requested_;
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(wake_fd_, &one, sizeof one);
  cv_.wait(lock, [&] { return done_ >= mine || !running_; });
}

void TakeLoop::stop() {
  {
    std::lock_guard lock(mutex_);
    if (stop_) return;
    stop_ = true;
    ++requested_;
  }
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(wake_fd_, &one, sizeof one);
  if (thread_.joinable()) thread_.join();
  {
    std::lock_guard lock(mutex_);
    const bool was_running = running_;
    running_ = false;
    if (was_running) return;
  }
  take_pass_();  // never started: the last pass here
}

std::uint64_t TakeLoop::passes() const {
  std::lock_guard lock(mutex_);
  return passes_;
}

// ---- RowWriter

RowWriter::RowWriter(RecordFile& file, BuildingNames names, std::string building_file)
    : file_(file), names_(std::move(names)), building_file_(std::move(building_file)) {}

std::size_t RowWriter::write_all(SampleQueue& queue) {
  batch_.clear();
  const std::size_t n = queue.pop_all(batch_);
  for (const Taken& s : batch_) write(s);
  batch_.clear();
  return n;
}

void RowWriter::write(const Taken& sample) {
  std::visit([&](const auto& m) { row(m, sample.wall_s); }, sample.message);
}

void RowWriter::row(const msg::ModelInfo& mi, double) {
  TopicWriter& tab = file_.topic(t::kModelInfo);
  tab.text("building_name", mi.building_name());
  tab.text("building_hash", mi.building_hash());
  tab.text("matrix_hash", mi.matrix_hash());
  tab.scalar("n_dof", mi.n_dof());
  tab.scalar("n_state", mi.n_state());
  tab.scalar("n_actuators", mi.n_actuators());
  tab.scalar("n_sensors", mi.n_sensors());
  tab.texts("actuator_names", mi.actuator_names());
  tab.vector("force_max_N", mi.force_max_N());
  tab.texts("sensor_names", mi.sensor_names());
  tab.scalar("control_period_s", mi.control_period_s());
  tab.scalar("sensor_period_s", mi.sensor_period_s());
  if (!building_file_.empty() && mi.building_hash() == names_.file_hash) {
    tab.texts("dof_names", names_.dofs);
    if (mi.n_state() == names_.state.size()) tab.texts("state_names", names_.state);  // not for a reduced model
    if (mi.n_sensors() == names_.sensor_units.size()) tab.texts("sensor_units", names_.sensor_units);
  } else if (!building_file_.empty()) {
    spdlog::warn("hil-recorder: model/info is of building hash {}, not of --building {} ({}): no DOF names",
                 mi.building_hash(), building_file_, names_.file_hash);
  }
  tab.end_row();
}

void RowWriter::row(const msg::SensorFrame& sf, double w) {
  TopicWriter& tab = file_.topic(t::kSensors);
  common(tab, sf.stamp_ns(), sf.seq(), w);
  tab.vector("values", sf.values());
  tab.vector("valid", to_double(sf.valid()));
  tab.end_row();
}

void RowWriter::row(const msg::PlantTruth& tr, double w) {
  TopicWriter& tab = file_.topic(t::kTruth);
  common(tab, tr.stamp_ns(), tr.seq(), w);
  tab.vector("x", tr.x());
  tab.scalar("hamiltonian_J", tr.hamiltonian_J());
  tab.scalar("supplied_J", tr.supplied_J());
  tab.scalar("dissipated_J", tr.dissipated_J());
  tab.scalar("external_J", tr.external_J());
  tab.scalar("lateness_s", tr.lateness_s());
  tab.end_row();
  if (initial_energy_J_ < 0) initial_energy_J_ = tr.hamiltonian_J();
  sim_time_s_ = hil::dds::stamp_to_s(tr.stamp_ns());
  energy_J_ = tr.hamiltonian_J();
  last_stamp_ns_ = tr.stamp_ns();
}

void RowWriter::row(const msg::StateEstimate& se, double w) {
  TopicWriter& tab = file_.topic(t::kEstimate);
  common(tab, se.stamp_ns(), se.seq(), w);
  tab.vector("x", se.x());
  tab.vector("std_dev", se.std_dev());
  tab.scalar("residual", se.residual());
  tab.scalar("solve_us", se.solve_us());
  tab.text("method", se.method());
  tab.end_row();
}

void RowWriter::row(const msg::ActuatorCommand& ac, double w) {
  TopicWriter& tab = file_.topic(t::kCommand);
  common(tab, ac.stamp_ns(), ac.seq(), w);
  tab.vector("force_N", ac.force_N());
  tab.scalar("valid_until_s", hil::dds::stamp_to_s(ac.valid_until_ns()));
  tab.vector("plan_force_N", ac.plan_force_N());
  tab.scalar("plan_step_s", hil::dds::stamp_to_s(ac.plan_step_ns()));
  tab.end_row();
}

void RowWriter::row(const msg::ActuatorState& as, double w) {
  TopicWriter& tab = file_.topic(t::kActuatorState);
  common(tab, as.stamp_ns(), as.seq(), w);
  tab.vector("force_N", as.force_N());
  tab.vector("stroke_m", as.stroke_m());
  tab.vector("status", to_double(as.status()));
  tab.end_row();
}

void RowWriter::row(const msg::MpcDiagnostics& md, double w) {
  TopicWriter& tab = file_.topic(t::kMpcDiagnostics);
  common(tab, md.stamp_ns(), md.seq(), w);
  tab.scalar("solve_us", md.solve_us());
  tab.scalar("iterations", md.iterations());
  tab.scalar("cost", md.cost());
  tab.scalar("active_set_size", md.active_set_size());
  tab.scalar("status", md.status());
  tab.scalar("overrun", md.overrun());
  tab.end_row();
}

void RowWriter::row(const msg::HealthEvent& he, double w) {
  TopicWriter& tab = file_.topic(t::kHealth);
  tab.scalar("t_s", hil::dds::stamp_to_s(he.stamp_ns()));
  tab.scalar("wall_s", w);
  tab.text("source", he.source());
  tab.scalar("severity", static_cast<double>(he.severity()));
  tab.scalar("code", he.code());
  tab.text("text", he.text());
  std::string names;
  for (const auto& a : he.actuators()) names += (names.empty() ? "" : " ") + a;
  tab.text("actuators", names);
  tab.end_row();
}

void RowWriter::row(const msg::FaultCommand& fc, double w) {
  TopicWriter& tab = file_.topic(t::kFault);
  tab.scalar("t_s", hil::dds::stamp_to_s(fc.stamp_ns()));
  tab.scalar("wall_s", w);
  tab.text("target", fc.target());
  tab.text("kind", fc.kind());
  tab.vector("parameters", fc.parameters());
  tab.scalar("duration_s", fc.duration_s());
  tab.end_row();
}

// ---- Command

bool needs_sync(std::string_view line) {
  std::istringstream s{std::string(line)};
  std::string cmd;
  s >> cmd;
  return cmd == "status" || cmd == "fault" || cmd == "fault_at" || cmd == "health";
}

Command parse_command(const std::string& text, std::uint64_t now_stamp_ns) {
  Command c;
  std::istringstream line(text);
  std::string cmd;
  line >> cmd;
  c.name = cmd;
  if (cmd.empty()) return c;
  if (cmd == "status") {
    c.kind = Command::Kind::kStatus;
  } else if (cmd == "stop") {
    c.kind = Command::Kind::kStop;
  } else if (cmd == "fault" || cmd == "fault_at") {
    std::string target, kind;
    double duration = 0;
    uint64_t stamp_ns = now_stamp_ns;  // "fault": now; "fault_at": its own start
    bool ok = true;
    if (cmd == "fault_at") {
      double at_s = -1;
      ok = static_cast<bool>(line >> at_s) && std::isfinite(at_s) && at_s >= 0 && at_s <= 1e9;
      if (ok) stamp_ns = hil::dds::s_to_stamp(at_s);
    }
    line >> target >> kind >> duration;
    if (!ok || !line) {
      c.kind = Command::Kind::kError;
      c.error = cmd + ": expected " + (cmd == "fault_at" ? "T_S (>= 0) " : "") + "TARGET KIND DURATION_S [P...]";
      return c;
    }
    std::vector<double> params;
    double v;
    while (line >> v) params.push_back(v);
    c.kind = Command::Kind::kFault;
    c.fault.stamp_ns(stamp_ns);
    c.fault.target(target);
    c.fault.kind(kind);
    c.fault.duration_s(duration);
    c.fault.parameters(params);
  } else if (cmd == "health") {
    std::string source;
    int severity = 0;
    uint32_t code = 0;
    line >> source >> severity >> code;
    std::string rest;
    std::getline(line, rest);
    c.kind = Command::Kind::kHealth;
    c.health.stamp_ns(now_stamp_ns);
    c.health.source(source);
    c.health.severity(static_cast<hil::msg::Severity>(std::clamp(severity, 0, 3)));
    c.health.code(code);
    c.health.text(rest.size() > 1 ? rest.substr(1) : rest);
  } else {
    c.kind = Command::Kind::kError;
    c.error = "unknown command '" + cmd + "'";
  }
  return c;
}

std::optional<std::string> LineBuffer::next() {
  const size_t nl = pending_.find('\n');
  if (nl == std::string::npos) return std::nullopt;
  std::string line = pending_.substr(0, nl);
  pending_.erase(0, nl + 1);
  return line;
}

}  // namespace hil::record
