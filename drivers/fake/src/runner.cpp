#include "tau/fake/runner.hpp"

#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <limits>
#include <stdexcept>
#include <system_error>

#include "tau/can/socketcan.hpp"
#include "tau/fake/control.hpp"

namespace tau::fake {

namespace {

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

const char* nmt_name(NmtState s) noexcept {
  switch (s) {
    case NmtState::kBootUp:
      return "initialising";
    case NmtState::kStopped:
      return "stopped";
    case NmtState::kOperational:
      return "operational";
    case NmtState::kPreOperational:
      return "pre-operational";
  }
  return "?";
}

}  // namespace

std::size_t pump(std::span<Drive> drives, std::span<const can::RxFrame> frames, std::int64_t now_ns,
                 std::span<can_frame> out, bool frame_times) noexcept {
  std::size_t n = 0;
  auto collect = [&] {
    for (Drive& d : drives) {
      can_frame f{};
      while (n < out.size() && d.pop_tx(now_ns, f)) out[n++] = f;
    }
  };
  for (const can::RxFrame& rx : frames) {
    const std::int64_t at =
        frame_times && rx.timestamp_ns > 0 ? std::min(rx.timestamp_ns, now_ns) : now_ns;
    for (Drive& d : drives) d.on_frame(rx.frame, at);
    collect();
  }
  for (Drive& d : drives) d.on_tick(now_ns);
  collect();
  return n;
}

namespace {
constexpr std::size_t kRxBatch = can::Endpoint::kBatch;
constexpr std::int64_t kLogFlushNs = 200'000'000;

/// What the runner's loop moves frames through: a pollable descriptor and batched I/O.
class Transport {
 public:
  virtual ~Transport() = default;
  [[nodiscard]] virtual int fd() const noexcept = 0;
  /// The longest the loop sleeps without looking for frames [ns].
  [[nodiscard]] virtual std::int64_t poll_interval_ns() const noexcept { return 100'000'000; }
  /// Received frames carry their send time on CLOCK_MONOTONIC (pump()'s `frame_times`).
  [[nodiscard]] virtual bool monotonic_stamps() const noexcept { return false; }
  virtual std::size_t receive_batch(std::span<can::RxFrame> out) noexcept = 0;
  virtual std::size_t send_batch(std::span<const can_frame> frames) noexcept = 0;
};

/// One raw socket for all nodes on a SocketCAN interface (vcan, or a real bus).
class EndpointTransport final : public Transport {
 public:
  explicit EndpointTransport(const std::string& interface) : endpoint_(config(interface)) {}
  [[nodiscard]] int fd() const noexcept override { return endpoint_.fd(); }
  std::size_t receive_batch(std::span<can::RxFrame> out) noexcept override {
    return endpoint_.receive_batch(out);
  }
  std::size_t send_batch(std::span<const can_frame> frames) noexcept override {
    return endpoint_.send_batch(frames);
  }

 private:
  static can::EndpointConfig config(const std::string& interface) {
    can::EndpointConfig ec;
    ec.interface = interface;
    ec.error_mask = 0;  // a drive does not act on the host's controller errors
    ec.receive_buffer_bytes = 1 << 20;
    return ec;
  }
  can::Endpoint endpoint_;  // throws std::system_error naming the interface
};

/// The drives' end of an in-memory bus. The drives look for frames every 250 us, as a drive
/// runs its own cycle, and never ask the master to wake them (drive_prepare_wait()): the
/// master's send stays a ring slot, with no system call waking another thread on the loop's
/// time, as a CAN controller's mailbox write. A quarter of the shortest loop period (1 kHz):
/// the replies are back long before the next cycle reads them, and each frame counts as
/// received when the master sent it (its stamp), so the drives' logs and SYNC supervision do
/// not see the polling.
class MemTransport final : public Transport {
 public:
  static constexpr std::int64_t kPollIntervalNs = 250'000;
  explicit MemTransport(std::shared_ptr<canopen::MemBus> bus) : bus_(std::move(bus)) {}
  [[nodiscard]] int fd() const noexcept override { return bus_->drive_fd(); }
  [[nodiscard]] std::int64_t poll_interval_ns() const noexcept override { return kPollIntervalNs; }
  [[nodiscard]] bool monotonic_stamps() const noexcept override { return true; }
  std::size_t receive_batch(std::span<can::RxFrame> out) noexcept override {
    return bus_->drive_receive_batch(out);
  }
  std::size_t send_batch(std::span<const can_frame> frames) noexcept override {
    return bus_->drive_send_batch(frames);
  }

