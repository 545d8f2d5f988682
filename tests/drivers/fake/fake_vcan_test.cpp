// The fake drive on a real vcan interface (through tools/vcan-run): the in-process DriveRunner and
// the tau-fake-drive executable, spoken to with raw frames through the master's endpoint/codec.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tau/can/socketcan.hpp"
#include "tau/canopen/frames.hpp"
#include "tau/canopen/objects.hpp"
#include "tau/fake/runner.hpp"

#ifndef TAU_FAKE_DRIVE_EXE
#error "TAU_FAKE_DRIVE_EXE must name the tau-fake-drive binary"
#endif

namespace {

// Where this runs (tools/vcan-run says: host, uml, qemu-kvm, qemu-tcg): every timing check
// names it, and prints what it measured.
const char* backend() {
  const char* b = std::getenv("TAU_VCAN_BACKEND");
  return b != nullptr ? b : "unknown";
}

namespace co = tau::canopen;
namespace od = tau::canopen::od;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

std::string interface_name() {
  const char* env = std::getenv("TAU_CAN_IFACE");
  return env != nullptr ? env : "vcan0";
}

std::string temp_path(const std::string& name) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir != nullptr ? dir : "/tmp") + "/tau-fake-" + std::to_string(::getpid()) +
         "-" + name;
}

struct Received {
  can_frame frame{};
  Clock::time_point at{};
  std::int64_t kernel_ns = 0;  ///< kernel receive timestamp (CLOCK_REALTIME)
};

/// The `count`-th frame with `id` is in `frames` (and which of them match `also`).
auto has_frames(canid_t id, std::size_t count,
                const std::function<bool(const can_frame&)>& also = nullptr) {
  return [=](const std::vector<Received>& frames) {
    const auto n = static_cast<std::size_t>(std::count_if(
        frames.begin(), frames.end(),
        [&](const Received& r) { return r.frame.can_id == id && (!also || also(r.frame)); }));
    return n >= count;
  };
}

/// What a heartbeat producer's schedule looks like from its kernel receive stamps.
///
/// The fake drive's schedule does not drift: a wake-up late by L < P (the period) lengthens one
/// gap by L and shortens the next, and one later than a period re-phases the schedule (that gap
/// is longer, nothing is caught up). In a starved emulated guest both happen often (gaps of
/// 2 ms and 172 ms at 50 ms, QEMU/TCG beside a busy core), so neither a mean over a fixed window
/// nor the share of gaps near P is the period there. Two bounds hold on any machine:
///  (1) every run of k gaps spans more than (k - 1) periods: a producer never sends early, so
///      the mean gap is at least (N-1)/N of the period over all N gaps;
///  (2) a run of k gaps without a re-phase spans k periods plus the difference of two
///      latenesses below P: its mean is within P/k of P. The smallest k-run mean is the one that
///      must show the period (k = 4: within 25 %, which still tells 50 ms from 100 or 5 ms).
struct HeartbeatGaps {
  std::size_t gaps = 0;
  double mean_ms = 0.0;
  double min_mean_ms = 0.0;      ///< (1)'s bound for the whole run
  double min_run_mean_ms = 0.0;  ///< (2): the smallest mean of kRun consecutive gaps
  static constexpr std::size_t kRun = 4;
  std::string text;  ///< every gap, for the log
};

HeartbeatGaps heartbeat_gaps(const std::vector<std::int64_t>& stamps_ns, double period_ms) {
  HeartbeatGaps g;
  if (stamps_ns.size() < HeartbeatGaps::kRun + 1) return g;
  g.gaps = stamps_ns.size() - 1;
  for (std::size_t i = 1; i < stamps_ns.size(); ++i) {
    char b[16];
    std::snprintf(b, sizeof b, "%.1f ",
                  static_cast<double>(stamps_ns[i] - stamps_ns[i - 1]) * 1e-6);
    g.text += b;
  }
  const auto span_ms = [&](std::size_t from, std::size_t to) {
    return static_cast<double>(stamps_ns[to] - stamps_ns[from]) * 1e-6;
  };
  g.mean_ms = span_ms(0, g.gaps) / static_cast<double>(g.gaps);
  // Less 1 ms for the stamps' own jitter.
  g.min_mean_ms = period_ms * static_cast<double>(g.gaps - 1) / static_cast<double>(g.gaps) - 1.0;
  g.min_run_mean_ms = g.mean_ms * 1e9;
  for (std::size_t i = 0; i + HeartbeatGaps::kRun <= g.gaps; ++i) {
    g.min_run_mean_ms = std::min(g.min_run_mean_ms,
                                 span_ms(i, i + HeartbeatGaps::kRun) / double(HeartbeatGaps::kRun));
  }
  return g;
}

