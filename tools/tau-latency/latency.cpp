#include "latency.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tau::latency {
namespace {

constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();

// The first record of `drive` at or after `t_ns`.
std::size_t first_at_or_after(const std::vector<TargetSample>& drive, std::int64_t t_ns) {
  const auto it =
      std::lower_bound(drive.begin(), drive.end(), t_ns,
                       [](const TargetSample& s, std::int64_t t) { return s.rx_time_ns < t; });
  return static_cast<std::size_t>(it - drive.begin());
}

// True when the two RPDO1s before index k carry one target (k < 2: no history, not at rest).
bool at_rest(const std::vector<TargetSample>& drive, std::size_t k) {
  return k >= 2 && drive[k - 1].target_counts == drive[k - 2].target_counts;
}

// When the first RPDO1 from index k on carries a target other than the one before k, earlier
// than `end_ns`; kNever if none.
std::int64_t first_change(const std::vector<TargetSample>& drive, std::size_t k,
                          std::int64_t end_ns) {
  const std::int32_t before = drive[k - 1].target_counts;
  for (std::size_t j = k; j < drive.size() && drive[j].rx_time_ns < end_ns; ++j) {
    if (drive[j].target_counts != before) return drive[j].rx_time_ns;
  }
  return kNever;
}

CommandResult match_one(std::int64_t write_ns, std::int64_t end_ns,
                        std::span<const std::vector<TargetSample>> drives) {
  CommandResult r;
  std::int64_t first = kNever;
  for (const std::vector<TargetSample>& drive : drives) {
    const std::size_t k = first_at_or_after(drive, write_ns);
    if (!at_rest(drive, k)) {
      r.outcome = Outcome::kNotAtRest;
      return r;
    }
    first = std::min(first, first_change(drive, k, end_ns));
  }
  if (first != kNever) {
    r.outcome = Outcome::kMoved;
    r.latency_ns = first - write_ns;
  }
  return r;
}

}  // namespace

std::vector<CommandResult> match_commands(std::span<const WrittenCommand> commands,
                                          std::span<const std::vector<TargetSample>> drives) {
  std::vector<CommandResult> out(commands.size());
  for (std::size_t i = 0; i < commands.size(); ++i) {
    if (!commands[i].accepted) {
      out[i].outcome = Outcome::kRejected;
      continue;
    }
    const std::int64_t end_ns = i + 1 < commands.size() ? commands[i + 1].write_ns : kNever;
    out[i] = match_one(commands[i].write_ns, end_ns, drives);
  }
  return out;
}

std::vector<std::vector<TargetSample>> parse_target_log(std::istream& in) {
  std::vector<std::vector<TargetSample>> drives;
  std::vector<long> nodes;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (in.eof()) break;  // a last line without its newline: still being written
    if (number == 1 || line.empty()) continue;  // the header
    std::istringstream row(line);
    std::string field[6];
    for (std::string& f : field) std::getline(row, f, ',');
    try {
      const long node = std::stol(field[0]);
      const TargetSample s{std::stoll(field[3]), static_cast<std::int32_t>(std::stol(field[5]))};
      const auto index =
          static_cast<std::size_t>(std::find(nodes.begin(), nodes.end(), node) - nodes.begin());
      if (index == nodes.size()) {
        nodes.push_back(node);
        drives.emplace_back();
      }
      drives[index].push_back(s);
    } catch (const std::logic_error&) {
      throw std::runtime_error("target log line " + std::to_string(number) +
                               ": not a row: " + line);
    }
  }
  return drives;
}

Summary summarize(std::vector<std::int64_t> values_ns) {
  Summary s;
  s.count = values_ns.size();
  if (values_ns.empty()) return s;
  std::sort(values_ns.begin(), values_ns.end());
  const auto rank = [&](double q) {
    const auto n = static_cast<double>(values_ns.size());
    const auto r = static_cast<std::size_t>(std::max(1.0, std::ceil(q * n)));
    return values_ns[std::min(r, values_ns.size()) - 1];
  };
  s.p50_ns = rank(0.50);
  s.p99_ns = rank(0.99);
  s.max_ns = values_ns.back();
  return s;
}

std::vector<std::int64_t> moved_latencies(std::span<const CommandResult> results) {
  std::vector<std::int64_t> out;
  for (const CommandResult& r : results) {
    if (r.outcome == Outcome::kMoved) out.push_back(r.latency_ns);
  }
  return out;
}

std::size_t count_of(std::span<const CommandResult> results, Outcome outcome) {
  return static_cast<std::size_t>(
      std::count_if(results.begin(), results.end(),
                    [outcome](const CommandResult& r) { return r.outcome == outcome; }));
}

}  // namespace tau::latency
