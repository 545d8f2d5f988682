// tau-cell zero: reads the arms at rest and writes their zero offsets (zero.hpp).
#include <cstdio>
#include <fstream>
#include <iostream>
#include <numbers>
#include <sstream>

#include "tau-cell/run.hpp"
#include "tau-cell/zero.hpp"

namespace tau::cell {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

/// The file's text; ZeroError when it cannot be read.
std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ZeroError("cannot read " + path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

void print_plan(const ZeroPlan& plan, const Request& req) {
  for (std::size_t i = 0; i < 3; ++i) {
    std::printf(
        "arm %zu: reads %.4f deg = drive %lld counts; zero_offset_counts %d -> %d "
        "(reads %.4f deg)\n",
        i + 1, plan.read_rad[i] * kDeg, static_cast<long long>(plan.raw_counts[i]),
        static_cast<int>(plan.old_offsets[i]), static_cast<int>(plan.new_offsets[i]),
        req.zero_pose_rad[i] * kDeg);
  }
}

}  // namespace

int run_zero(Context& ctx) {
  const Request& req = ctx.req;
  try {
    const std::string text = read_text(req.file);
    std::vector<tau_msg_RobotState> samples;
    while (samples.size() < static_cast<std::size_t>(kZeroSamples)) {
      const auto s = ctx.session.state(ctx.deadline);
      if (!s) {
        if (interrupted()) return kExitInterrupted;
        std::cerr << "tau-cell: zero: no state sample within the timeout\n";
        return kExitTimeout;
      }
      check_zero_sample(*s);  // refuse at the first sample of a moving robot
      samples.push_back(*s);
    }
    const ZeroPlan plan = plan_zero(req.file, text, samples, req.zero_pose_rad);
    print_plan(plan, req);
    if (req.options.dry_run) {
      std::printf("dry run: %s not written\n", req.file.c_str());
      return kExitOk;
    }
    replace_file(req.file, plan.text);
    std::printf(
        "wrote %s: [drives] zero_offset_counts = [ %d, %d, %d ]; restart tau-controller "
        "to use them\n",
        req.file.c_str(), static_cast<int>(plan.new_offsets[0]),
        static_cast<int>(plan.new_offsets[1]), static_cast<int>(plan.new_offsets[2]));
    std::fflush(stdout);
    return kExitOk;
  } catch (const ZeroError& e) {
    std::fflush(stdout);
    std::cerr << "tau-cell: zero refused: " << e.what() << "\n";
    return kExitRejected;
  }
}

}  // namespace tau::cell