/// (1) and (2) above for the stamps of one producer configured to `period_ms` (`what`).
void expect_heartbeat_period(const std::vector<std::int64_t>& stamps_ns, double period_ms,
                             const char* what) {
  const HeartbeatGaps g = heartbeat_gaps(stamps_ns, period_ms);
  std::printf(
      "heartbeat %s: smallest mean of %zu gaps %.3f ms, mean %.3f ms over %zu (backend %s): %s\n",
      what, HeartbeatGaps::kRun, g.min_run_mean_ms, g.mean_ms, g.gaps, backend(), g.text.c_str());
  EXPECT_GE(g.mean_ms, g.min_mean_ms) << what << ": sent early, backend " << backend();
  EXPECT_NEAR(g.min_run_mean_ms, period_ms, period_ms / HeartbeatGaps::kRun)
      << what << ", backend " << backend() << ", gaps " << g.text;
}

/// The test's side of the bus: a raw endpoint and helpers that act like a master.
class TestMaster {
 public:
  TestMaster() : ep_(config()) {}

  static tau::can::EndpointConfig config() {
    tau::can::EndpointConfig c;
    c.interface = interface_name();
    c.error_mask = 0;
    return c;
  }

  void send(const can_frame& f) { ASSERT_EQ(ep_.send(f), tau::can::TxStatus::kSent); }

  /// Next frame matching `pred` within `timeout`; other frames are kept in `seen`.
  std::optional<Received> wait_for(const std::function<bool(const can_frame&)>& pred,
                                   milliseconds timeout) {
    const Clock::time_point end = Clock::now() + timeout;
    for (;;) {
      tau::can::RxFrame rx{};
      while (ep_.receive(rx) == tau::can::RxStatus::kData) {
        Received r{rx.frame, Clock::now(), rx.timestamp_ns};
        seen.push_back(r);
        if (pred(rx.frame)) return r;
      }
      const auto left = std::chrono::duration_cast<milliseconds>(end - Clock::now()).count();
      if (left <= 0) return std::nullopt;
      ep_.wait_readable(static_cast<int>(std::min<long long>(left, 50)));
    }
  }
  std::optional<Received> wait_for_id(canid_t id, milliseconds timeout = milliseconds(1000)) {
    return wait_for([id](const can_frame& f) { return f.can_id == id; }, timeout);
  }
  /// Every frame within `duration`.
  std::vector<Received> collect(milliseconds duration) {
    std::vector<Received> out;
    const Clock::time_point end = Clock::now() + duration;
    while (Clock::now() < end) {
      tau::can::RxFrame rx{};
      while (ep_.receive(rx) == tau::can::RxStatus::kData)
        out.push_back({rx.frame, Clock::now(), rx.timestamp_ns});
      ep_.wait_readable(5);
    }
    return out;
  }

  /// Every frame until `done(frames so far)` holds or `timeout` passes: a condition, not a
  /// window sized for a fast machine (a slow guest just takes longer to get there).
  std::vector<Received> collect_until(const std::function<bool(const std::vector<Received>&)>& done,
                                      milliseconds timeout) {
    std::vector<Received> out;
    const Clock::time_point end = Clock::now() + timeout;
    while (!done(out) && Clock::now() < end) {
      tau::can::RxFrame rx{};
      while (ep_.receive(rx) == tau::can::RxStatus::kData)
        out.push_back({rx.frame, Clock::now(), rx.timestamp_ns});
      if (!done(out)) ep_.wait_readable(5);
    }
    return out;
  }

