#pragma once
// ActuatorStateMerger: one actuators/state per tick from the partial states of several gateways (docs/actuator_gw.md,
// "Several gateways"). Library hil_sample_checks; pure (no DDS, no clock: the caller passes a monotonic time).
//
// A gateway of one interface group (actuator_gw --interface ...) publishes ActuatorState at the building's full
// width and marks every cylinder it does not own "not carried" (status exactly kStatusNotCarried, force and
// stroke 0; idl/actuator_status.hpp). A single gateway of the whole building carries every cylinder, so its
// samples are complete at once: the merger changes nothing for it.
//
// Rules (each one tested in tests/idl/actuator_state_merge_test.cpp):
//   input     add() takes samples that passed check_actuator_state (the caller reports the others); a sample
//             of a stamp already handed out (or older) is late and dropped (counted), but a lost cylinder it
//             carries is back (below).
//   merge     per stamp, each carried entry fills its cylinder's slot; the same cylinder carried again with
//             the same force, stroke and status is a duplicate (ignored); with other values it is a conflict
//             (two gateways claim it: a configuration error): the first value stays, an event kConflict names
//             the cylinder; nothing is ever summed or averaged.
//   complete  a stamp is ready when every expected cylinder is filled; expected are all cylinders but the
//             lost ones. ready() hands out the ready stamps in stamp order, each once.
//   lost      a stamp still incomplete partial_timeout_ns after its first sample arrived is handed out as it
//             is (missing cylinders: force 0, stroke 0, status kStatusNotCarried) and its missing cylinders
//             are lost (event kLost): later stamps no longer wait for them. A lost cylinder carried again by
//             any sample is expected again (event kBack).
//   order     a stamp that becomes ready hands out (as partial, with their missing cylinders lost) the older
//             stamps still pending: the output's stamps only increase.
//   memory    at most kMaxPending stamps pending; beyond that the oldest is handed out as above.
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "idl/hil_types.h"

namespace hil::dds {

class ActuatorStateMerger {
 public:
  static constexpr std::size_t kMaxPending = 64;

  struct Event {
    enum class Kind { kConflict, kLost, kBack };
    Kind kind = Kind::kConflict;
    uint64_t stamp_ns = 0;
    std::vector<std::size_t> actuators;  // indices into the building's actuators
  };

  // n_actuators: the building's cylinders; partial_timeout_ns: how long a stamp waits for its missing
  // cylinders (a stopped gateway) after its first sample arrived.
  ActuatorStateMerger(std::size_t n_actuators, int64_t partial_timeout_ns);

  // A checked sample (check_actuator_state passed), arriving at monotonic time now_ns.
  void add(const msg::ActuatorState& sample, int64_t now_ns);
  // The merged states ready at now_ns (complete, or partial past their timeout), oldest first; each is
  // full width, its seq the highest seq of its parts.
  std::vector<msg::ActuatorState> ready(int64_t now_ns);
  // When the oldest pending stamp times out (monotonic ns), if any is pending: how long a caller may wait.
  std::optional<int64_t> next_deadline_ns() const;
  // What happened since the last call (conflicts, cylinders lost and back), in order.
  std::vector<Event> take_events();

  bool lost(std::size_t i) const { return lost_.at(i); }
  std::size_t n_lost() const;
  uint64_t late_samples() const { return late_; }
  uint64_t conflicts() const { return conflicts_; }

 private:
  struct Pending {
    msg::ActuatorState state;
    std::vector<bool> filled;
    int64_t first_ns = 0;
  };
  bool complete(const Pending& p) const;
  void hand_out(std::map<uint64_t, Pending>::iterator it);

  std::size_t n_;
  int64_t partial_timeout_ns_;
  std::map<uint64_t, Pending> pending_;
  std::optional<uint64_t> last_out_;
  std::vector<bool> lost_;
  std::vector<Event> events_;
  std::vector<msg::ActuatorState> out_;
  uint64_t late_ = 0, conflicts_ = 0;
};

// NewestActuatorState: the same merge for real time (plant_sim --mode realtime; docs/actuator_gw.md, "Several
// gateways"). In real time each gateway stamps its state with its own SYNC's estimate of the simulation time
// (the command's stamp plus the time since it came), so the parts of one period never share a stamp and
// ActuatorStateMerger would wait for every one of them until its timeout. Here each cylinder keeps its newest
// entry (sample and hold per cylinder), as the plant holds the newest single-gateway state.
// Rules (tests/idl/actuator_state_merge_test.cpp):
//   input     add() takes checked samples; each carried entry replaces its cylinder's when its stamp is not
//             older (an older one is late for that cylinder: counted, ignored).
//   output    take() hands out, once per change (a sample added, a cylinder lost), the full-width state of the
//             newest entries: stamp and seq those of the newest sample, a lost cylinder at 0 N and not carried.
//   lost      a cylinder no sample carried for stale_timeout_ns is lost (kLost event; from then 0 N), and back
//             (kBack) once a sample carries it again. Before a cylinder's first sample it is not carried (0 N)
//             and not reported lost. next_deadline_ns() is when the next carried cylinder goes stale.
//   conflicts cannot be told from two gateways' periods here (the stamps differ anyway): not detected.
class NewestActuatorState {
 public:
  NewestActuatorState(std::size_t n_actuators, int64_t stale_timeout_ns);

  void add(const msg::ActuatorState& sample, int64_t now_ns);
  std::optional<msg::ActuatorState> take(int64_t now_ns);
  std::optional<int64_t> next_deadline_ns() const;
  std::vector<ActuatorStateMerger::Event> take_events();

  bool lost(std::size_t i) const { return lost_.at(i); }
  uint64_t late_entries() const { return late_; }

 private:
  void expire(int64_t now_ns);

  std::size_t n_;
  int64_t stale_timeout_ns_;
  msg::ActuatorState state_;        // the newest entries (lost ones: 0 N, not carried)
  std::vector<uint64_t> stamp_;     // per cylinder: the stamp of its entry
  std::vector<int64_t> seen_ns_;    // per cylinder: when a sample last carried it (monotonic; -1: never)
  std::vector<bool> lost_;
  bool changed_ = false;
  std::vector<ActuatorStateMerger::Event> events_;
  uint64_t late_ = 0;
};

// The merge a consumer of several gateways' partial states holds (plant_sim, the estimator): by stamp
// (ActuatorStateMerger: lockstep, where every gateway answers the tick's command) or by cylinder
// (NewestActuatorState: real time); one interface, so that the consumer does not branch on the mode.
class PartialStateMerge {
 public:
  enum class By { kStamp, kCylinder };
  PartialStateMerge(std::size_t n_actuators, int64_t timeout_ns, By by);

  void add(const msg::ActuatorState& sample, int64_t now_ns);
  // The merged states ready at now_ns, oldest first (by cylinder: at most one, the newest entries).
  std::vector<msg::ActuatorState> ready(int64_t now_ns);
  std::optional<int64_t> next_deadline_ns() const;
  std::vector<ActuatorStateMerger::Event> take_events();

 private:
  std::optional<ActuatorStateMerger> by_stamp_;
  std::optional<NewestActuatorState> by_cylinder_;
};

}  // namespace hil::dds
