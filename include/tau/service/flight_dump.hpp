#pragma once
// The flight recorder's files: the CSV format (README "Flight recorder") and the non-real-time
// thread that takes each frozen recording from the FlightRecorder and writes it, so the loop
// never waits for a disk. The middleware hears of every file written (or not) and publishes
// an EVENT_RECORDING naming it.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <ostream>
#include <string>
#include <thread>
#include <vector>

#include "tau/service/flight_recorder.hpp"

namespace tau::service {

/// The first line of every recording; a reader checks it.
inline constexpr const char* kFlightFormat = "# tau-controller flight recording 1";

/// Writes a recording as CSV: `#` lines (format, trigger, lost cycles, the columns' units),
/// a header row, then one row per cycle, oldest first; `t_s` is the time from the trigger.
void write_flight_csv(std::ostream& out, const std::vector<FlightRecord>& records,
                      const FlightTrigger& why);

/// The file name of a recording: flight-<UTC time>-fault-<code>.csv or
/// flight-<UTC time>-request-<client>-<seq>.csv (`utc_ns`: CLOCK_REALTIME at the dump).
[[nodiscard]] std::string flight_file_name(const FlightTrigger& why, std::int64_t utc_ns);

/// A recording written, or why not.
struct FlightFile {
  FlightTrigger why{};
  std::string path;   ///< the file (empty when it could not be written)
  std::string error;  ///< why not (empty when written)
  std::size_t records = 0;
};

class FlightDumper {
 public:
  struct Config {
    std::string directory;        ///< where the files go (must exist and be writable)
    std::size_t keep_files = 20;  ///< older flight-*.csv beyond this many are removed
  };
  /// `recorder` must outlive this object. Starts the thread.
  FlightDumper(FlightRecorder& recorder, Config config);
  /// Writes a recording still frozen, then stops and joins the thread.
  ~FlightDumper();
  FlightDumper(const FlightDumper&) = delete;
  FlightDumper& operator=(const FlightDumper&) = delete;

  /// A recording written (or failed) since the last call; false when none.
  bool pop_finished(FlightFile& out);
  /// Takes and writes a frozen recording on the calling thread now, if there is one (the
  /// thread does it every few milliseconds; tests and the shutdown call it directly).
  bool dump_now();

 private:
  void run();
  void prune() const;

  FlightRecorder& recorder_;
  Config config_;
  std::vector<FlightRecord> copy_;
  std::mutex dump_mutex_;  ///< one dump at a time (the thread, dump_now() callers)
  std::mutex mutex_;       ///< guards finished_ and stop_
  std::condition_variable wake_;
  std::deque<FlightFile> finished_;
  bool stop_ = false;
  std::thread thread_;
};

/// Throws std::system_error naming `directory` when a recording cannot be written there
/// (missing, not a folder, not writable): checked at start-up, not at the first fault.
void check_flight_directory(const std::string& directory);

}  // namespace tau::service