  co::Sdo sdo(std::uint8_t node, co::SdoKind kind, std::uint16_t index, std::uint8_t sub,
              std::uint8_t size = 0, std::uint32_t value = 0) {
    can_frame f{};
    co::encode(co::Sdo{node, kind, index, sub, size, value}, f);
    send(f);
    const std::optional<Received> r = wait_for_id(co::kCobSdoResponseBase + node);
    co::Sdo resp{};
    EXPECT_TRUE(r.has_value()) << "no SDO response from node " << int(node) << " for 0x" << std::hex
                               << index;
    if (r) {
      EXPECT_TRUE(co::decode(r->frame, resp));
    }
    return resp;
  }
  co::Sdo read(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
    return sdo(node, co::SdoKind::kUploadRequest, index, sub);
  }
  void write(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint8_t size,
             std::uint32_t value) {
    const co::Sdo r = sdo(node, co::SdoKind::kDownloadRequest, index, sub, size, value);
    EXPECT_EQ(r.kind, co::SdoKind::kDownloadResponse)
        << std::hex << "write 0x" << index << " abort 0x" << r.value;
  }
  void nmt(co::NmtCommand cmd, std::uint8_t node) {
    can_frame f{};
    co::encode(co::Nmt{cmd, node}, f);
    send(f);
  }
  void sync() {
    can_frame f{};
    co::encode(co::Sync{}, f);
    send(f);
  }
  void rpdo(std::uint8_t node, std::uint16_t cw, std::int32_t target) {
    can_frame f{};
    co::encode(co::Rpdo1{node, cw, target}, f);
    send(f);
  }
  /// RPDO then SYNC, returns node's TPDO1 answering that SYNC.
  std::optional<co::Tpdo1> cycle(std::uint8_t node, std::uint16_t cw, std::int32_t target) {
    rpdo(node, cw, target);
    sync();
    const std::optional<Received> r = wait_for_id(co::kCobTpdo1Base + node, milliseconds(500));
    if (!r) return std::nullopt;
    co::Tpdo1 t{};
    if (!co::decode(r->frame, t)) return std::nullopt;
    return t;
  }

  std::vector<Received> seen;

 private:
  tau::can::Endpoint ep_;
};

bool is_bootup(const can_frame& f, std::uint8_t node) {
  return f.can_id == co::kCobHeartbeatBase + node && f.len == 1 && f.data[0] == 0x00;
}

class FakeDriveVcan : public ::testing::Test {
 protected:
  void start(tau::fake::RunnerOptions options = {}) {
    sut_.emplace(interface_name(), std::vector<std::uint8_t>{1, 2, 3}, options);
    sut_->start();
    for (std::uint8_t n = 1; n <= 3; ++n) {
      ASSERT_TRUE(
          master_.wait_for([n](const can_frame& f) { return is_bootup(f, n); }, milliseconds(2000)))
          << "no boot-up from node " << int(n);
    }
  }
  void TearDown() override {
    if (sut_) sut_->stop();
  }

  TestMaster master_;
  std::optional<tau::fake::DriveRunner> sut_;
};

TEST_F(FakeDriveVcan, BootUpOfEveryNodeOnStart) {
  start();
  EXPECT_EQ(sut_->snapshot(2).nmt, tau::fake::NmtState::kPreOperational);
}

TEST_F(FakeDriveVcan, SdoReadsDeviceTypeAndIdentity) {
  start();
  for (std::uint8_t n = 1; n <= 3; ++n) {
    const co::Sdo r = master_.read(n, od::kDeviceType, 0);
    EXPECT_EQ(r.kind, co::SdoKind::kUploadResponse);
    EXPECT_EQ(r.node, n);
    EXPECT_EQ(r.value, od::kDeviceTypeCia402Servo);
  }
  const tau::fake::Identity id{};
  EXPECT_EQ(master_.read(2, od::kIdentity, 1).value, id.vendor_id);
  EXPECT_EQ(master_.read(2, od::kIdentity, 2).value, id.product_code);
  EXPECT_EQ(master_.read(2, od::kIdentity, 3).value, id.revision);
  EXPECT_EQ(master_.read(2, od::kIdentity, 4).value, 1002U);
}

TEST_F(FakeDriveVcan, UnknownObjectIsAbortedWith06020000) {
  start();
  const co::Sdo r = master_.read(1, 0x2345, 0);
  EXPECT_EQ(r.kind, co::SdoKind::kAbortByServer);
  EXPECT_EQ(r.index, 0x2345);
  EXPECT_EQ(r.value, 0x06020000U);
}

