#pragma once
// The cell interface's DDS helpers: checked entity creation, the QoS builder, waitsets and
// takes. Both ends make their readers and writers with these, so their QoS match: the robot's
// side (controller/dds) and the cell's (tools/tau-cell/endpoint.hpp). Not for the loop.
#include <dds/dds.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <optional>
#include <string>

#include "tau/dds/dds.hpp"

namespace tau::dds {

inline int check(dds_entity_t e, const char* what) {
  if (e < 0) throw DdsError(std::string(what) + ": " + dds_strretcode(e));
  return e;
}
inline void check_rc(dds_return_t rc, const char* what) {
  if (rc < 0) throw DdsError(std::string(what) + ": " + dds_strretcode(rc));
}

// The QoS of one reader or writer (see the table in dds.hpp and README "The cell interface").
struct Qos {
  Qos() : q(dds_create_qos()) {}
  ~Qos() { dds_delete_qos(q); }
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  // `blocking_ms`: how long a write may wait for room in a KEEP_ALL history.
  Qos& reliable(int blocking_ms = 1000) {
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(blocking_ms));
    return *this;
  }
  Qos& best_effort() {
    dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
    return *this;
  }
  Qos& keep_last(int depth) {
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
    return *this;
  }
  // KEEP_ALL with at most `max_samples` held: a reliable writer blocks (up to its blocking
  // time) instead of a sample being dropped.
  Qos& keep_all(int max_samples) {
    dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
    dds_qset_resource_limits(q, max_samples, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
    return *this;
  }
  // A late joiner gets the last `depth` samples per instance: Cyclone takes that depth from
  // the durability service QoS (default 1), not from the history.
  Qos& transient_local(int depth = 1) {
    dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
    dds_qset_durability_service(q, 0, DDS_HISTORY_KEEP_LAST, depth, DDS_LENGTH_UNLIMITED,
                                DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
    return *this;
  }
  Qos& not_durable() {  // VOLATILE durability
    dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
    return *this;
  }
  // What a robot writer offers: readers may ask for any deadline/lease at or above these.
  Qos& offer(int deadline_ms) {
    if (deadline_ms > 0) dds_qset_deadline(q, DDS_MSECS(deadline_ms));
    dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, DDS_MSECS(kLivelinessLeaseMs));
    return *this;
  }
  dds_qos_t* q;
};

// What a late joiner gets of the event history (the current situation: the status topic).
inline constexpr int kEventDepth = 64;
// A cell's event reader holds this many before it overwrites its oldest: a reader that takes
// its events as they come never loses one, even behind a burst of rejections.
inline constexpr int kEventReaderDepth = 4096;
// As many as the loop's setpoint mailbox (loop::SetpointRing, 1024: 4 s at 250 points/s): the
// points a stalled controller host has not taken yet are kept, not overwritten.
inline constexpr int kSetpointDepth = 1024;
inline constexpr int kReplyBuffer = 1024;
inline constexpr int kEventBuffer = 8192;
// Robot writes of replies and events never wait (the middleware keeps what it could not write
// and writes it again: back-pressure, not loss), so a stuck client stalls nobody else.
inline constexpr int kNoBlocking = 0;

inline dds_entity_t make_reader(dds_entity_t participant, dds_entity_t topic, const Qos& qos,
                                const char* what) {
  return check(dds_create_reader(participant, topic, qos.q, nullptr), what);
}
inline dds_entity_t make_writer(dds_entity_t participant, dds_entity_t topic, const Qos& qos,
                                const char* what) {
  return check(dds_create_writer(participant, topic, qos.q, nullptr), what);
}

// A waitset that triggers when `reader` has data, made once per reader (both are deleted with
// the participant).
inline dds_entity_t make_waitset(dds_entity_t participant, dds_entity_t reader) {
  const dds_entity_t ws = check(dds_create_waitset(participant), "dds_create_waitset");
  const dds_entity_t rc = check(dds_create_readcondition(reader, DDS_ANY_STATE), "readcondition");
  check_rc(dds_waitset_attach(ws, rc, rc), "dds_waitset_attach");
  return ws;
}

// Waits on a reader's waitset until it has data or the timeout passes; true when data is there.
inline bool wait_for_data(dds_entity_t waitset, int timeout_ms) {
  dds_attach_t triggered = 0;
  const dds_return_t n =
      dds_waitset_wait(waitset, &triggered, 1, DDS_MSECS(std::max(0, timeout_ms)));
  check_rc(n, "dds_waitset_wait");
  return n > 0;
}

// Takes one sample; false when none is left. Invalid samples (instance state changes) are
// consumed and skipped.
template <class T>
bool take_one(dds_entity_t reader, T& out, dds_instance_handle_t* writer = nullptr) {
  for (;;) {
    void* samples[1] = {&out};
    dds_sample_info_t info{};
    const dds_return_t n = dds_take(reader, samples, &info, 1, 1);
    check_rc(n, "dds_take");
    if (n != 1) return false;
    if (!info.valid_data) continue;
    if (writer != nullptr) *writer = info.publication_handle;
    return true;
  }
}

// Takes samples from `reader` until `accept` says yes or timeout_ms passes (waiting on the
// reader's data in between); samples it refuses are consumed.
template <class T, class Accept>
std::optional<T> take_until(dds_entity_t reader, dds_entity_t waitset, int timeout_ms,
                            Accept accept) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    T sample{};
    while (take_one(reader, sample)) {
      if (accept(sample)) return sample;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                          deadline - std::chrono::steady_clock::now())
                          .count();
    if (left <= 0 || !wait_for_data(waitset, static_cast<int>(left))) {
      return std::nullopt;
    }
  }
}

inline std::string topic_name(const BridgeConfig& c, const char* leaf) {
  return c.topic_prefix + "/" + leaf;
}

inline dds_entity_t make_topic(dds_entity_t participant, const dds_topic_descriptor_t* desc,
                               const BridgeConfig& c, const char* leaf) {
  return check(dds_create_topic(participant, desc, topic_name(c, leaf).c_str(), nullptr, nullptr),
               (std::string("dds_create_topic ") + leaf).c_str());
}

// A publisher or subscriber in one partition.
inline dds_qos_t* partition_qos(const std::string& partition) {
  dds_qos_t* q = dds_create_qos();
  const char* names[1] = {partition.c_str()};
  dds_qset_partition(q, 1, names);
  return q;
}

inline bool same_guid(const dds_guid_t& a, const dds_guid_t& b) {
  return std::memcmp(a.v, b.v, sizeof a.v) == 0;
}

/// The participant QoS that loads the security plugins with `files` (security.cpp).
[[nodiscard]] dds_qos_t* security_qos(const SecurityFiles& files);

}  // namespace tau::dds
