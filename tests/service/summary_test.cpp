// The controller's end-of-run figures: the summary JSON, its atomic write, the log line.
#include "tau/service/summary.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <system_error>

namespace {

using tau::loop::DurationHistogram;
using tau::service::RunFigures;

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class Folder {
 public:
  Folder() {
    std::string tmpl = ::testing::TempDir() + "tau-summary.XXXXXX";
    path_ = ::mkdtemp(tmpl.data()) != nullptr ? tmpl : std::string();
  }
  ~Folder() { std::filesystem::remove_all(path_); }
  Folder(const Folder&) = delete;
  Folder& operator=(const Folder&) = delete;
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  std::string path_;
};

TEST(RunSummary, JsonHoldsTheFiguresAndTheHistogramsBuckets) {
  auto latency = std::make_unique<DurationHistogram>();
  auto compute = std::make_unique<DurationHistogram>();
  for (int i = 0; i < 99; ++i) latency->record(50'300);
  latency->record(1'195'851'000);  // 1.2 s: a real bucket, not the overflow
  compute->record(100'000'000'000);  // 100 s: past the range
  RunFigures f;
  f.exit_status = 1;
  f.rate_hz = 250;
  f.cycles = 100;
  f.overruns = 3;
  f.loop_time_ns = 396'000'000;
  f.latency = latency.get();
  f.compute = compute.get();
  f.bus.tx_frames = 400;
  f.bus.frames_received = 300;
  f.bus.rx_kernel_drops = 2;

  const std::string sut = tau::service::summary_json(f);

  EXPECT_NE(sut.find("\"format\": \"tau-controller summary 1\""), std::string::npos) << sut;
  EXPECT_NE(sut.find("\"exit_status\": 1, \"rate_hz\": 250, \"cycles\": 100, \"overruns\": 3, "
                     "\"loop_time_ns\": 396000000"),
            std::string::npos)
      << sut;
  EXPECT_NE(sut.find("\"wake_up_latency\": {\"samples\": 100, \"max_ns\": 1195851000, "
                     "\"percentiles\": {\"p50\": {\"ns\": 51000, \"at_least\": false}, "
                     "\"p99\": {\"ns\": 51000, \"at_least\": false}, "
                     "\"p99.9\": {\"ns\": 1195851000, \"at_least\": false}}"),
            std::string::npos)
      << sut;
  // The buckets: [lower_ns, upper_ns, count]; 1.195851 s is in [1.179648, 1.196032) s.
  EXPECT_NE(sut.find("\"buckets\": [[50000, 51000, 99], [1179648000, 1196032000, 1]]"),
            std::string::npos)
      << sut;
  EXPECT_NE(sut.find("\"compute_time\": {\"samples\": 1, \"max_ns\": 100000000000, "
                     "\"percentiles\": {\"p50\": {\"ns\": 67108864000, \"at_least\": true}"),
            std::string::npos)
      << sut;
  EXPECT_NE(sut.find("\"buckets\": [[67108864000, null, 1]]"), std::string::npos) << sut;
  EXPECT_NE(sut.find("\"can\": {\"tx_frames\": 400, \"tx_dropped\": 0, \"rx_frames\": 300, "
                     "\"rx_kernel_drops\": 2,"),
            std::string::npos)
      << sut;
  EXPECT_EQ(sut.back(), '\n');
}

TEST(RunSummary, LogLineSaysAtLeastForTheOverflow) {
  DurationHistogram h;
  for (int i = 0; i < 3; ++i) h.record(80'000'000'000);  // 80 s
  h.record(2'000);
  std::ostringstream out;
  tau::service::log_histogram(out, "compute time", h);
  EXPECT_EQ(out.str(),
            "tau-controller: compute time over the run [us]: 4 samples, p50 >= 67108864, "
            "p99 >= 67108864, p99.9 >= 67108864, max 80000000; histogram 2:1,>=67108864:3\n");
}

TEST(RunSummary, WrittenAtomicallyOverAnOldFileWithNoTemporaryLeft) {
  Folder dir;
  ASSERT_FALSE(dir.path().empty());
  const std::string file = dir.path() + "/summary.json";
  { std::ofstream(file) << "old"; }

  tau::service::write_file_atomically(file, "{\"new\": 1}\n");

  EXPECT_EQ(slurp(file), "{\"new\": 1}\n");
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) {
    ++entries;
  }
  EXPECT_EQ(entries, 1U);  // no temporary file beside it
}

TEST(RunSummary, AnUnwritablePlaceIsRefusedNamingTheFile) {
  Folder dir;
  ASSERT_FALSE(dir.path().empty());
  const std::string missing = dir.path() + "/no-such-folder/summary.json";
  try {
    tau::service::check_writable(missing);
    FAIL() << "a summary in a missing folder was accepted";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
    EXPECT_EQ(e.code().value(), ENOENT);
  }
  EXPECT_THROW(tau::service::write_file_atomically(missing, "x"), std::system_error);
  try {
    tau::service::check_writable(dir.path());  // a folder
    FAIL() << "a folder was accepted as the summary file";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("it is a folder"), std::string::npos) << e.what();
  }
  const std::string ok = dir.path() + "/summary.json";
  EXPECT_NO_THROW(tau::service::check_writable(ok));
  struct stat st {};
  EXPECT_NE(::stat(ok.c_str(), &st), 0);  // the check leaves nothing behind
}

}  // namespace