TEST_F(FakeDriveVcan, NmtStartAndHeartbeatPeriod) {
  start();
  master_.write(1, od::kProducerHeartbeatTime, 0, 2, 50);
  master_.nmt(co::NmtCommand::kStart, 1);
  ASSERT_TRUE(master_.wait_for(
      [](const can_frame& f) { return f.can_id == 0x701 && f.len == 1 && f.data[0] == 0x05; },
      milliseconds(500)));
  // 21 heartbeats, however long a slow guest takes to send them (10 s is 10 times the need).
  std::vector<std::int64_t> times;  // kernel timestamps: immune to this thread's scheduling
  for (const Received& r : master_.collect_until(has_frames(0x701, 21), milliseconds(10000))) {
    if (r.frame.can_id == 0x701) {
      EXPECT_EQ(r.frame.data[0], 0x05) << "Operational";
      EXPECT_NE(r.kernel_ns, 0);
      times.push_back(r.kernel_ns);
    }
    EXPECT_NE(r.frame.can_id, 0x702U) << "node 2 has no heartbeat configured";
  }
  ASSERT_EQ(times.size(), 21U) << "node 1 stopped sending heartbeats (backend " << backend() << ")";
  expect_heartbeat_period(times, 50.0, "0x1017 = 50 ms");
  EXPECT_EQ(sut_->snapshot(1).nmt, tau::fake::NmtState::kOperational);
  EXPECT_EQ(sut_->snapshot(2).nmt, tau::fake::NmtState::kPreOperational);
}

TEST_F(FakeDriveVcan, EnableAndFollowATargetWithTheTargetLog) {
  tau::fake::RunnerOptions options;
  options.target_log_path = temp_path("targets.csv");
  options.initial_positions_counts = {-1000, 0, 250'000};
  start(options);
  EXPECT_EQ(static_cast<std::int32_t>(master_.read(1, od::kPositionActual, 0).value), -1000);
  EXPECT_EQ(static_cast<std::int32_t>(master_.read(3, od::kPositionActual, 0).value), 250'000);
  master_.write(3, od::kModesOfOperation, 0, 1, 8);
  EXPECT_EQ(master_.read(3, od::kModesOfOperationDisplay, 0).value, 8U);
  master_.nmt(co::NmtCommand::kStart, 3);
  std::this_thread::sleep_for(milliseconds(20));
  std::int32_t target = 250'000;  // seeded with the actual position: no jump at enable
  std::optional<co::Tpdo1> t = master_.cycle(3, 0x0006, target);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->position_actual, 250'000);
  t = master_.cycle(3, 0x0007, target);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->statusword & 0x6F, 0x23);
  t = master_.cycle(3, 0x000F, target);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->statusword, 0x1237);
  for (int i = 0; i < 100; ++i) {
    target += 100;
    t = master_.cycle(3, 0x000F, target);
    ASSERT_TRUE(t);
    std::this_thread::sleep_for(milliseconds(2));
  }
  EXPECT_EQ(t->statusword & 0x3000, 0x1000) << "following, no following error";
  EXPECT_GT(t->position_actual, 250'000 + 5'000);
  EXPECT_LT(t->position_actual, target);
  const std::vector<tau::fake::TargetRecord> log = sut_->targets(3);
  ASSERT_EQ(log.size(), 103U);
  for (std::size_t i = 1; i < log.size(); ++i)
    EXPECT_EQ(log[i].sync_count, log[i - 1].sync_count + 1);
  EXPECT_EQ(log.back().target_counts, target);
  // Where the axis was at each latching SYNC: at power-on first, then rising along the ramp.
  EXPECT_EQ(log.front().actual_counts, 250'000);
  for (std::size_t i = 1; i < log.size(); ++i)
    EXPECT_GE(log[i].actual_counts, log[i - 1].actual_counts) << "row " << i;
  EXPECT_GT(log.back().actual_counts, 250'000);
  EXPECT_LE(log.back().actual_counts, t->position_actual);
  sut_->stop();
  std::ifstream csv(options.target_log_path);
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header,
            "node,sync_count,sync_counter,rx_time_ns,controlword,target_counts,superseded,"
            "actual_counts");
  int rows = 0;
  std::string line;
  std::string last;
  while (std::getline(csv, line)) {
    ++rows;
    last = line;
  }
  EXPECT_EQ(rows, 103);
  std::stringstream expected_tail;
  expected_tail << ",0x000F," << target << ",0," << log.back().actual_counts;
  EXPECT_NE(last.find(expected_tail.str()), std::string::npos) << last;
  std::remove(options.target_log_path.c_str());
}

TEST_F(FakeDriveVcan, ControlSocketInjectsAFault) {
  tau::fake::RunnerOptions options;
  options.control_socket_path = temp_path("ctl");
  start(options);
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un me{};
  me.sun_family = AF_UNIX;
  const std::string my_path = temp_path("client");
  std::snprintf(me.sun_path, sizeof me.sun_path, "%s", my_path.c_str());
  ::unlink(my_path.c_str());
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&me), sizeof me), 0) << std::strerror(errno);
  sockaddr_un to{};
  to.sun_family = AF_UNIX;
  std::snprintf(to.sun_path, sizeof to.sun_path, "%s", options.control_socket_path.c_str());
  auto ask = [&](const std::string& cmd) {
    EXPECT_EQ(::sendto(fd, cmd.data(), cmd.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to),
              static_cast<ssize_t>(cmd.size()));
    timeval tv{2, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    char buf[1024];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string("(no reply)");
  };
  EXPECT_EQ(ask("fault 2 0x2310").rfind("ok", 0), 0U);
  const std::optional<Received> emcy = master_.wait_for_id(co::kCobEmcyBase + 2);
  ASSERT_TRUE(emcy);
  co::Emcy e{};
  ASSERT_TRUE(co::decode(emcy->frame, e));
  EXPECT_EQ(e.error_code, 0x2310);
  EXPECT_NE(e.error_register & 0x02, 0) << "current bit for a 0x23xx code";
  EXPECT_EQ(sut_->snapshot(2).power, tau::cia402::PowerState::kFault);
  EXPECT_EQ(sut_->snapshot(1).power, tau::cia402::PowerState::kSwitchOnDisabled);
  const std::string status = ask("status 2");
  EXPECT_NE(status.find("node 2"), std::string::npos) << status;
  EXPECT_NE(status.find("error=0x2310"), std::string::npos) << status;
  EXPECT_EQ(ask("frobnicate 2").rfind("error: unknown command", 0), 0U);
  EXPECT_EQ(ask("fault 9").rfind("error: node 9 is not simulated", 0), 0U);
  // Drop out and come back: a new boot-up.
  EXPECT_EQ(ask("dropout 1 200").rfind("ok", 0), 0U);
  const Clock::time_point t0 = Clock::now();
  ASSERT_TRUE(
      master_.wait_for([](const can_frame& f) { return is_bootup(f, 1); }, milliseconds(2000)));
  EXPECT_GE(Clock::now() - t0, milliseconds(150));
  ::close(fd);
  ::unlink(my_path.c_str());
}

