// Fuzz target: the cell's commands into the loop, the in-process part of the DDS path. Each
// command is built as the IDL sample the middleware receives (tau_msg_Command: every field from
// the input, NaN, ±inf, denormals and extremes included, kinds out of range too), mapped by the
// middleware's own to_loop() and pushed into the real Controller's command ring; streamed
// setpoints go into its setpoint ring. Three ideal drives answer (enable after a few cycles,
// follow the setpoint), and may be made to fault or go silent. Checked with the real
// validation (the Controller's), against independent criteria:
// - a command that is invalid by its fields is never accepted: a move with a non-finite or
//   negative speed, acceleration or target, a MOVE_TO outside the workspace box, a
//   MOVE_JOINTS outside the joint limits, a JOG with a non-finite or too fast velocity or a
//   timeout outside (0, max], an override outside [0, 1] or not finite, a CANCEL of a seq
//   never accepted as a move, a kind the loop does not have;
// - every command of a client gets exactly one reply (client 0 and internal ones none), also
//   when the input ends with a fault reset or a move pending;
// - the joint setpoints sent while the drives are enabled are finite and within the joint
//   limits.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <utility>

#include "fuzz_input.hpp"
#include "support/ideal_drives.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/loop/controller.hpp"
#include "tau/service/middleware.hpp"

