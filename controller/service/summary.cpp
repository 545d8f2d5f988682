#include "tau/service/summary.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <string_view>
#include <system_error>

namespace tau::service {

namespace {

void append(std::string& out, std::string_view s) {
  out.append(s);
}

void append_number(std::string& out, std::uint64_t v) {
  out += std::to_string(v);
}

void append_number(std::string& out, std::int64_t v) {
  out += std::to_string(v);
}

void append_percentile(std::string& out, const char* name, const loop::DurationHistogram& h,
                       double q) {
  const loop::DurationHistogram::Quantile p = h.quantile(q);
  append(out, "\"");
  append(out, name);
  append(out, "\": {\"ns\": ");
  append_number(out, p.ns);
  append(out, p.at_least ? ", \"at_least\": true}" : ", \"at_least\": false}");
}

void append_histogram(std::string& out, const loop::DurationHistogram& h) {
  using loop::DurationHistogram;
  append(out, "{\"samples\": ");
  append_number(out, h.count());
  append(out, ", \"max_ns\": ");
  append_number(out, h.max_ns());
  append(out, ", \"percentiles\": {");
  append_percentile(out, "p50", h, 0.5);
  append(out, ", ");
  append_percentile(out, "p99", h, 0.99);
  append(out, ", ");
  append_percentile(out, "p99.9", h, 0.999);
  append(out, "}, \"overflow_from_ns\": ");
  append_number(out, DurationHistogram::kRangeNs);
  append(out, ",\n    \"buckets\": [");
  const char* sep = "";
  for (std::size_t i = 0; i <= DurationHistogram::kBuckets; ++i) {
    if (h.bucket(i) == 0) continue;
    append(out, sep);
    append(out, "[");
    append_number(out, DurationHistogram::lower_us(i) * 1000);
    append(out, ", ");
    if (i == DurationHistogram::kBuckets) {
      append(out, "null");
    } else {
      append_number(out, DurationHistogram::upper_us(i) * 1000);
    }
    append(out, ", ");
    append_number(out, h.bucket(i));
    append(out, "]");
    sep = ", ";
  }
  append(out, "]}");
}

[[noreturn]] void throw_file_error(const std::string& what, const std::string& path, int err) {
  throw std::system_error(err, std::generic_category(), path + ": cannot " + what);
}

std::string temp_path_for(const std::string& path) {
  return path + ".tmp." + std::to_string(::getpid());
}

}  // namespace

std::string summary_json(const RunFigures& f) {
  std::string out;
  out.reserve(4096);
  append(out, "{\"format\": \"tau-controller summary 1\",\n \"exit_status\": ");
  out += std::to_string(f.exit_status);
  char rate[64];
  std::snprintf(rate, sizeof rate, "%.17g", f.rate_hz);
  append(out, ", \"rate_hz\": ");
  append(out, rate);
  append(out, ", \"cycles\": ");
  append_number(out, f.cycles);
  append(out, ", \"overruns\": ");
  append_number(out, f.overruns);
  append(out, ", \"loop_time_ns\": ");
  append_number(out, f.loop_time_ns);
  append(out, ",\n \"wake_up_latency\": ");
  append_histogram(out, *f.latency);
  append(out, ",\n \"compute_time\": ");
  append_histogram(out, *f.compute);
  const canopen::BusState& b = f.bus;
  append(out, ",\n \"can\": {\"tx_frames\": ");
  append_number(out, b.tx_frames);
  append(out, ", \"tx_dropped\": ");
  append_number(out, b.tx_dropped);
  append(out, ", \"rx_frames\": ");
  append_number(out, b.frames_received);
  append(out, ", \"rx_kernel_drops\": ");
  append_number(out, std::uint64_t{b.rx_kernel_drops});
  append(out, ", \"malformed_frames\": ");
  append_number(out, b.malformed_frames);
  append(out, ", \"foreign_frames\": ");
  append_number(out, b.foreign_frames);
  append(out, ", \"error_frames\": ");
  append_number(out, b.error_frames);
  append(out, "}}\n");
  return out;
}

void write_file_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = temp_path_for(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw_file_error("create " + tmp, path, errno);
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      throw_file_error("write", path, err);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw_file_error("write", path, err);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw_file_error("rename " + tmp + " to it", path, err);
  }
}

void check_writable(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    throw_file_error("write the summary: it is a folder", path, EISDIR);
  }
  const std::string tmp = temp_path_for(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw_file_error("write the summary here (" + tmp + ")", path, errno);
  ::close(fd);
  ::unlink(tmp.c_str());
}

std::string describe_us(const loop::DurationHistogram::Quantile& q) {
  return (q.at_least ? ">= " : "") + std::to_string(q.ns / 1000);
}

void log_histogram(std::ostream& out, const char* what, const loop::DurationHistogram& h) {
  using loop::DurationHistogram;
  out << "tau-controller: " << what << " over the run [us]: " << h.count() << " samples, p50 "
      << describe_us(h.quantile(0.5)) << ", p99 " << describe_us(h.quantile(0.99)) << ", p99.9 "
      << describe_us(h.quantile(0.999)) << ", max " << h.max_ns() / 1000 << "; histogram";
  const char* sep = " ";
  for (std::size_t i = 0; i <= DurationHistogram::kBuckets; ++i) {
    if (h.bucket(i) == 0) continue;
    out << sep;
    if (i == DurationHistogram::kBuckets) out << ">=";
    out << DurationHistogram::lower_us(i) << ':' << h.bucket(i);
    sep = ",";
  }
  out << "\n";
}

}  // namespace tau::service