TEST_F(FakeDriveVcan, DelayNoHeartbeatAndMalformedThroughTheRunner) {
  start();
  // Delay: the SDO answer leaves 100 ms late.
  EXPECT_EQ(sut_->command("delay 1 100").rfind("ok", 0), 0U);
  can_frame req{};
  co::encode(co::Sdo{1, co::SdoKind::kUploadRequest, od::kDeviceType, 0, 0, 0}, req);
  const Clock::time_point t0 = Clock::now();
  master_.send(req);
  const std::optional<Received> late =
      master_.wait_for_id(co::kCobSdoResponseBase + 1, milliseconds(2000));
  ASSERT_TRUE(late);
  EXPECT_GE(late->at - t0, milliseconds(95));
  sut_->inject(1, tau::fake::ClearInjections{});
  // Heartbeat stop: node 2 at 20 ms goes quiet.
  master_.write(2, od::kProducerHeartbeatTime, 0, 2, 20);
  auto count_hb = [](const std::vector<Received>& frames, canid_t id) {
    return std::count_if(frames.begin(), frames.end(),
                         [id](const Received& r) { return r.frame.can_id == id; });
  };
  EXPECT_GE(count_hb(master_.collect_until(has_frames(0x702, 10), milliseconds(5000)), 0x702), 10)
      << "node 2 did not start its 20 ms heartbeat (backend " << backend() << ")";
  sut_->inject(2, tau::fake::StopHeartbeat{});
  // Frames already on their way may still arrive (late in a slow guest): wait for a quiet
  // spell of five periods, then nothing more may come.
  bool quiet = false;
  for (int i = 0; i < 20 && !quiet; ++i)
    quiet = count_hb(master_.collect(milliseconds(100)), 0x702) == 0;
  ASSERT_TRUE(quiet) << "node 2 kept sending heartbeats for 2 s after StopHeartbeat";
  EXPECT_EQ(count_hb(master_.collect(milliseconds(300)), 0x702), 0);
  // Malformed: a 2-byte heartbeat is what the master's codec must reject.
  sut_->inject(2, tau::fake::ClearInjections{});
  sut_->inject(2, tau::fake::SendMalformed{});
  // (a good heartbeat may still slip out between the two injections)
  const std::optional<Received> bad = master_.wait_for(
      [](const can_frame& f) { return f.can_id == 0x702 && f.len != 1; }, milliseconds(500));
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->frame.len, 2);
  co::Heartbeat hb{};
  EXPECT_FALSE(co::decode(bad->frame, hb));
}