 private:
  std::shared_ptr<canopen::MemBus> bus_;
};

}  // namespace

struct DriveRunner::Impl {
  std::vector<Drive> drives;
  std::vector<can::RxFrame> rx_batch;
  std::vector<can_frame> tx_batch;
  std::int64_t log_flushed_ns = 0;
  bool log_dirty = false;
  std::vector<std::vector<TargetRecord>> targets;
  std::unique_ptr<Transport> transport;
  int control_fd = -1;
  int wake_fd = -1;
  std::FILE* log = nullptr;
  std::uint64_t socket_tx_dropped = 0;

  ~Impl() { close_all(); }
  void close_all() noexcept {
    if (control_fd >= 0) ::close(control_fd);
    if (wake_fd >= 0) ::close(wake_fd);
    if (log != nullptr) std::fclose(log);
    control_fd = wake_fd = -1;
    log = nullptr;
    transport.reset();
  }
};

DriveRunner::DriveRunner(std::string interface_name, std::vector<std::uint8_t> nodes,
                         RunnerOptions options)
    : interface_(std::move(interface_name)),
      nodes_(std::move(nodes)),
      options_(std::move(options)) {
  if (interface_.empty()) throw std::invalid_argument("no CAN interface given");
  if (nodes_.empty()) throw std::invalid_argument("no node IDs given");
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    if (!canopen::valid_node_id(nodes_[i])) {
      throw std::invalid_argument("node ID " + std::to_string(nodes_[i]) + " is outside 1..127");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (nodes_[j] == nodes_[i]) {
        throw std::invalid_argument("node ID " + std::to_string(nodes_[i]) + " given twice");
      }
    }
  }
  if (!options_.initial_positions_counts.empty() &&
      options_.initial_positions_counts.size() != nodes_.size()) {
    throw std::invalid_argument(std::to_string(options_.initial_positions_counts.size()) +
                                " initial positions for " + std::to_string(nodes_.size()) +
                                " nodes: give one per node or none");
  }
  for (const StoredError& e : options_.stored_errors) {
    if (e.code == 0) throw std::invalid_argument("stored error 0x0000 is \"no error\"");
    if (e.node != 0 && std::find(nodes_.begin(), nodes_.end(), e.node) == nodes_.end()) {
      throw std::invalid_argument("stored error for node " + std::to_string(e.node) +
                                  ", which is not simulated");
    }
  }
  if (options_.fifo_priority < 0 || options_.fifo_priority > 99) {
    throw std::invalid_argument("SCHED_FIFO priority " + std::to_string(options_.fifo_priority) +
                                " is outside 0..99");
  }
  for (const std::uint8_t node : nodes_) {
    DriveSpec check = spec_for(node);
    validate(check);
  }
}

DriveRunner::DriveRunner(std::shared_ptr<canopen::MemBus> bus, std::vector<std::uint8_t> nodes,
                         RunnerOptions options)
    : DriveRunner(bus ? std::string(canopen::kMemBusPrefix) + bus->name() : std::string(),
                  std::move(nodes), std::move(options)) {
  if (!bus) throw std::invalid_argument("no in-memory CAN bus given");
  mem_bus_ = std::move(bus);
}

