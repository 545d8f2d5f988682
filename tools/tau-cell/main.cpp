// tau-cell: the cell controller's command line over DDS (idl/tau.idl, protocol version 4):
// enable, move, jog, stream, stop, reset, disable the robot; read its state, events and
// diagnostics. The command line is request.cpp, the commands motion.cpp and monitor.cpp, the
// heartbeating waits session.cpp.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "tau-cell/csv.hpp"
#include "tau-cell/endpoint.hpp"
#include "tau-cell/request.hpp"
#include "tau-cell/run.hpp"
#include "tau-cell/session.hpp"
#include "tau/cli/args.hpp"

namespace {

using namespace tau::cell;

int dispatch(Context& ctx, std::vector<StreamPoint>& points) {
  const Request& req = ctx.req;
  switch (req.verb) {
    case Verb::kEnable:
    case Verb::kDisable:
    case Verb::kStop:
    case Verb::kReset:
    case Verb::kMove:
    case Verb::kMoveJoints:
    case Verb::kOverride:
    case Verb::kCancel:
      return run_command(ctx);
    case Verb::kJog:
      return run_jog(ctx);
    case Verb::kDump:
      return run_dump(ctx);
    case Verb::kStream:
      return run_stream(ctx, std::move(points));
    case Verb::kState:
      return run_state(ctx);
    case Verb::kStatus:
      return run_status(ctx);
    case Verb::kWait:
      return run_wait(ctx);
    case Verb::kWatch:
      return run_watch(ctx);
    case Verb::kEvents:
      return run_events(ctx);
    case Verb::kShell:
      return kExitUsage;  // run_shell() handles it
    case Verb::kZero:
      return run_zero(ctx);
    case Verb::kRecord: {
      // Created only now that the controller is there; "x": never over a file that appeared
      // since the check before.
      const auto create = [&](const std::string& path, std::FILE*& f) {
        f = std::fopen(path.c_str(), req.options.force ? "w" : "wx");
        if (f != nullptr) return kExitOk;
        if (errno == EEXIST) {
          return tau::cli::usage_error(
              "tau-cell",
              tau::cli::UsageError("record: '" + path + "' exists (--force overwrites it)"));
        }
        std::cerr << "tau-cell: cannot create " << path << ": " << std::strerror(errno) << "\n";
        return kExitDds;
      };
      std::FILE* out = nullptr;
      std::FILE* diag = nullptr;
      const std::string diag_path = req.options.diagnostics_file.value_or("");
      if (const int rc = create(req.file, out); rc != kExitOk) return rc;
      if (!diag_path.empty()) {
        if (const int rc = create(diag_path, diag); rc != kExitOk) {
          std::fclose(out);
          std::remove(req.file.c_str());  // nothing half-done
          return rc;
        }
      }
      return run_record(ctx, out, req.file, diag, diag_path);
    }
  }
  return kExitUsage;
}

/// One line of `tau-cell shell` as a request, or a usage error for what a shell cannot run.
Request shell_request(const std::vector<std::string>& words, const Request& shell) {
  Request r = parse_request(words);
  if (r.help) return r;
  if (r.verb == Verb::kShell || observes_only(r.verb)) {
    throw tau::cli::UsageError("'" + r.cmd +
                               "' does not run inside a shell (use another tau-cell)");
  }
  const tau::dds::BridgeConfig& a = r.options.config;
  const tau::dds::BridgeConfig defaults = parse_request({"state"}).options.config;
  if (a.domain_id != defaults.domain_id || a.robot_id != defaults.robot_id ||
      a.topic_prefix != defaults.topic_prefix || a.security.enabled || a.client_id != 0) {
    throw tau::cli::UsageError(
        "connection options (--domain, --robot-id, --prefix, --security, --client-id) belong on "
        "the shell line");
  }
  r.options.config = shell.options.config;
  return r;
}

/// tau-cell shell: the commands on stdin in one session, each followed by `= STATUS`.
int run_shell(const Request& shell, Session& session) {
  std::string line;
  while (!interrupted() && std::getline(std::cin, line)) {
    if (const std::size_t hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    std::vector<std::string> words;
    std::istringstream in(line);
    for (std::string w; in >> w;) words.push_back(w);
    if (words.empty()) continue;
    int rc = kExitOk;
    try {
      const Request req = shell_request(words, shell);
      if (req.help) {
        std::cout << help_text();
      } else {
        std::vector<StreamPoint> points;
        if (req.verb == Verb::kStream) points = read_stream_file(req.file);
        Context ctx{req, session, deadline_in(run_time_s(req))};
        rc = dispatch(ctx, points);
      }
    } catch (const tau::cli::UsageError& e) {
      std::cout << std::flush;
      std::cerr << "tau-cell: " << e.what() << std::endl;
      rc = kExitUsage;
    } catch (const StreamFileError& e) {
      std::cout << std::flush;
      std::cerr << "tau-cell: " << e.what() << std::endl;
      rc = kExitUsage;
    }
    std::cerr << std::flush;
    std::cout << "= " << rc << std::endl;
    if (rc == kExitInterrupted) break;
  }
  return interrupted() ? kExitInterrupted : kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  Request req;
  std::vector<StreamPoint> points;
  try {
    req = parse_request(std::vector<std::string>(argv + 1, argv + argc));
    if (req.help) {
      std::cout << help_text();
      return kExitOk;
    }
    // Everything that can be checked without the robot is, before it is contacted.
    if (req.verb == Verb::kStream) points = read_stream_file(req.file);
    std::error_code ec;
    if (req.verb == Verb::kRecord && !req.options.force) {
      for (const std::string& f : {req.file, req.options.diagnostics_file.value_or("")}) {
        if (!f.empty() && std::filesystem::symlink_status(f, ec).type() !=
                              std::filesystem::file_type::not_found) {
          throw tau::cli::UsageError("record: '" + f + "' exists (--force overwrites it)");
        }
      }
    }
  } catch (const tau::cli::UsageError& e) {
    return tau::cli::usage_error("tau-cell", e);
  } catch (const StreamFileError& e) {
    std::cerr << "tau-cell: " << e.what() << "\n";
    return kExitUsage;
  }
  install_interrupt_handlers();
  try {
    tau::cell::CellEndpoint cell(req.options.config, sends_nothing(req.verb)
                                                         ? tau::dds::Role::kMonitor
                                                         : tau::dds::Role::kFull);
    Session session(cell);
    const std::optional<double> run_time = run_time_s(req);
    const Clock::time_point deadline = deadline_in(run_time);
    // watch, record and events without --timeout still give up finding the controller.
    const double find_s = run_time.value_or(kDefaultTimeoutS);
    if (!session.wait_for_robot(run_time ? deadline : deadline_in(find_s))) {
      if (interrupted()) return observes_only(req.verb) ? kExitOk : kExitInterrupted;
      std::cerr << "tau-cell: no controller for robot " << req.options.config.robot_id
                << " on DDS domain " << req.options.config.domain_id << " within " << find_s << " s"
                << (req.options.config.security.enabled
                        ? " (DDS Security: is the controller secured with the same CA?)"
                        : "")
                << "\n";
      return kExitTimeout;
    }
    if (req.verb == Verb::kShell) return run_shell(req, session);
    Context ctx{req, session, deadline};
    return dispatch(ctx, points);
  } catch (const std::exception& e) {
    const bool denied = std::string(e.what()).find("Not Allowed By Security") != std::string::npos;
    std::cerr << "tau-cell: " << e.what()
              << (denied ? " (the permissions of identity '" +
                               req.options.config.security.identity + "' do not grant '" + req.cmd +
                               "'; those of a monitor grant state, status, wait, watch, "
                               "record and events)"
                         : std::string())
              << "\n";
    return kExitDds;
  }
}
