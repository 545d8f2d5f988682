#include "tau/loop/rt_setup.hpp"

#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace tau::loop {
namespace {

std::string why(int err) { return std::strerror(err); }

// Touches `kib` KiB of stack so its pages are mapped (and locked) before the loop starts.
__attribute__((noinline)) void prefault_stack(int kib) {
  constexpr int kChunk = 4096;
  volatile unsigned char buffer[kChunk];
  for (int i = 0; i < kChunk; i += 64) buffer[i] = static_cast<unsigned char>(i);
  if (kib > 4) prefault_stack(kib - 4);
  asm volatile("" : : "r"(buffer) : "memory");
}

}  // namespace

void validate(const RtOptions& options) {
  if (options.fifo_priority < 0 || options.fifo_priority > 99) {
    throw std::invalid_argument("realtime priority must be 0 (off) or 1..99, not " +
                                std::to_string(options.fifo_priority));
  }
  if (options.prefault_stack_kib < 0 || options.prefault_stack_kib > 64 * 1024) {
    throw std::invalid_argument("stack prefault must be 0..65536 KiB");
  }
  if (options.cpu < -1 || options.cpu >= CPU_SETSIZE) {
    throw std::invalid_argument("cpu must be -1 (no pinning) or 0.." +
                                std::to_string(CPU_SETSIZE - 1) + ", not " +
                                std::to_string(options.cpu));
  }
}

RtReport setup_realtime(const RtOptions& options) {
  validate(options);
  RtReport report;
  if (options.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      report.applied.emplace_back("memory locked (mlockall)");
    } else {
      report.failed.emplace_back("mlockall: " + why(errno) +
                                 " (needs CAP_IPC_LOCK or LimitMEMLOCK=infinity)");
    }
  }
  if (options.tune_malloc) {
    const bool ok = mallopt(M_TRIM_THRESHOLD, -1) == 1 && mallopt(M_MMAP_MAX, 0) == 1;
    (ok ? report.applied : report.failed)
        .emplace_back(ok ? "malloc: no trimming, no mmap" : "mallopt failed");
  }
  if (options.prefault_stack_kib > 0) {
    prefault_stack(options.prefault_stack_kib);
    report.applied.emplace_back("stack prefaulted: " + std::to_string(options.prefault_stack_kib) +
                                " KiB");
  }
  if (options.fifo_priority > 0) {
    sched_param param{};
    param.sched_priority = options.fifo_priority;
    const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
    if (err == 0) {
      report.applied.emplace_back("SCHED_FIFO priority " + std::to_string(options.fifo_priority));
    } else {
      report.failed.emplace_back("SCHED_FIFO priority " + std::to_string(options.fifo_priority) +
                                 ": " + why(err) + " (needs CAP_SYS_NICE or LimitRTPRIO)");
    }
  }
  if (options.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<unsigned>(options.cpu), &set);
    const int err = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    if (err == 0) {
      report.applied.emplace_back("pinned to CPU " + std::to_string(options.cpu));
    } else {
      report.failed.emplace_back("CPU affinity " + std::to_string(options.cpu) + ": " + why(err));
    }
  }
  return report;
}

}  // namespace tau::loop