DriveSpec DriveRunner::spec_for(std::uint8_t node) const {
  DriveSpec c = options_.drive;
  c.node_id = node;
  std::size_t n = 0;
  while (n < c.stored_errors.size() && c.stored_errors[n] != 0) ++n;
  for (const StoredError& e : options_.stored_errors) {
    if (e.node != 0 && e.node != node) continue;
    if (n == c.stored_errors.size()) {
      throw std::invalid_argument("node " + std::to_string(node) + ": more than " +
                                  std::to_string(c.stored_errors.size()) +
                                  " stored errors (the depth of 0x1003)");
    }
    c.stored_errors[n++] = e.code;
  }
  return c;
}

DriveRunner::~DriveRunner() {
  stop();
}

void DriveRunner::start() {
  if (running_.load()) return;
  auto impl = std::make_unique<Impl>();
  impl->drives.reserve(nodes_.size());
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    DriveSpec c = spec_for(nodes_[i]);
    if (!options_.initial_positions_counts.empty()) {
      c.initial_position_counts = options_.initial_positions_counts[i];
    }
    impl->drives.emplace_back(c);
  }
  impl->targets.resize(nodes_.size());
  impl->rx_batch.resize(kRxBatch);
  // Room for every reply to a full RX batch (a SYNC makes each drive send TPDO1 and TPDO2).
  impl->tx_batch.resize(kRxBatch * nodes_.size() * 4 + Drive::kTxCapacity);

  if (mem_bus_) {
    impl->transport = std::make_unique<MemTransport>(mem_bus_);
  } else {
    impl->transport = std::make_unique<EndpointTransport>(interface_);
  }

  impl->wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (impl->wake_fd < 0) throw std::system_error(errno, std::generic_category(), "eventfd");

  if (!options_.control_socket_path.empty()) {
    const std::string& path = options_.control_socket_path;
    sockaddr_un addr{};
    if (path.size() >= sizeof addr.sun_path) {
      throw std::invalid_argument("control socket path '" + path + "' is longer than " +
                                  std::to_string(sizeof addr.sun_path - 1) + " characters");
    }
    impl->control_fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (impl->control_fd < 0) {
      throw std::system_error(errno, std::generic_category(), "control socket");
    }
    struct stat st {};
    if (::lstat(path.c_str(), &st) == 0 && S_ISSOCK(st.st_mode)) ::unlink(path.c_str());  // stale
    addr.sun_family = AF_UNIX;
    std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
    if (::bind(impl->control_fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      throw std::system_error(errno, std::generic_category(), "bind control socket '" + path + "'");
    }
  }
  if (!options_.target_log_path.empty()) {
    impl->log = std::fopen(options_.target_log_path.c_str(), "w");
    if (impl->log == nullptr) {
      throw std::system_error(errno, std::generic_category(),
                              "open target log '" + options_.target_log_path + "'");
    }
    std::fprintf(impl->log,
                 "node,sync_count,sync_counter,rx_time_ns,controlword,target_counts,superseded,"
                 "actual_counts\n");
    std::fflush(impl->log);
  }

  {
    std::lock_guard<std::mutex> lock(mutex_);
    impl_ = std::move(impl);
    const std::int64_t now = monotonic_ns();
    for (Drive& d : impl_->drives) d.power_on(now);
  }
  running_.store(true);
  thread_ = std::thread([this] { run(); });
  apply_priority();
}

void DriveRunner::apply_priority() noexcept {
  if (options_.fifo_priority <= 0) {
    scheduling_ = "default";
    return;
  }
  sched_param param{};
  param.sched_priority = options_.fifo_priority;
  const int rc = ::pthread_setschedparam(thread_.native_handle(), SCHED_FIFO, &param);
  scheduling_ = "SCHED_FIFO " + std::to_string(options_.fifo_priority);
  if (rc != 0) scheduling_ = "default (" + scheduling_ + " refused: " + std::strerror(rc) + ")";
}

