#include "tau/service/flight_dump.hpp"

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <exception>
#include <sstream>
#include <system_error>

#include "tau/service/summary.hpp"

namespace tau::service {

namespace {

template <class... Args>
void put(std::ostream& out, const char* format, Args... args) {
  char field[96];
  const int n = std::snprintf(field, sizeof field, format, args...);
  out.write(field, std::min(n, static_cast<int>(sizeof field) - 1));
}

void put_reals(std::ostream& out, const std::array<double, 3>& v) {
  for (const double x : v) {
    if (std::isnan(x)) {
      out << ",nan";
    } else {
      put(out, ",%.7f", x);  // 0.1 µm, 0.1 µrad
    }
  }
}

void put_hex(std::ostream& out, const std::array<std::uint16_t, 3>& v) {
  for (const std::uint16_t x : v) put(out, ",0x%04X", static_cast<unsigned>(x));
}

// One row, as the header names the columns.
void write_row(std::ostream& out, const FlightRecord& r, std::int64_t trigger_ns) {
  put(out, "%.4f,%" PRIu64 ",%s,%d,0x%08" PRIX32 ",%.1f,%.1f",
      static_cast<double>(r.time_ns - trigger_ns) * 1e-9, r.cycle,
      loop::to_string(static_cast<loop::Mode>(r.mode)), static_cast<int>(r.stop_category),
      r.fault_code, r.latency_ns * 1e-3, r.compute_ns * 1e-3);
  put_reals(out, r.tcp_command_m);
  put_reals(out, r.joint_command_rad);
  put_reals(out, r.joint_actual_rad);
  for (const std::int32_t c : r.target_counts) put(out, ",%" PRId32, c);
  for (const std::int32_t c : r.actual_counts) put(out, ",%" PRId32, c);
  put_hex(out, r.controlword);
  put_hex(out, r.statusword);
  for (const std::uint32_t f : r.drive_faults) put(out, ",0x%04" PRIX32, f);
  put(out, ",%u,%u,%" PRIu32 ",%" PRIu32 ",%" PRIu32 ",%" PRIu32 ",%" PRId64 "\n",
      static_cast<unsigned>(r.bus_state), static_cast<unsigned>(r.bus_fault), r.error_frames,
      r.tx_dropped, r.tx_failures, r.rx_kernel_drops, r.time_ns);
}

constexpr const char* kColumns =
    "t_s,cycle,mode,stop_category,fault_code,latency_us,compute_us,"
    "tcp_cmd_x_m,tcp_cmd_y_m,tcp_cmd_z_m,"
    "joint_cmd_1_rad,joint_cmd_2_rad,joint_cmd_3_rad,"
    "joint_act_1_rad,joint_act_2_rad,joint_act_3_rad,"
    "target_1_counts,target_2_counts,target_3_counts,"
    "actual_1_counts,actual_2_counts,actual_3_counts,"
    "controlword_1,controlword_2,controlword_3,statusword_1,statusword_2,statusword_3,"
    "faults_1,faults_2,faults_3,"
    "bus_state,bus_fault,error_frames,tx_dropped,tx_failures,rx_kernel_drops,time_ns";

}  // namespace

void write_flight_csv(std::ostream& out, const std::vector<FlightRecord>& records,
                      const FlightTrigger& why) {
  out << kFlightFormat << "\n";
  if (why.kind == FlightTrigger::Kind::kFault) {
    char code[16];
    std::snprintf(code, sizeof code, "0x%08" PRIX32, why.fault_code);
    out << "# trigger: fault " << code;
  } else {
    out << "# trigger: request of client " << why.client_id << " seq " << why.seq;
  }
  out << " at cycle " << why.trigger_cycle << " (t_s = 0, time_ns " << why.trigger_ns << ")\n";
  out << "# cycles: " << records.size() << "; lost since start (recorder busy): " << why.lost
      << "\n";
  out << "# mode: loop mode; stop_category: -1 none, 0, 1, 2; latency: wake-up after the "
         "deadline; compute: the cycle before's; faults: the master's latched causes per drive; "
         "bus_state: 0 error-active, 1 warning, 2 passive, 3 bus-off; counters since start\n";
  out << kColumns << "\n";
  for (const FlightRecord& r : records) write_row(out, r, why.trigger_ns);
}

std::string flight_file_name(const FlightTrigger& why, std::int64_t utc_ns) {
  const std::time_t secs = static_cast<std::time_t>(utc_ns / 1'000'000'000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%S", &tm);
  char name[128];
  const int ms = static_cast<int>((utc_ns / 1'000'000) % 1000);
  if (why.kind == FlightTrigger::Kind::kFault) {
    std::snprintf(name, sizeof name, "flight-%s.%03dZ-fault-%08" PRIX32 ".csv", stamp, ms,
                  why.fault_code);
  } else {
    std::snprintf(name, sizeof name, "flight-%s.%03dZ-request-%" PRIu32 "-%" PRIu64 ".csv", stamp,
                  ms, why.client_id, why.seq);
  }
  return name;
}

void check_flight_directory(const std::string& directory) {
  struct stat st {};
  if (::stat(directory.c_str(), &st) != 0) {
    throw std::system_error(errno, std::generic_category(), "[recorder] directory " + directory);
  }
  if (!S_ISDIR(st.st_mode)) {
    throw std::system_error(ENOTDIR, std::generic_category(), "[recorder] directory " + directory);
  }
  if (::access(directory.c_str(), W_OK | X_OK) != 0) {
    throw std::system_error(errno, std::generic_category(),
                            "[recorder] directory " + directory + ": recordings cannot be written");
  }
}

FlightDumper::FlightDumper(FlightRecorder& recorder, Config config)
    : recorder_(recorder), config_(std::move(config)) {
  copy_.reserve(recorder.capacity());
  thread_ = std::thread([this] { run(); });
}

FlightDumper::~FlightDumper() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  (void)dump_now();
}

bool FlightDumper::pop_finished(FlightFile& out) {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (finished_.empty()) return false;
  out = std::move(finished_.front());
  finished_.pop_front();
  return true;
}

bool FlightDumper::dump_now() {
  const std::lock_guard<std::mutex> one_at_a_time(dump_mutex_);
  FlightFile file;
  if (!recorder_.take(copy_, file.why)) return false;
  file.records = copy_.size();
  const auto utc = std::chrono::system_clock::now().time_since_epoch();
  const std::string path =
      config_.directory + "/" +
      flight_file_name(file.why, std::chrono::duration_cast<std::chrono::nanoseconds>(utc).count());
  try {
    std::ostringstream text;
    write_flight_csv(text, copy_, file.why);
    write_file_atomically(path, text.str());
    file.path = path;
    prune();
  } catch (const std::exception& e) {
    file.error = e.what();
  }
  if (file.why.kind == FlightTrigger::Kind::kRequest) recorder_.request_done();
  const std::lock_guard<std::mutex> lock(mutex_);
  finished_.push_back(std::move(file));
  return true;
}

void FlightDumper::run() {
  for (;;) {
    (void)dump_now();
    std::unique_lock<std::mutex> lock(mutex_);
    if (wake_.wait_for(lock, std::chrono::milliseconds(5), [this] { return stop_; })) return;
  }
}

void FlightDumper::prune() const {
  DIR* dir = ::opendir(config_.directory.c_str());
  if (dir == nullptr) return;
  std::vector<std::string> files;
  while (const dirent* e = ::readdir(dir)) {
    const std::string name = e->d_name;
    if (name.rfind("flight-", 0) == 0 && name.size() > 4 &&
        name.compare(name.size() - 4, 4, ".csv") == 0) {
      files.push_back(name);
    }
  }
  ::closedir(dir);
  if (files.size() <= config_.keep_files) return;
  std::sort(files.begin(), files.end());  // the UTC time in the name: oldest first
  for (std::size_t i = 0; i + config_.keep_files < files.size(); ++i) {
    (void)::unlink((config_.directory + "/" + files[i]).c_str());
  }
}

}  // namespace tau::service
