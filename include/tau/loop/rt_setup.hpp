#pragma once
// Once-at-start process setup for a real-time loop: lock memory, stop glibc from trimming or
// mmapping the heap, prefault the stack, SCHED_FIFO and CPU affinity. Each step that could not
// be had is reported (so the service can log it), never silently ignored and never fatal by
// itself: on a development machine without privileges the loop still runs, just softer.
#include <string>
#include <vector>

namespace tau::loop {

struct RtOptions {
  bool lock_memory = true;        ///< mlockall(MCL_CURRENT | MCL_FUTURE)
  bool tune_malloc = true;        ///< M_TRIM_THRESHOLD = -1, M_MMAP_MAX = 0
  int prefault_stack_kib = 512;   ///< touch this much stack so the first cycles do not fault
  int fifo_priority = 0;          ///< SCHED_FIFO priority 1..99 for the calling thread; 0 = leave
  int cpu = -1;                   ///< pin the calling thread to this CPU; -1 = leave
};

struct RtReport {
  std::vector<std::string> applied;  ///< what took effect
  std::vector<std::string> failed;   ///< what could not be had, with the reason
};

/// Throws std::invalid_argument for out-of-range options.
void validate(const RtOptions& options);

/// Applies `options` to the process and the calling thread. Not real-time safe (call once,
/// before the loop). Throws std::invalid_argument for out-of-range options.
RtReport setup_realtime(const RtOptions& options);

}  // namespace tau::loop