void DriveRunner::stop() noexcept {
  if (running_.exchange(false)) {
    if (impl_ && impl_->wake_fd >= 0) {
      const std::uint64_t one = 1;
      [[maybe_unused]] const ssize_t n = ::write(impl_->wake_fd, &one, sizeof one);
    }
  }
  if (thread_.joinable()) thread_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  if (impl_) {
    if (!options_.control_socket_path.empty() && impl_->control_fd >= 0) {
      ::unlink(options_.control_socket_path.c_str());
    }
    impl_->close_all();
  }
}

std::size_t DriveRunner::index_of(std::uint8_t node) const {
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    if (nodes_[i] == node) return i;
  }
  throw std::invalid_argument("node " + std::to_string(node) + " is not simulated on this bus");
}

void DriveRunner::inject(std::uint8_t node, const Injection& injection) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!impl_) throw std::logic_error("DriveRunner::inject before start()");
    const std::int64_t now = monotonic_ns();
    if (node == 0) {
      for (Drive& d : impl_->drives) d.inject(injection, now);
    } else {
      impl_->drives[index_of(node)].inject(injection, now);
    }
  }
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(impl_->wake_fd, &one, sizeof one);
}

std::string DriveRunner::status_line(std::size_t i) const {
  const Drive& d = impl_->drives[i];
  char buf[256];
  std::snprintf(
      buf, sizeof buf,
      "node %u %s nmt=%s state=%.*s sw=0x%04X pos=%" PRId32 " target=%" PRId32 " vel=%" PRId32
      " error=0x%04X syncs=%" PRIu64 " rpdos=%" PRIu64 " tpdos=%" PRIu64 " sto=%s",
      d.node_id(), d.online() ? "online" : "offline", nmt_name(d.nmt_state()),
      static_cast<int>(cia402::to_string(d.power_state()).size()),
      cia402::to_string(d.power_state()).data(), d.statusword(), d.position_actual_counts(),
      d.latched_target_counts(), d.velocity_actual_counts_per_s(), d.error_code(), d.sync_count(),
      d.counters().rpdos, d.counters().tpdos_sent, d.sto_active() ? "on" : "off");
  return buf;
}

std::string DriveRunner::command(std::string_view line) {
  try {
    const ControlCommand c = parse_control_command(line);
    if (c.kind == ControlCommand::Kind::kHelp) return std::string(control_help());
    if (c.node != 0) (void)index_of(c.node);
    if (c.kind == ControlCommand::Kind::kStatus) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!impl_) return "error: bus not started";
      std::string out;
      for (std::size_t i = 0; i < nodes_.size(); ++i) {
        if (c.node == 0 || nodes_[i] == c.node) out += status_line(i) + "\n";
      }
      return out;
    }
    inject(c.node, c.injection);
    return "ok " + describe(c.injection) + " on " +
           (c.node == 0 ? std::string("all nodes") : "node " + std::to_string(c.node));
  } catch (const std::exception& e) {
    return std::string("error: ") + e.what();
  }
}

DriveSnapshot DriveRunner::snapshot(std::uint8_t node) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!impl_) throw std::logic_error("DriveRunner::snapshot before start()");
  const Drive& d = impl_->drives[index_of(node)];
  DriveSnapshot s;
  s.node = node;
  s.online = d.online();
  s.nmt = d.nmt_state();
  s.power = d.power_state();
  s.statusword = d.statusword();
  s.position_actual_counts = d.position_actual_counts();
  s.velocity_actual_counts_per_s = d.velocity_actual_counts_per_s();
  s.following_error_counts = d.following_error_counts();
  s.latched_target_counts = d.latched_target_counts();
  s.error_code = d.error_code();
  s.sync_count = d.sync_count();
  s.sto = d.sto_active();
  s.counters = d.counters();
  return s;
}

std::vector<TargetRecord> DriveRunner::targets(std::uint8_t node) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!impl_) throw std::logic_error("DriveRunner::targets before start()");
  return impl_->targets[index_of(node)];
}

