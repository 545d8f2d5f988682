// The flight recorder (issue 28 item 3): the ring the loop writes, its freeze and release, the
// side buffer while it is frozen, the triggers, the CSV files and the dumper. The loop side is
// driven from this thread; the cross-thread hand-over is in loop_thread_test (label threads).
#include "tau/service/flight_recorder.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"
#include "support/ideal_drives.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/service/flight_dump.hpp"

namespace {

using tau::service::FlightDumper;
using tau::service::FlightFile;
using tau::service::FlightRecord;
using tau::service::FlightRecorder;
using tau::service::FlightTrigger;

FlightRecord cycle(std::uint64_t n) {
  FlightRecord r;
  r.cycle = n;
  r.time_ns = static_cast<std::int64_t>(n) * 1'000'000;
  r.joint_command_rad = {0.001 * static_cast<double>(n), 0.0, 0.0};
  return r;
}

// The loop's side for cycles first..last (inclusive).
void run(FlightRecorder& rec, std::uint64_t first, std::uint64_t last) {
  for (std::uint64_t n = first; n <= last; ++n) rec.record(cycle(n));
}

void expect_consecutive(const std::vector<FlightRecord>& out, std::uint64_t first,
                        std::uint64_t last) {
  ASSERT_EQ(out.size(), last - first + 1);
  for (std::size_t i = 0; i < out.size(); ++i) {
    ASSERT_EQ(out[i].cycle, first + i) << "record " << i;
  }
}

TEST(FlightRecorder, KeepsTheLastCyclesOldestFirst) {
  FlightRecorder rec(10, 0);
  std::vector<FlightRecord> out;
  FlightTrigger why;
  run(rec, 1, 25);
  EXPECT_FALSE(rec.take(out, why)) << "nothing asked for: nothing frozen";
  ASSERT_TRUE(rec.request(7, 42));
  EXPECT_FALSE(rec.take(out, why)) << "frozen by the loop only, at its next cycle";
  run(rec, 26, 26);
  ASSERT_TRUE(rec.take(out, why));
  expect_consecutive(out, 17, 26);
  EXPECT_EQ(why.kind, FlightTrigger::Kind::kRequest);
  EXPECT_EQ(why.client_id, 7U);
  EXPECT_EQ(why.seq, 42U);
  EXPECT_EQ(why.trigger_cycle, 26U);
  EXPECT_FALSE(rec.take(out, why)) << "released: taken once";
}

TEST(FlightRecorder, ARecordingBeforeTheRingIsFullHasWhatThereIs) {
  FlightRecorder rec(100, 0);
  run(rec, 1, 5);
  ASSERT_TRUE(rec.request(1, 1));
  run(rec, 6, 6);
  std::vector<FlightRecord> out;
  FlightTrigger why;
  ASSERT_TRUE(rec.take(out, why));
  expect_consecutive(out, 1, 6);
}

TEST(FlightRecorder, AFaultIsRecordedAfterItsWindowWithTheFaultNamed) {
  FlightRecorder rec(50, 5);
  run(rec, 1, 30);
  rec.on_fault(0x02002310);
  std::vector<FlightRecord> out;
  FlightTrigger why;
  run(rec, 31, 34);
  EXPECT_FALSE(rec.take(out, why)) << "frozen before the post-fault window is over";
  rec.on_fault(0x03000001);  // within the window: recorded with the first
  run(rec, 35, 35);
  ASSERT_TRUE(rec.take(out, why));
  expect_consecutive(out, 1, 35);
  EXPECT_EQ(why.kind, FlightTrigger::Kind::kFault);
  EXPECT_EQ(why.fault_code, 0x02002310U);
  EXPECT_EQ(why.trigger_cycle, 30U);
  run(rec, 36, 60);
  EXPECT_FALSE(rec.take(out, why)) << "one recording per fault window";
}

TEST(FlightRecorder, AFaultStillInItsWindowWhenTheLoopEndsIsRecorded) {
  FlightRecorder rec(100, 50);
  run(rec, 1, 20);
  rec.on_fault(0x1000);
  run(rec, 21, 30);
  std::vector<FlightRecord> out;
  FlightTrigger why;
  EXPECT_FALSE(rec.take(out, why));
  rec.finish();
  ASSERT_TRUE(rec.take(out, why));
  expect_consecutive(out, 1, 30);
  EXPECT_EQ(why.fault_code, 0x1000U);
  rec.finish();
  EXPECT_FALSE(rec.take(out, why)) << "nothing more was due";
}

TEST(FlightRecorder, CyclesWhileFrozenAreKeptAndComeFirstAfterTheRelease) {
  FlightRecorder rec(1000, 0, 200);
  run(rec, 1, 100);
  ASSERT_TRUE(rec.request(1, 1));
  run(rec, 101, 101);
  // Frozen: the dumper has not taken it yet, the loop goes on for 150 cycles.
  run(rec, 102, 251);
  std::vector<FlightRecord> out;
  FlightTrigger why;
  ASSERT_TRUE(rec.take(out, why));
  expect_consecutive(out, 1, 101);
  rec.request_done();
  // A request right away waits until the side buffer is back in the ring.
  ASSERT_TRUE(rec.request(1, 2));
  run(rec, 252, 253);
  EXPECT_FALSE(rec.take(out, why)) << "frozen with cycles still aside";
  run(rec, 254, 270);
  ASSERT_TRUE(rec.take(out, why));
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(out.front().cycle, 1U);
  expect_consecutive(out, 1, out.back().cycle);
  EXPECT_GE(out.back().cycle, 254U);
  EXPECT_EQ(rec.lost(), 0U);
  EXPECT_EQ(why.lost, 0U);
}

TEST(FlightRecorder, ASideBufferOverflowIsCountedNotHidden) {
  FlightRecorder rec(100, 0, 10);
  run(rec, 1, 50);
  ASSERT_TRUE(rec.request(1, 1));
  run(rec, 51, 51);
  run(rec, 52, 81);  // 30 cycles frozen, room for 10
  std::vector<FlightRecord> out;
  FlightTrigger why;
  ASSERT_TRUE(rec.take(out, why));
  rec.request_done();
  EXPECT_EQ(rec.lost(), 20U);
  ASSERT_TRUE(rec.request(1, 2));
  run(rec, 82, 90);
  ASSERT_TRUE(rec.take(out, why));
  EXPECT_EQ(why.lost, 20U);
  // The gap is where the cycles were lost: 52..61 kept, 62..81 lost, then 82 on.
  bool gap = false;
  for (std::size_t i = 1; i < out.size(); ++i) {
    if (out[i].cycle != out[i - 1].cycle + 1) {
      EXPECT_EQ(out[i - 1].cycle, 61U);
      EXPECT_EQ(out[i].cycle, 82U);
      gap = true;
    }
  }
  EXPECT_TRUE(gap);
}

TEST(FlightRecorder, OneRequestAtATime) {
  FlightRecorder rec(10, 0);
  ASSERT_TRUE(rec.request(1, 1));
  EXPECT_FALSE(rec.request(2, 1)) << "asked: busy";
  run(rec, 1, 3);
  std::vector<FlightRecord> out;
  FlightTrigger why;
  ASSERT_TRUE(rec.take(out, why));
  EXPECT_FALSE(rec.request(2, 1)) << "being written: busy";
  rec.request_done();
  EXPECT_TRUE(rec.request(2, 1));
}

TEST(FlightRecorder, TheLoopSideNeverAllocates) {
  FlightRecorder rec(1000, 20, 100);
  std::vector<FlightRecord> out;
  out.reserve(rec.capacity());
  FlightTrigger why;
  std::size_t allocations = 0;
  std::uint64_t n = 0;
  for (int round = 0; round < 20; ++round) {
    {
      const tau::test::AllocationCounter counter;
      // Recording, a fault, its window, frozen cycles aside, then a request.
      for (int k = 0; k < 300; ++k) rec.record(cycle(++n));
      rec.on_fault(0x1000);
      for (int k = 0; k < 150; ++k) rec.record(cycle(++n));
      allocations += counter.count();
    }
    ASSERT_TRUE(rec.take(out, why));
    {
      const tau::test::AllocationCounter counter;
      for (int k = 0; k < 150; ++k) rec.record(cycle(++n));  // drains the side buffer
      allocations += counter.count();
    }
  }
  EXPECT_EQ(allocations, 0U);
}

TEST(FlightRecorder, ACycleIsRecordedFromTheControllerAndTheMaster) {
  const auto& geometry = tau::kin::reference_geometry();
  tau::test::IdealDrives bus(tau::kin::nominal_ik(geometry, tau::loop::Vec3(1.35, 0, 0)).theta_rad);
  tau::loop::Controller controller(geometry, nullptr, tau::loop::ControllerConfig{});
  tau::canopen::DriveStates drives;
  drives.count = 3;
  for (std::size_t i = 0; i < 3; ++i) {
    drives.drives[i].statusword = static_cast<std::uint16_t>(0x1237 + i);
    drives.drives[i].controlword_sent = 0x000F;
    drives.drives[i].target_sent_counts = static_cast<std::int32_t>(1000 * (i + 1));
    drives.drives[i].position_actual_counts = static_cast<std::int32_t>(999 * (i + 1));
    drives.drives[i].position_valid = i != 2;
    drives.drives[i].position_rad = 0.5 * static_cast<double>(i);
  }
  drives.drives[1].faults = tau::canopen::kFaultHeartbeat;
  drives.bus.tx_dropped = 4;
  drives.bus.controller = tau::can::ControllerState::kBusOff;
  tau::loop::CycleStats timing;
  timing.cycles = 5;
  timing.last_latency_ns = 12'345;
  timing.last_compute_ns = 6'789;
  std::size_t allocations = 1;
  FlightRecord r;
  {
    const tau::test::AllocationCounter counter;
    controller.step(1'000'000, bus);
    r = tau::service::make_flight_record(1'000'000, timing, controller, drives);
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0U);
  EXPECT_EQ(r.time_ns, 1'000'000);
  EXPECT_EQ(r.cycle, controller.cycles());
  EXPECT_EQ(r.latency_ns, 12'345);
  EXPECT_EQ(r.compute_ns, 6'789);
  EXPECT_EQ(r.mode, static_cast<std::uint8_t>(controller.mode()));
  EXPECT_EQ(r.stop_category, controller.stop_category());
  EXPECT_EQ(r.joint_command_rad[0], controller.joint_setpoint()[0]);
  EXPECT_EQ(r.statusword[2], 0x1239);
  EXPECT_EQ(r.controlword[0], 0x000F);
  EXPECT_EQ(r.target_counts[1], 2000);
  EXPECT_EQ(r.actual_counts[2], 2997);
  EXPECT_EQ(r.joint_actual_rad[1], 0.5);
  EXPECT_TRUE(std::isnan(r.joint_actual_rad[2])) << "no valid position: NaN, not 0";
  EXPECT_EQ(r.drive_faults[1], tau::canopen::kFaultHeartbeat);
  EXPECT_EQ(r.tx_dropped, 4U);
  EXPECT_EQ(r.bus_state, 3U);
}

// A temporary folder, removed with what is in it.
class TempDir {
 public:
  TempDir() {
    std::string t = (std::filesystem::temp_directory_path() / "tau-flight-XXXXXX").string();
    path_ = ::mkdtemp(t.data());
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::size_t fields(const std::string& line) {
  return static_cast<std::size_t>(std::count(line.begin(), line.end(), ',')) + 1;
}

TEST(FlightCsv, HasTheFormatTheTriggerAndOneRowPerCycle) {
  std::vector<FlightRecord> records;
  for (std::uint64_t n = 1; n <= 3; ++n) records.push_back(cycle(n));
  records[2].mode = static_cast<std::uint8_t>(tau::loop::Mode::kFault);
  records[2].fault_code = 0x02002310;
  records[2].statusword = {0x0237, 0x0208, 0x0237};
  records[1].tcp_command_m = {1.25, 0.1, -0.2};
  FlightTrigger why;
  why.fault_code = 0x02002310;
  why.trigger_ns = records[1].time_ns;
  why.trigger_cycle = 2;
  std::ostringstream text;
  tau::service::write_flight_csv(text, records, why);
  std::istringstream in(text.str());
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_GE(lines.size(), 8U);
  EXPECT_EQ(lines[0], tau::service::kFlightFormat);
  EXPECT_NE(lines[1].find("fault 0x02002310 at cycle 2"), std::string::npos) << lines[1];
  std::size_t header = 0;
  while (header < lines.size() && lines[header].starts_with("#")) ++header;
  ASSERT_EQ(lines.size(), header + 4) << "header row and three cycles";
  EXPECT_TRUE(lines[header].starts_with("t_s,cycle,mode,"));
  const std::size_t columns = fields(lines[header]);
  for (std::size_t i = header + 1; i < lines.size(); ++i) {
    EXPECT_EQ(fields(lines[i]), columns) << lines[i];
  }
  EXPECT_TRUE(lines[header + 1].starts_with("-0.0010,1,disabled,")) << lines[header + 1];
  EXPECT_NE(lines[header + 2].find(",1.2500000,0.1000000,-0.2000000,"), std::string::npos)
      << lines[header + 2];
  EXPECT_TRUE(lines[header + 3].starts_with("0.0010,3,fault,-1,0x02002310,")) << lines[header + 3];
  EXPECT_NE(lines[header + 3].find(",0x0237,0x0208,0x0237,"), std::string::npos);
}

TEST(FlightCsv, FileNamesSayWhyAndWhen) {
  FlightTrigger fault;
  fault.fault_code = 0xF0000007;
  // 2026-12-24 09:30:00.123 UTC
  const std::int64_t t = 1'798'104'600'123'000'000;
  EXPECT_EQ(tau::service::flight_file_name(fault, t),
            "flight-20261224T093000.123Z-fault-F0000007.csv");
  FlightTrigger asked;
  asked.kind = FlightTrigger::Kind::kRequest;
  asked.client_id = 9;
  asked.seq = 31;
  EXPECT_EQ(tau::service::flight_file_name(asked, t),
            "flight-20261224T093000.123Z-request-9-31.csv");
}

FlightFile wait_file(FlightDumper& dumper) {
  FlightFile f;
  for (int i = 0; i < 6000 && !dumper.pop_finished(f); ++i) ::usleep(5000);
  return f;
}

TEST(FlightDumper, WritesEachRecordingAndKeepsTheNewest) {
  TempDir dir;
  FlightRecorder rec(100, 0);
  FlightDumper dumper(rec, FlightDumper::Config{dir.path(), 2});
  std::uint64_t n = 0;
  std::vector<std::string> written;
  for (std::uint64_t seq = 1; seq <= 3; ++seq) {
    ASSERT_TRUE(rec.request(5, seq));
    FlightFile f;
    // The loop goes on while the dumper takes and writes the recording.
    for (int i = 0; i < 60000 && !dumper.pop_finished(f); ++i) {
      rec.record(cycle(++n));
      ::usleep(100);
    }
    ASSERT_FALSE(f.path.empty()) << f.error;
    EXPECT_TRUE(f.error.empty());
    EXPECT_EQ(f.why.seq, seq);
    EXPECT_EQ(f.path.rfind(dir.path() + "/flight-", 0), 0U) << f.path;
    const std::vector<std::string> lines = lines_of(f.path);
    ASSERT_FALSE(lines.empty());
    EXPECT_EQ(lines[0], tau::service::kFlightFormat);
    EXPECT_NE(lines[1].find("request of client 5 seq " + std::to_string(seq)), std::string::npos);
    written.push_back(f.path);
    ::usleep(2000);  // the next file's name has a later millisecond
  }
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    ++files;
    EXPECT_NE(e.path().string(), written[0]) << "the oldest was not removed";
  }
  EXPECT_EQ(files, 2U);
}

TEST(FlightDumper, AFileThatCannotBeWrittenIsReportedAndTheNextRequestIsTaken) {
  TempDir dir;
  const std::string gone = dir.path() + "/gone";
  FlightRecorder rec(10, 0);
  FlightDumper dumper(rec, FlightDumper::Config{gone, 20});
  ASSERT_TRUE(rec.request(5, 1));
  rec.record(cycle(1));
  const FlightFile f = wait_file(dumper);
  EXPECT_TRUE(f.path.empty());
  EXPECT_NE(f.error.find(gone), std::string::npos) << f.error;
  EXPECT_TRUE(rec.request(5, 2)) << "the failed one still ended the request";
}

TEST(FlightDumper, ADirectoryIsCheckedAtStartUp) {
  TempDir dir;
  EXPECT_NO_THROW(tau::service::check_flight_directory(dir.path()));
  EXPECT_THROW(tau::service::check_flight_directory(dir.path() + "/missing"), std::system_error);
  const std::string file = dir.path() + "/file";
  std::ofstream(file) << "x";
  try {
    tau::service::check_flight_directory(file);
    ADD_FAILURE() << "a file taken as a folder";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("[recorder] directory " + file), std::string::npos)
        << e.what();
  }
}

}  // namespace
