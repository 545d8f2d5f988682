// Fuzz target: the compensation table loader (tau::comp::Table::load). The input's first byte
// chooses whether the checksum is made right (the last 8 bytes replaced by the FNV-1a 64 of the
// rest), so the fuzzer gets past it to the header and the payload; the rest is the file (in a
// memfd, read through its /proc path). Any file gives either std::runtime_error "PATH: reason"
// or a table; then the table is one the loop can use: its axes are the ones its box and
// spacing give, every node is finite, and a lookup anywhere inside its box succeeds with a
// finite value (and one outside says so).
#include <sys/mman.h>
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_input.hpp"
#include "loader_check.hpp"
#include "tau/comp/table.hpp"
#include "tau/kin/hash.hpp"

namespace {

/// A memory file the loader can open by path, made once per process.
class MemFile {
 public:
  MemFile() : fd_(memfd_create("tau-fuzz-table", 0)) {
    TAU_FUZZ_CHECK(fd_ >= 0, "memfd_create");
    path_ = "/proc/self/fd/" + std::to_string(fd_);
  }
  void write(const std::uint8_t* data, std::size_t size) const {
    TAU_FUZZ_CHECK(ftruncate(fd_, 0) == 0, "ftruncate");
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = pwrite(fd_, data + done, size - done, static_cast<off_t>(done));
      TAU_FUZZ_CHECK(n > 0, "pwrite");
      done += static_cast<std::size_t>(n);
    }
  }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  int fd_;
  std::string path_;
};

void check_axis(const tau::comp::GridAxis& got, const tau::comp::GridAxis& want) {
  TAU_FUZZ_CHECK(got.count == want.count && got.origin == want.origin && got.step == want.step,
                 "the table's axes are the ones its box and spacing give");
}

}  // namespace

// NOLINTNEXTLINE(readability-identifier-naming): the name libFuzzer calls
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const MemFile kFile;
  if (size == 0) return 0;
  std::vector<std::uint8_t> bytes(data + 1, data + size);
  if ((data[0] & 1U) != 0 && bytes.size() >= 8) {
    const std::uint64_t sum = tau::kin::fnv1a64(bytes.data(), bytes.size() - 8);
    std::memcpy(bytes.data() + bytes.size() - 8, &sum, sizeof sum);
  }
  kFile.write(bytes.data(), bytes.size());
  tau::comp::Table t;
  try {
    t = tau::comp::Table::load(kFile.path());
  } catch (const std::runtime_error& e) {
    TAU_FUZZ_CHECK(tau::fuzz::names_source(e.what(), kFile.path(), false),
                   "the error names the file");
    return 0;
  }
  TAU_FUZZ_CHECK(!t.empty(), "a loaded table has nodes");
  tau::comp::GridAxis r;
  tau::comp::GridAxis phi;
  tau::comp::GridAxis z;
  tau::comp::Table::make_axes(t.spec(), r, phi, z);  // load() accepted the spec: no throw
  check_axis(t.r_axis(), r);
  check_axis(t.phi_axis(), phi);
  check_axis(t.z_axis(), z);
  for (std::uint32_t ip = 0; ip < phi.count; ++ip) {
    for (std::uint32_t ir = 0; ir < r.count; ++ir) {
      for (std::uint32_t iz = 0; iz < z.count; ++iz) {
        TAU_FUZZ_CHECK(t.node_value(ir, ip, iz).allFinite(), "every node value is finite");
      }
    }
  }
  const tau::comp::GridSpec& s = t.spec();
  constexpr int kSteps = 4;
  for (int a = 0; a <= kSteps; ++a) {
    for (int b = 0; b <= kSteps; ++b) {
      for (int c = 0; c <= kSteps; ++c) {
        const double rr = s.r_min_m + (s.r_max_m - s.r_min_m) * a / kSteps;
        const double pp = s.phi_min_rad + (s.phi_max_rad - s.phi_min_rad) * b / kSteps;
        const double zz = s.z_min_m + (s.z_max_m - s.z_min_m) * c / kSteps;
        const Eigen::Vector3d p(rr * std::cos(pp), rr * std::sin(pp), zz);
        Eigen::Vector3d v;
        // The azimuth of the lookup is fast_atan2's: allow its error at the phi bounds.
        const bool edge = b == 0 || b == kSteps;
        const tau::comp::LookupResult res = t.lookup(p, v);
        TAU_FUZZ_CHECK(res == tau::comp::LookupResult::kOk || edge,
                       "a point inside the box is looked up");
        TAU_FUZZ_CHECK(v.allFinite(), "a lookup gives a finite value");
      }
    }
  }
  Eigen::Vector3d v;
  TAU_FUZZ_CHECK(
      t.lookup(Eigen::Vector3d(0.0, 0.0, s.z_max_m + 1.0), v) == tau::comp::LookupResult::kOutside,
      "a point above the box is outside");
  return 0;
}