// ---- the executable --------------------------------------------------------------------------

struct ChildResult {
  int status = -1;
  std::string out;
  std::string err;
};

/// Runs the executable; `while_running` is called with its pid after `settle`.
ChildResult run_fake_drive(const std::vector<std::string>& args,
                           const std::function<void(pid_t)>& while_running = nullptr) {
  int out_pipe[2];
  int err_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0 || ::pipe2(err_pipe, O_CLOEXEC) != 0) return {};
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(out_pipe[1], 1);
    ::dup2(err_pipe[1], 2);
    std::vector<char*> argv;
    std::string exe = TAU_FAKE_DRIVE_EXE;
    argv.push_back(exe.data());
    std::vector<std::string> copy = args;
    for (std::string& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(exe.c_str(), argv.data());
    ::_exit(127);
  }
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  if (while_running) while_running(pid);
  ChildResult r;
  auto slurp = [](int fd) {
    std::string s;
    char buf[4096];
    ssize_t n;
    while ((n = ::read(fd, buf, sizeof buf)) > 0) s.append(buf, static_cast<std::size_t>(n));
    ::close(fd);
    return s;
  };
  r.out = slurp(out_pipe[0]);
  r.err = slurp(err_pipe[0]);
  ::waitpid(pid, &r.status, 0);
  return r;
}

// A stored error at boot (RunnerOptions::stored_errors): EMCY right after the boot-up, 0x1003
// and 0x1001 set, NMT Start refused until 0x1003:0 = 0 (then EMCY 0x0000 and Operational).
TEST_F(FakeDriveVcan, StoredErrorAtBootRefusesStartUntilCleared) {
  tau::fake::RunnerOptions o;
  o.stored_errors = {{2, 0x5530}};
  sut_.emplace(interface_name(), std::vector<std::uint8_t>{1, 2, 3}, o);
  sut_->start();
  const auto boot =
      master_.wait_for([](const can_frame& f) { return is_bootup(f, 2); }, milliseconds(2000));
  ASSERT_TRUE(boot);
  const auto emcy = master_.wait_for_id(co::kCobEmcyBase + 2);
  ASSERT_TRUE(emcy) << "no EMCY after the boot-up of node 2";
  co::Emcy e{};
  ASSERT_TRUE(co::decode(emcy->frame, e));
  EXPECT_EQ(e.error_code, 0x5530);
  EXPECT_NE(e.error_register, 0);
  EXPECT_EQ(master_.read(2, 0x1003, 0).value, 1U);
  EXPECT_EQ(master_.read(2, 0x1003, 1).value, 0x5530U);
  EXPECT_NE(master_.read(2, od::kErrorRegister, 0).value, 0U);
  EXPECT_EQ(master_.read(1, 0x1003, 0).value, 0U) << "node 1 has none";
  master_.nmt(co::NmtCommand::kStart, 0);
  master_.write(2, od::kProducerHeartbeatTime, 0, 2, 50);  // heartbeat state byte
  auto hb = master_.wait_for([](const can_frame& f) { return f.can_id == 0x702 && f.len == 1; },
                             milliseconds(1000));
  ASSERT_TRUE(hb);
  EXPECT_EQ(hb->frame.data[0], 0x7F) << "node 2 stays Pre-operational";
  EXPECT_EQ(sut_->snapshot(1).nmt, tau::fake::NmtState::kOperational);
  const co::Sdo refused = master_.sdo(2, co::SdoKind::kDownloadRequest, 0x1003, 0, 1, 1);
  EXPECT_EQ(refused.kind, co::SdoKind::kAbortByServer);
  EXPECT_EQ(refused.value, 0x06090030U);
  master_.write(2, 0x1003, 0, 1, 0);
  const auto reset = master_.wait_for_id(co::kCobEmcyBase + 2);
  ASSERT_TRUE(reset);
  ASSERT_TRUE(co::decode(reset->frame, e));
  EXPECT_EQ(e.error_code, 0x0000);
  EXPECT_EQ(e.error_register, 0);
  master_.nmt(co::NmtCommand::kStart, 2);
  hb = master_.wait_for([](const can_frame& f) { return f.can_id == 0x702 && f.data[0] == 0x05; },
                        milliseconds(1000));
  EXPECT_TRUE(hb) << "node 2 Operational after the clear";
}