namespace {

using tau::fuzz::Input;
using tau::loop::Command;
using tau::loop::CommandKind;
using tau::loop::Controller;
using tau::loop::ControllerConfig;
using tau::loop::DriveFeedback;
using tau::loop::DriveRequest;
using tau::loop::Mode;
using tau::loop::Vec3;

constexpr std::int64_t kPeriodNs = 1'000'000;
constexpr int kMaxCycles = 20'000;

using tau::test::IdealDrives;  // tests/support/ideal_drives.hpp

ControllerConfig config() {
  ControllerConfig c;
  c.fault_reset_timeout_s = 0.05;  // short, so a pending reset is answered within the run
  c.enable_timeout_s = 0.2;
  return c;
}

const tau::kin::Geometry& geometry() {
  return tau::kin::reference_geometry();
}

Vec3 home_joints() {
  const tau::kin::IkResult ik = tau::kin::nominal_ik(geometry(), Vec3(1.35, 0.0, 0.0));
  TAU_FUZZ_CHECK(ik.status == tau::kin::Status::kOk, "home is reachable");
  return ik.theta_rad;
}

bool finite3(const double (&v)[3]) noexcept {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

class Harness {
 public:
  Harness() : sut_(geometry(), nullptr, cfg_), drives_(home_joints()) {
    drives_.fault_code = 0x03008611U;  // a packed drive fault (node 3, EMCY 0x8611)
  }

  void run(Input& in) {
    while (!in.empty() && cycles_ < kMaxCycles) {
      switch (in.u8() % 10) {
        case 0:
        case 1:
        case 2:
        case 3:
          command(in);
          break;
        case 4:
          setpoint(in);
          break;
        case 5: {
          const int n = 1 + in.u8();
          for (int i = 0; i < n; ++i) step();
          break;
        }
        case 6:
          switch (in.u8() % 4) {
            case 0:
              drives_.fault = !drives_.fault;
              break;
            case 1:
              drives_.silent = !drives_.silent;
              break;
            case 2:
              drives_.clear_on_reset = !drives_.clear_on_reset;
              break;
            default:
              now_ += static_cast<std::int64_t>(in.u16()) * 1000;
              break;  // a late cycle
          }
          break;
        case 7:
          raw_command(in);
          break;
        default:
          step();
          break;
      }
    }
    // Every command answered: the loop takes what is queued and settles a pending reset.
    drives_.fault = false;
    drives_.silent = false;
    for (int i = 0; i < 400 && !pending_.empty(); ++i) step();
    TAU_FUZZ_CHECK(pending_.empty(), "every command of a client gets a reply");
  }

 private:
  /// One IDL command, as the middleware would pass it on (its own checks, protocol version,
  /// client 0 and seq order, happen before; here the seq grows per client).
  void command(Input& in) {
    tau_msg_Command m{};
    m.protocol_version = tau_msg_PROTOCOL_VERSION;
    m.client_id = 1 + in.u8() % 3;
    m.seq = ++seq_[m.client_id] + (in.u8() % 8 == 0 ? in.u8() : 0);
    seq_[m.client_id] = m.seq;
    const std::uint8_t k = in.u8();
    m.kind = k < 240 ? static_cast<std::int32_t>(k % 12) : static_cast<std::int32_t>(in.u32());
    const bool joints = m.kind == tau_msg_COMMAND_MOVE_JOINTS;
    const bool jog = m.kind == tau_msg_COMMAND_JOG;
    const double scale = joints ? 3.0 : jog ? 0.3 : 1.6;
    for (double& t : m.target) t = in.real(scale);
    if (m.kind == tau_msg_COMMAND_MOVE_TO && in.u8() % 2 == 0) {  // near home: often reachable
      m.target[0] = 1.35 + in.real(0.1);
      m.target[1] = in.real(0.1);
      m.target[2] = in.real(0.1);
    }
    m.max_speed = in.u8() % 2 == 0 ? 0.0 : in.real(joints ? 5.0 : 1.2);
    m.max_accel = in.u8() % 2 == 0 ? 0.0 : in.real(joints ? 25.0 : 6.0);
    m.timeout_s = in.real(1.2);
    m.fraction = in.real(1.2);
    m.ref_seq = in.u8() % 2 == 0 ? in.u64() : m.seq - in.u8() % 4;
    bool known = false;
    const Command c = tau::service::to_loop(m, known);
    if (!known) {
      // The middleware rejects it without the loop; the mapping must not have invented a kind.
      TAU_FUZZ_CHECK(m.kind < tau_msg_COMMAND_ENABLE || m.kind > tau_msg_COMMAND_CANCEL,
                     "to_loop() knows every kind of the IDL");
      return;
    }
    push(c, invalid(c));
  }

  /// A loop command with any kind byte, as a faulty mapping would make it: only the loop's own
  /// checks stand between it and the robot.
  void raw_command(Input& in) {
    Command c;
    c.client_id = in.u8() % 4;  // 0: the controller's own (no reply)
    c.seq = ++seq_[c.client_id];
    c.kind = static_cast<CommandKind>(in.u8() % 16);
    for (double& t : c.target) t = in.real(1.6);
    c.max_speed = in.real(1.0);
    c.max_accel = in.real(5.0);
    c.timeout_s = in.real(1.0);
    c.fraction = in.real(1.0);
    c.ref_seq = in.u64();
    push(c, invalid(c));
  }

  /// Whether the command is invalid by its own fields (an independent reading of the
  /// interface's documentation, not the loop's code).
  bool invalid(const Command& c) const {
    const double t[3] = {c.target[0], c.target[1], c.target[2]};
    switch (c.kind) {
      case CommandKind::kMoveTo:
      case CommandKind::kMoveJoints: {
        if (!finite3(t) || !std::isfinite(c.max_speed) || !std::isfinite(c.max_accel)) return true;
        if (c.max_speed < 0.0 || c.max_accel < 0.0) return true;
        const Vec3 goal(t[0], t[1], t[2]);
        if (c.kind == CommandKind::kMoveTo) return !geometry().workspace.contains(goal);
        return !geometry().within_limits(goal);
      }
      case CommandKind::kJog:
        return !finite3(t) || !std::isfinite(c.timeout_s) || !(c.timeout_s > 0.0) ||
               c.timeout_s > cfg_.jog_max_timeout_s ||
               std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]) >
                   cfg_.jog_max_speed_m_s * (1 + 1e-12);
      case CommandKind::kSetOverride:
        return !std::isfinite(c.fraction) || c.fraction < 0.0 || c.fraction > 1.0;
      case CommandKind::kCancel:  // judged by its reply: see step()
      case CommandKind::kEnable:
      case CommandKind::kDisable:
      case CommandKind::kStop:
      case CommandKind::kFaultReset:
      case CommandKind::kStreamStart:
      case CommandKind::kStreamStop:
      case CommandKind::kLinkLost:
      case CommandKind::kShutdown:
        return false;
    }
    return true;  // a kind the loop does not have
  }

