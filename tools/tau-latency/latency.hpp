#pragma once
// tau-latency's arithmetic, without DDS or CAN: which RPDO1 answered which command, and the
// percentiles of a set of durations. Pure functions, tested in tests/tools/tau_latency_test.cpp.
#include <cstddef>
#include <cstdint>
#include <istream>
#include <span>
#include <vector>

namespace tau::latency {

/// One RPDO1 as a fake drive received it (tau::fake::TargetRecord's fields this needs).
struct TargetSample {
  std::int64_t rx_time_ns = 0;  ///< CLOCK_MONOTONIC when the drives' thread took it [ns]
  std::int32_t target_counts = 0;
};

/// What became of one command.
enum class Outcome : std::uint8_t {
  kMoved,      ///< an RPDO1 with a changed target followed it, before the next command
  kNotAtRest,  ///< the target was still changing when it was written: not measured
  kNoMotion,   ///< no changed target before the next command (or the end of the record)
  kRejected,   ///< the controller did not accept it (the client says so)
};

struct CommandResult {
  Outcome outcome = Outcome::kNoMotion;
  std::int64_t latency_ns = 0;  ///< kMoved: first changed RPDO1's time − write time [ns]
};

/// One command as the client wrote it.
struct WrittenCommand {
  std::int64_t write_ns = 0;  ///< CLOCK_MONOTONIC just before dds_write [ns]
  bool accepted = false;      ///< the controller's reply accepted it
};

/// The `commands` (in writing order) against each drive's RPDO1 record in arrival order
/// (`drives`, one vector per node). A command
/// moved when some drive's first RPDO1 after the write carries a target other than the last
/// one before it, earlier than the next command's write; its latency is the earliest such
/// RPDO1 over the drives. It was at rest when every drive's two RPDO1s before it carried the
/// same target.
[[nodiscard]] std::vector<CommandResult> match_commands(
    std::span<const WrittenCommand> commands, std::span<const std::vector<TargetSample>> drives);

/// tau-fake-drive's --target-log CSV (header node,sync_count,sync_counter,rx_time_ns,
/// controlword,target_counts,...): one vector per node, in order of the nodes' first rows,
/// rows in file order; a last line without its newline (the log still being written) is left
/// out. Throws std::runtime_error naming the line of a malformed row.
[[nodiscard]] std::vector<std::vector<TargetSample>> parse_target_log(std::istream& in);

/// The distribution of a set of durations [ns].
struct Summary {
  std::size_t count = 0;
  std::int64_t p50_ns = 0;
  std::int64_t p99_ns = 0;
  std::int64_t max_ns = 0;
};

/// Nearest-rank percentiles (p50 = the ceil(0.5 n)-th smallest); all zero for no values.
[[nodiscard]] Summary summarize(std::vector<std::int64_t> values_ns);

/// The latencies of the kMoved results.
[[nodiscard]] std::vector<std::int64_t> moved_latencies(std::span<const CommandResult> results);
/// How many results have `outcome`.
[[nodiscard]] std::size_t count_of(std::span<const CommandResult> results, Outcome outcome);

}  // namespace tau::latency