// A non-default mapping written by SDO on the bus is what the PDOs then carry.
TEST_F(FakeDriveVcan, NonDefaultMappingIsUsedOnTheBus) {
  start();
  const std::uint8_t n = 1;
  const auto map = [&](std::uint16_t comm, std::uint16_t mapping, std::uint32_t cob,
                       std::initializer_list<std::uint32_t> entries) {
    master_.write(n, comm, 1, 4, 0x80000000U | cob);
    master_.write(n, mapping, 0, 1, 0);
    std::uint8_t sub = 1;
    for (const std::uint32_t e : entries) master_.write(n, mapping, sub++, 4, e);
    master_.write(n, mapping, 0, 1, static_cast<std::uint8_t>(entries.size()));
    master_.write(n, comm, 1, 4, cob);
  };
  master_.write(n, od::kModesOfOperation, 0, 1, 8);
  map(od::kRpdo1Communication, od::kRpdo1Mapping, 0x201, {0x60400010, 0x607A0020, 0x60600008});
  map(od::kTpdo1Communication, od::kTpdo1Mapping, 0x40000181, {0x60410010, 0x60640020, 0x60610008});
  const co::Sdo refused = master_.sdo(n, co::SdoKind::kDownloadRequest, od::kRpdo1Mapping, 1, 4,
                                      0x60410010);  // PDO enabled again: refused
  EXPECT_EQ(refused.value, 0x06010000U);
  master_.nmt(co::NmtCommand::kStart, n);
  const auto cycle7 = [&](std::uint16_t cw, std::int32_t target) -> std::optional<can_frame> {
    can_frame f{};
    f.can_id = 0x201;
    f.len = 7;
    co::put_u16(&f.data[0], cw);
    co::put_u32(&f.data[2], static_cast<std::uint32_t>(target));
    f.data[6] = 8;
    master_.send(f);
    master_.sync();
    const auto r = master_.wait_for_id(0x181, milliseconds(500));
    if (!r) return std::nullopt;
    return r->frame;
  };
  std::optional<can_frame> t;
  for (const int cw : {0x0006, 0x0007, 0x000F, 0x000F})
    t = cycle7(static_cast<std::uint16_t>(cw), 0);
  ASSERT_TRUE(t);
  ASSERT_EQ(t->len, 7);
  EXPECT_EQ(co::get_u16(&t->data[0]) & 0x106F, 0x1027) << "Operation enabled, following";
  EXPECT_EQ(t->data[6], 8) << "0x6061 in the TPDO";
  for (int i = 0; i < 50; ++i) t = cycle7(0x000F, 400);
  ASSERT_TRUE(t);
  EXPECT_EQ(sut_->snapshot(n).latched_target_counts, 400);
}

TEST(FakeDriveExecutable, HelpExitsZeroAndListsTheControlCommands) {
  const ChildResult r = run_fake_drive({"--help"});
  ASSERT_TRUE(WIFEXITED(r.status));
  EXPECT_EQ(WEXITSTATUS(r.status), 0);
  EXPECT_NE(r.out.find("usage: tau-fake-drive --interface IFACE --nodes LIST"), std::string::npos);
  for (const char* cmd : {"fault NODE", "no-heartbeat", "silence", "ignore-target", "delay NODE MS",
                          "malformed", "dropout NODE", "clear NODE"}) {
    EXPECT_NE(r.out.find(cmd), std::string::npos) << cmd;
  }
}

