#pragma once
// The commands of tau-cell once the controller is found: each returns the exit status.
#include <cstdio>
#include <string>
#include <vector>

#include "tau-cell/csv.hpp"
#include "tau-cell/request.hpp"
#include "tau-cell/session.hpp"

namespace tau::cell {

struct Context {
  const Request& req;
  Session& session;
  Clock::time_point deadline;  ///< of the current wait (run_time_s() from the start)
};

/// Prints a state on stdout, as text or one JSON line.
void print_state(const tau_msg_RobotState& s, bool json);

// motion.cpp: the commands that send commands.
int run_command(
    Context& ctx);  ///< enable, disable, stop, reset, move, move-joints, override, cancel
int run_jog(Context& ctx);
/// dump: DUMP, then the EVENT_RECORDING of it; prints the file's path on the controller's host.
int run_dump(Context& ctx);
int run_stream(Context& ctx, std::vector<StreamPoint> points);

// monitor.cpp: the commands that only read.
int run_state(Context& ctx);
int run_status(Context& ctx);
int run_wait(Context& ctx);
int run_watch(Context& ctx);
/// `diag` (may be null): record --diagnostics, its path `diag_path`.
int run_record(Context& ctx, std::FILE* out, const std::string& path, std::FILE* diag,
               const std::string& diag_path);
int run_events(Context& ctx);

// zero_cmd.cpp: the arms' zero offsets at a reference pose, written into the controller's TOML.
int run_zero(Context& ctx);

}  // namespace tau::cell
