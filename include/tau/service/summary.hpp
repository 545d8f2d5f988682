#pragma once
// The controller's run figures at exit, off the real-time path: the end-of-run log lines and a
// machine-readable summary (JSON, `tau-controller --summary FILE`) that tools read instead of
// the log's prose (tools/cell/report.py). The summary's fields are documented in the README
// ("The run summary").
#include <cstdint>
#include <ostream>
#include <string>

#include "tau/canopen/drive_state.hpp"
#include "tau/loop/histogram.hpp"

namespace tau::service {

/// What the controller did over a run, as the summary file and the log give it.
struct RunFigures {
  int exit_status = 0;              ///< the controller's own exit status
  double rate_hz = 0;               ///< the configured loop rate [Hz]
  std::uint64_t cycles = 0;         ///< loop cycles run
  std::uint64_t overruns = 0;       ///< cycles that missed their deadline
  std::int64_t loop_time_ns = 0;    ///< from the first cycle's deadline to the last's [ns]
  const loop::DurationHistogram* latency = nullptr;  ///< wake-up latency of every cycle
  const loop::DurationHistogram* compute = nullptr;  ///< compute time of every cycle
  canopen::BusState bus{};          ///< the CAN totals at the end
};

/// The summary as JSON (format "tau-controller summary 1"); the histograms must be set.
[[nodiscard]] std::string summary_json(const RunFigures& figures);

/// Writes `text` to `path` atomically: to a temporary file beside it, then renamed over it,
/// so a reader sees the whole file or none. Throws std::system_error naming the file.
void write_file_atomically(const std::string& path, const std::string& text);

/// Throws std::system_error naming the file if `path` could not be written at exit (its
/// folder missing or not writable), so a bad --summary is refused at start, not after a run.
void check_writable(const std::string& path);

/// A percentile as the log and the report show it: "N" [µs], or ">= N" in the overflow.
[[nodiscard]] std::string describe_us(const loop::DurationHistogram::Quantile& q);

/// One log line per histogram: the percentiles, then every non-empty bucket as
/// `lower_us:count` (`>=67108864:count` for the overflow).
void log_histogram(std::ostream& out, const char* what, const loop::DurationHistogram& h);

}  // namespace tau::service