  void push(const Command& c, bool bad) {
    // The middleware pushes only while the ring has room (else it answers "busy" itself).
    if (sut_.commands().size() >= sut_.commands().capacity() - 1) step();
    if (!sut_.commands().try_push(c)) return;
    const bool answered = c.client_id != 0 && c.kind != CommandKind::kLinkLost;
    if (answered) pending_[{c.client_id, c.seq}] = Pending{c.kind, bad, c.ref_seq};
  }

  void setpoint(Input& in) {
    tau::loop::Setpoint s;
    s.client_id = 1 + in.u8() % 3;
    const std::uint8_t how = in.u8();
    s.t_s = how < 200 ? static_cast<double>(now_) * 1e-9 + 0.001 * (how % 40) : in.real(1e9);
    const double home[3] = {1.35, 0.0, 0.0};
    for (int i = 0; i < 3; ++i) {
      s.target_m[i] = how % 2 == 0 ? home[i] + in.real(0.002) : in.real(1.6);
    }
    (void)sut_.setpoints().try_push(s);  // a full ring: the middleware counts the drop
  }

  void step() {
    now_ += kPeriodNs;
    ++cycles_;
    sut_.step(now_, drives_);
    const DriveRequest& r = drives_.last;
    const Mode mode = sut_.mode();
    if (r.enable && mode != Mode::kEnabling) {
      const Vec3 theta(r.theta_rad[0], r.theta_rad[1], r.theta_rad[2]);
      TAU_FUZZ_CHECK(theta.allFinite(), "joint setpoints are finite");
      TAU_FUZZ_CHECK(geometry().within_limits(theta),
                     "joint setpoints stay within the joint limits");
    }
    tau::loop::Reply reply;
    while (sut_.replies().try_pop(reply)) {
      const auto it = pending_.find({reply.client_id, reply.seq});
      TAU_FUZZ_CHECK(it != pending_.end(), "a reply answers a command sent, and only once");
      if (reply.accepted) {
        TAU_FUZZ_CHECK(!it->second.invalid, "an invalid command is never accepted");
        // Replies come in the order the commands were handled: a move's before its cancel's.
        TAU_FUZZ_CHECK(it->second.kind != CommandKind::kCancel ||
                           accepted_moves_.count({reply.client_id, it->second.ref_seq}) != 0,
                       "a CANCEL is accepted only for a move accepted before");
        if (it->second.kind == CommandKind::kMoveTo ||
            it->second.kind == CommandKind::kMoveJoints) {
          accepted_moves_.insert({reply.client_id, reply.seq});
        }
      } else {
        TAU_FUZZ_CHECK(reply.reason != nullptr && reply.reason[0] != '\0', "a rejection says why");
      }
      if (verbose_) {
        std::fprintf(stderr, "reply client %u seq %llu kind %d: %s %s\n", reply.client_id,
                     static_cast<unsigned long long>(reply.seq), static_cast<int>(it->second.kind),
                     reply.accepted ? "accepted" : "rejected:", reply.reason);
      }
      pending_.erase(it);
    }
    tau::loop::Event e;
    while (sut_.events().try_pop(e)) {
    }
    tau::loop::Snapshot s;
    while (sut_.snapshots().try_pop(s)) {
    }
  }

  struct Pending {
    CommandKind kind;
    bool invalid;
    std::uint64_t ref_seq;
  };

  ControllerConfig cfg_ = config();
  Controller sut_;
  IdealDrives drives_;
  std::map<std::pair<std::uint32_t, std::uint64_t>, Pending> pending_;
  std::set<std::pair<std::uint32_t, std::uint64_t>> accepted_moves_;
  std::map<std::uint32_t, std::uint64_t> seq_;
  std::int64_t now_ = 1'000 * kPeriodNs;
  int cycles_ = 0;
  bool verbose_ = std::getenv("TAU_FUZZ_VERBOSE") != nullptr;  ///< print every reply
};

}  // namespace

// NOLINTNEXTLINE(readability-identifier-naming): the name libFuzzer calls
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Input in(data, size);
  Harness h;
  h.run(in);
  return 0;
}