TEST(FakeDriveExecutable, BadOptionsFailWithOneClearLine) {
  struct Case {
    std::vector<std::string> args;
    std::string message;
  };
  const std::vector<Case> cases = {
      {{"--nodes", "1"}, "missing --interface"},
      {{"--interface", interface_name()}, "missing --nodes"},
      {{"--interface", interface_name(), "--nodes", "0"},
       "--nodes: '0' is not an integer in 1..127"},
      {{"--interface", interface_name(), "--nodes", "1,128"},
       "--nodes: '128' is not an integer in 1..127"},
      {{"--interface", interface_name(), "--nodes", "1", "--frobnicate"},
       "unknown option '--frobnicate'"},
      {{"--interface", interface_name(), "--nodes", "1", "--inject", "fault 1 0x1FFFF"},
       "bad EMCY code"},
      {{"--interface", interface_name(), "--nodes", "1", "--stored-error", "2:0x5530"},
       "--stored-error: node 2 is not in --nodes"},
      {{"--interface", "nosuchcan9", "--nodes", "1"}, "nosuchcan9"},
  };
  for (const Case& c : cases) {
    const ChildResult r = run_fake_drive(c.args);
    ASSERT_TRUE(WIFEXITED(r.status)) << c.message;
    EXPECT_NE(WEXITSTATUS(r.status), 0) << c.message;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << "stderr: " << r.err;
    EXPECT_EQ(r.err.find("tau-fake-drive: "), 0U) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

TEST(FakeDriveExecutable, StoredErrorOptionSendsTheEmcyAfterTheBootUp) {
  TestMaster master;
  std::optional<Received> emcy;
  std::uint32_t history = 0;
  const ChildResult r = run_fake_drive(
      {"--interface", interface_name(), "--nodes", "6", "--stored-error", "6:0x5530"},
      [&](pid_t pid) {
        EXPECT_TRUE(master.wait_for([](const can_frame& f) { return is_bootup(f, 6); },
                                    milliseconds(3000)));
        emcy = master.wait_for_id(co::kCobEmcyBase + 6);
        history = master.read(6, 0x1003, 1).value;
        ::kill(pid, SIGTERM);
      });
  ASSERT_TRUE(WIFEXITED(r.status)) << r.err;
  EXPECT_EQ(WEXITSTATUS(r.status), 0) << r.err;
  ASSERT_TRUE(emcy);
  co::Emcy e{};
  ASSERT_TRUE(co::decode(emcy->frame, e));
  EXPECT_EQ(e.error_code, 0x5530);
  EXPECT_EQ(history, 0x5530U);
}

TEST(FakeDriveExecutable, RunsOnVcanAndStopsCleanlyOnSigterm) {
  TestMaster master;
  std::vector<Received> frames;
  const ChildResult r = run_fake_drive(
      {"--interface", interface_name(), "--nodes", "4,5", "--heartbeat-ms", "100", "--inject",
       "@0.3 fault 5 0x7300"},
      [&](pid_t pid) {
        ASSERT_TRUE(master.wait_for([](const can_frame& f) { return is_bootup(f, 4); },
                                    milliseconds(3000)));
        const co::Sdo id = master.read(5, od::kDeviceType, 0);
        EXPECT_EQ(id.value, od::kDeviceTypeCia402Servo);
        // 11 heartbeats of node 4 and the fault injected at 0.3 s.
        frames = master.collect_until(
            [](const std::vector<Received>& got) {
              return has_frames(0x704, 11,
                                [](const can_frame& f) { return f.data[0] == 0x7F; })(got) &&
                     has_frames(0x085, 1, [](const can_frame& f) {
                       co::Emcy e{};
                       return co::decode(f, e) && e.error_code == 0x7300;
                     })(got);
            },
            milliseconds(10000));
        ::kill(pid, SIGTERM);
      });
  ASSERT_TRUE(WIFEXITED(r.status)) << r.err;
  EXPECT_EQ(WEXITSTATUS(r.status), 0) << r.err;
  EXPECT_NE(r.err.find("stopped"), std::string::npos) << r.err;
  std::vector<std::int64_t> heartbeats4;  // kernel timestamps
  bool emcy5 = false;
  for (const Received& f : frames) {
    if (f.frame.can_id == 0x704 && f.frame.data[0] == 0x7F) heartbeats4.push_back(f.kernel_ns);
    co::Emcy e{};
    if (f.frame.can_id == 0x085 && co::decode(f.frame, e) && e.error_code == 0x7300) emcy5 = true;
  }
  ASSERT_GE(heartbeats4.size(), 11U);
  expect_heartbeat_period(heartbeats4, 100.0, "--heartbeat-ms 100");
  EXPECT_TRUE(emcy5) << "the scheduled --inject fault was not seen";
}

}  // namespace