std::uint64_t DriveRunner::tx_dropped() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!impl_) return 0;
  std::uint64_t n = impl_->socket_tx_dropped;
  for (const Drive& d : impl_->drives) n += d.counters().tx_dropped;
  return n;
}

void DriveRunner::run() noexcept {
  Impl& m = *impl_;
  pollfd fds[3] = {
      {m.transport->fd(), POLLIN, 0}, {m.wake_fd, POLLIN, 0}, {m.control_fd, POLLIN, 0}};
  const nfds_t nfds = m.control_fd >= 0 ? 3 : 2;
  char buf[512];
  while (running_.load()) {
    std::int64_t deadline = std::numeric_limits<std::int64_t>::max();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const Drive& d : m.drives) deadline = std::min(deadline, d.next_deadline_ns());
    }
    const std::int64_t now0 = monotonic_ns();
    const std::int64_t wait_ns =
        std::clamp<std::int64_t>(deadline - now0, 0, m.transport->poll_interval_ns());
    const timespec ts{static_cast<time_t>(wait_ns / 1'000'000'000),
                      static_cast<long>(wait_ns % 1'000'000'000)};
    const int rc = ::ppoll(fds, nfds, &ts, nullptr);
    if (rc < 0 && errno != EINTR) break;
    if ((fds[1].revents & POLLIN) != 0) {
      std::uint64_t v = 0;
      [[maybe_unused]] const ssize_t n = ::read(m.wake_fd, &v, sizeof v);
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const std::int64_t now = monotonic_ns();
      // Bounded like a drain of 1024 frames: a flooding bus cannot keep the thread here.
      for (int round = 0; round < 16; ++round) {
        const std::size_t n_rx = m.transport->receive_batch(m.rx_batch);
        const std::size_t n_tx =
            pump(m.drives, std::span<const can::RxFrame>(m.rx_batch.data(), n_rx), now, m.tx_batch,
                 m.transport->monotonic_stamps());
        const std::size_t sent =
            m.transport->send_batch(std::span<const can_frame>(m.tx_batch.data(), n_tx));
        m.socket_tx_dropped += n_tx - sent;
        if (n_rx < m.rx_batch.size() && n_tx < m.tx_batch.size()) break;
      }
      // The log after the frames are out: file I/O never sits between two replies.
      for (std::size_t i = 0; i < m.drives.size(); ++i) {
        TargetRecord r{};
        while (m.drives[i].pop_target_record(r)) {
          m.targets[i].push_back(r);
          if (m.log != nullptr) {
            std::fprintf(m.log, "%u,%" PRIu64 ",%d,%" PRId64 ",0x%04X,%" PRId32 ",%d,%" PRId32 "\n",
                         r.node, r.sync_count, r.sync_counter, r.rx_time_ns, r.controlword,
                         r.target_counts, r.superseded ? 1 : 0, r.actual_counts);
            m.log_dirty = true;
          }
        }
      }
      if (m.log_dirty && now - m.log_flushed_ns >= kLogFlushNs) {
        std::fflush(m.log);
        m.log_flushed_ns = now;
        m.log_dirty = false;
      }
    }
    if (nfds == 3 && (fds[2].revents & POLLIN) != 0) {
      for (;;) {
        sockaddr_un from{};
        socklen_t from_len = sizeof from;
        const ssize_t n = ::recvfrom(m.control_fd, buf, sizeof buf - 1, 0,
                                     reinterpret_cast<sockaddr*>(&from), &from_len);
        if (n < 0) break;
        const std::string reply = command(std::string_view(buf, static_cast<std::size_t>(n)));
        if (from_len > sizeof(sa_family_t)) {
          ::sendto(m.control_fd, reply.data(), reply.size(), MSG_DONTWAIT,
                   reinterpret_cast<sockaddr*>(&from), from_len);
        }
      }
    }
  }
  running_.store(false);
}

}  // namespace tau::fake
