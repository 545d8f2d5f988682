#include "tau/comp/table.hpp"

#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <iterator>
#include <limits>
#include <mutex>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "tau/kin/fast_atan2.hpp"
#include "tau/kin/hash.hpp"

namespace tau::comp {

static_assert(std::endian::native == std::endian::little,
              "the table file format is little-endian; add byte swapping for this host");

namespace {

constexpr char kMagic[8] = {'T', 'A', 'U', 'C', 'O', 'M', 'P', '\x1a'};
constexpr std::uint32_t kValueFloat32 = 2;  // 1 was float64 (never released)
constexpr std::uint32_t kComponents = 3;
// magic 8, version 4, header bytes 4, hash 8, 3 axes x (8+8+4+4), box 6x8, spacings 4x8,
// components 4, value type 4, payload bytes 8
constexpr std::size_t kHeaderBytes = 8 + 4 + 4 + 8 + 3 * 24 + 6 * 8 + 4 * 8 + 4 + 4 + 8;
constexpr std::size_t kChecksumBytes = 8;
// The loop holds at most 16 MB of table (issue 4).
constexpr std::size_t kMaxPayloadBytes = 16ULL * 1024 * 1024;
constexpr double kIndexSlack = 1e-9;  // in cells: points on the box surface are inside

class Writer {
 public:
  template <typename T>
  void put(const T& v) {
    const auto* p = reinterpret_cast<const char*>(&v);
    bytes_.insert(bytes_.end(), p, p + sizeof(T));
  }
  void put_raw(const void* data, std::size_t n) {
    const auto* p = static_cast<const char*>(data);
    bytes_.insert(bytes_.end(), p, p + n);
  }
  std::vector<char>& bytes() { return bytes_; }

 private:
  std::vector<char> bytes_;
};

class Reader {
 public:
  Reader(const std::vector<char>& bytes, std::size_t pos) : bytes_(bytes), pos_(pos) {}
  template <typename T>
  T get() {
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  [[nodiscard]] std::size_t pos() const { return pos_; }

 private:
  const std::vector<char>& bytes_;
  std::size_t pos_;
};

void catmull_rom_weights(double t, double w[4]) noexcept {
  const double t2 = t * t;
  const double t3 = t2 * t;
  w[0] = 0.5 * (-t3 + 2.0 * t2 - t);
  w[1] = 0.5 * (3.0 * t3 - 5.0 * t2 + 2.0);
  w[2] = 0.5 * (-3.0 * t3 + 4.0 * t2 + t);
  w[3] = 0.5 * (t3 - t2);
}

// Cell index (first of the two inner stencil nodes) and fraction; false outside the box.
bool locate(const GridAxis& a, double inv_step, double x, std::uint32_t& cell, double& t) noexcept {
  const double u = (x - a.origin) * inv_step;
  const double last = static_cast<double>(a.count) - 2.0;                  // last non-ghost node
  if (!(u >= 1.0 - kIndexSlack && u <= last + kIndexSlack)) return false;  // also catches NaN
  // u >= 1 - slack here, so truncation is floor for u >= 1 and clamps the slack below 1.
  std::uint32_t c = u < 1.0 ? 1U : static_cast<std::uint32_t>(u);
  const auto last_cell = static_cast<std::uint32_t>(a.count - 3);
  if (c > last_cell) c = last_cell;
  cell = c;
  t = u - static_cast<double>(c);
  return true;
}

GridAxis make_axis(double lo, double hi, double step_wanted) {
  const double span = hi - lo;
  const double wanted = std::max(1.0, std::ceil(span / step_wanted - 1e-9));
  // More cells than the payload limit holds nodes (also an infinite span): refused before the
  // count is converted (out of the uint32 range that conversion was undefined).
  constexpr std::size_t kMaxNodes =
      kMaxPayloadBytes / (kComponents * sizeof(float));  // whole nodes
  constexpr auto kMaxCells = static_cast<double>(kMaxNodes);
  if (!(wanted <= kMaxCells)) {
    throw std::invalid_argument("compensation table: spacing " + std::to_string(step_wanted) +
                                " gives more nodes along one axis than the 16 MB limit holds; "
                                "use a coarser spacing or a smaller box");
  }
  const auto cells = static_cast<std::uint32_t>(wanted);
  GridAxis a;
  a.step = span / cells;
  a.origin = lo - a.step;
  a.count = cells + 3;
  return a;
}

std::string fmt_hash(std::uint64_t h) {
  std::ostringstream s;
  s << "0x" << std::hex << h;
  return s.str();
}

}  // namespace

void Table::make_axes(const GridSpec& s, GridAxis& r, GridAxis& phi, GridAxis& z) {
  const bool finite = std::isfinite(s.r_min_m) && std::isfinite(s.r_max_m) &&
                      std::isfinite(s.phi_min_rad) && std::isfinite(s.phi_max_rad) &&
                      std::isfinite(s.z_min_m) && std::isfinite(s.z_max_m) &&
                      std::isfinite(s.spacing_m);
  if (!finite) throw std::invalid_argument("compensation table: workspace box is not finite");
  if (!(s.spacing_m > 0.0)) throw std::invalid_argument("compensation table: spacing must be > 0");
  if (!(s.r_min_m > 0.0 && s.r_max_m > s.r_min_m)) {
    throw std::invalid_argument("compensation table: need 0 < r_min < r_max");
  }
  if (!(s.z_max_m > s.z_min_m)) {
    throw std::invalid_argument("compensation table: need z_min < z_max");
  }
  if (!(s.phi_max_rad > s.phi_min_rad)) {
    throw std::invalid_argument("compensation table: need phi_min < phi_max");
  }
  const auto pick = [&](double axis_spacing) {
    if (!std::isfinite(axis_spacing) || axis_spacing < 0.0) {
      throw std::invalid_argument("compensation table: per-axis spacing must be >= 0");
    }
    return axis_spacing > 0.0 ? axis_spacing : s.spacing_m;
  };
  r = make_axis(s.r_min_m, s.r_max_m, pick(s.spacing_r_m));
  z = make_axis(s.z_min_m, s.z_max_m, pick(s.spacing_z_m));
  phi = make_axis(s.phi_min_rad, s.phi_max_rad, pick(s.spacing_phi_m) / s.r_max_m);
  // The ghost nodes must stay on one side of atan2's cut at ±π and off the column axis.
  if (phi.origin <= -std::numbers::pi ||
      phi.origin + (phi.count - 1) * phi.step >= std::numbers::pi) {
    throw std::invalid_argument(
        "compensation table: azimuth range plus one node spacing must stay inside (-180°, 180°)");
  }
  if (r.origin <= 0.0) {
    throw std::invalid_argument("compensation table: r_min must exceed the node spacing");
  }
  const double nodes = static_cast<double>(r.count) * phi.count * z.count;
  if (nodes * kComponents * sizeof(float) > static_cast<double>(kMaxPayloadBytes)) {
    throw std::invalid_argument("compensation table: spacing " + std::to_string(s.spacing_m) +
                                " m gives " + std::to_string(static_cast<long long>(nodes)) +
                                " nodes, more than the 16 MB limit; use a coarser spacing");
  }
}

Table Table::build(const GridSpec& spec, std::uint64_t geometry_hash, const NodeFunction& node,
                   unsigned threads) {
  Table t;
  t.spec_ = spec;
  t.geometry_hash_ = geometry_hash;
  make_axes(spec, t.axes_[0], t.axes_[1], t.axes_[2]);
  const GridAxis& ar = t.axes_[0];
  const GridAxis& ap = t.axes_[1];
  const GridAxis& az = t.axes_[2];
  t.set_inverse_steps();
  t.nodes_.assign(static_cast<std::size_t>(ar.count) * ap.count * az.count * kComponents, 0.0F);

  if (threads == 0) threads = std::max(1U, std::thread::hardware_concurrency());
  std::atomic<std::uint32_t> next_slice{0};
  std::atomic<bool> failed{false};
  std::exception_ptr first_error;
  std::mutex error_mutex;

  auto work = [&]() {
    for (;;) {
      const std::uint32_t ip = next_slice.fetch_add(1);
      if (ip >= ap.count || failed.load()) return;
      const double phi = ap.origin + ip * ap.step;
      const double c = std::cos(phi);
      const double s = std::sin(phi);
      try {
        for (std::uint32_t ir = 0; ir < ar.count; ++ir) {
          const double r = ar.origin + ir * ar.step;
          for (std::uint32_t iz = 0; iz < az.count; ++iz) {
            const Eigen::Vector3d x(r * c, r * s, az.origin + iz * az.step);
            const Eigen::Vector3d v = node(x);
            if (!(v.cwiseAbs().maxCoeff() <= std::numeric_limits<float>::max())) {  // also NaN
              throw std::invalid_argument(
                  "compensation table: the correction at a node is not "
                  "finite or does not fit a float");
            }
            float* out = t.nodes_.data() + kComponents * t.index(ir, ip, iz);
            out[0] = static_cast<float>(v.x());
            out[1] = static_cast<float>(v.y());
            out[2] = static_cast<float>(v.z());
          }
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!first_error) first_error = std::current_exception();
        failed.store(true);
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned i = 1; i < threads; ++i) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  if (first_error) std::rethrow_exception(first_error);
  return t;
}

void Table::set_inverse_steps() noexcept {
  for (int i = 0; i < 3; ++i) inv_step_[i] = 1.0 / axes_[i].step;
}

Eigen::Vector3d Table::node_position(std::uint32_t ir, std::uint32_t iphi,
                                     std::uint32_t iz) const noexcept {
  const double r = axes_[0].origin + ir * axes_[0].step;
  const double phi = axes_[1].origin + iphi * axes_[1].step;
  return {r * std::cos(phi), r * std::sin(phi), axes_[2].origin + iz * axes_[2].step};
}

Eigen::Vector3d Table::node_value(std::uint32_t ir, std::uint32_t iphi,
                                  std::uint32_t iz) const noexcept {
  const float* p = nodes_.data() + kComponents * index(ir, iphi, iz);
  return {p[0], p[1], p[2]};
}

LookupResult Table::lookup(const Eigen::Vector3d& tcp_m, Eigen::Vector3d& value) const noexcept {
  value.setZero();
  if (nodes_.empty()) return LookupResult::kOutside;
  const double r = std::sqrt(tcp_m.x() * tcp_m.x() + tcp_m.y() * tcp_m.y());
  const double phi = kin::fast_atan2(tcp_m.y(), tcp_m.x());
  std::uint32_t cr = 0;
  std::uint32_t cp = 0;
  std::uint32_t cz = 0;
  double tr = 0.0;
  double tp = 0.0;
  double tz = 0.0;
  if (!locate(axes_[0], inv_step_[0], r, cr, tr) || !locate(axes_[1], inv_step_[1], phi, cp, tp) ||
      !locate(axes_[2], inv_step_[2], tcp_m.z(), cz, tz)) {
    return LookupResult::kOutside;
  }
  double wr[4];
  double wp[4];
  double wz[4];
  catmull_rom_weights(tr, wr);
  catmull_rom_weights(tp, wp);
  catmull_rom_weights(tz, wz);
  // The 16 (phi, r) rows of the stencil, each 4 z nodes x 3 values = 12 contiguous floats
  // (z fastest, then r, then phi), held as three 4-float vectors. Per phi slice, sum its 4 rows
  // weighted by wr; then sum the slices weighted by wp (4 short independent chains instead of
  // one of 16), then weight the 12-value row along z in double. Float arithmetic here adds a few
  // float ulps of a correction (~1e-9 rad, ~2 nm at the TCP; the table tests bound it).
  using Row4 = Eigen::Array4f;
  const std::size_t stride_r = std::size_t{kComponents} * axes_[2].count;
  const std::size_t stride_p = stride_r * axes_[0].count;
  const float* base = nodes_.data() + kComponents * index(cr - 1, cp - 1, cz - 1);
  const float fr[4] = {static_cast<float>(wr[0]), static_cast<float>(wr[1]),
                       static_cast<float>(wr[2]), static_cast<float>(wr[3])};
  Row4 acc0 = Row4::Zero();
  Row4 acc1 = Row4::Zero();
  Row4 acc2 = Row4::Zero();
  for (int a = 0; a < 4; ++a) {
    const float* p = base + a * stride_p;
    const float* q = p + stride_r;
    const float* u = q + stride_r;
    const float* v = u + stride_r;
    using M = Eigen::Map<const Row4>;
    const Row4 s0 = fr[0] * M(p) + fr[1] * M(q) + fr[2] * M(u) + fr[3] * M(v);
    const Row4 s1 = fr[0] * M(p + 4) + fr[1] * M(q + 4) + fr[2] * M(u + 4) + fr[3] * M(v + 4);
    const Row4 s2 = fr[0] * M(p + 8) + fr[1] * M(q + 8) + fr[2] * M(u + 8) + fr[3] * M(v + 8);
    const auto w = static_cast<float>(wp[a]);
    acc0 += w * s0;
    acc1 += w * s1;
    acc2 += w * s2;
  }
  // acc0 = (n0.x n0.y n0.z n1.x), acc1 = (n1.y n1.z n2.x n2.y), acc2 = (n2.z n3.x n3.y n3.z)
  value = Eigen::Vector3d(wz[0] * acc0[0] + wz[1] * acc0[3] + wz[2] * acc1[2] + wz[3] * acc2[1],
                          wz[0] * acc0[1] + wz[1] * acc1[0] + wz[2] * acc1[3] + wz[3] * acc2[2],
                          wz[0] * acc0[2] + wz[1] * acc1[1] + wz[2] * acc2[0] + wz[3] * acc2[3]);
  return LookupResult::kOk;
}

void Table::save(const std::string& path) const {
  if (nodes_.empty()) throw std::runtime_error(path + ": refusing to write an empty table");
  Writer w;
  w.put_raw(kMagic, sizeof kMagic);
  w.put(kFormatVersion);
  w.put(static_cast<std::uint32_t>(kHeaderBytes));
  w.put(geometry_hash_);
  for (const GridAxis& a : axes_) {
    w.put(a.origin);
    w.put(a.step);
    w.put(a.count);
    w.put(std::uint32_t{0});
  }
  w.put(spec_.r_min_m);
  w.put(spec_.r_max_m);
  w.put(spec_.phi_min_rad);
  w.put(spec_.phi_max_rad);
  w.put(spec_.z_min_m);
  w.put(spec_.z_max_m);
  w.put(spec_.spacing_m);
  w.put(spec_.spacing_r_m);
  w.put(spec_.spacing_phi_m);
  w.put(spec_.spacing_z_m);
  w.put(kComponents);
  w.put(kValueFloat32);
  w.put(static_cast<std::uint64_t>(payload_bytes()));
  w.put_raw(nodes_.data(), payload_bytes());
  const std::uint64_t sum = kin::fnv1a64(w.bytes().data(), w.bytes().size());
  w.put(sum);

  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error(path + ": cannot open for writing");
  out.write(w.bytes().data(), static_cast<std::streamsize>(w.bytes().size()));
  out.close();
  if (!out) throw std::runtime_error(path + ": write failed (disk full?)");
}

namespace {

constexpr const char* kRebuild = "; rebuild it with 'tau-calib table'";

// What a table file's header holds after the magic, the version and the header size.
struct FileHeader {
  std::uint64_t geometry_hash = 0;
  GridAxis axes[3]{};  // r, phi, z
  GridSpec spec{};
  std::uint32_t components = 0;
  std::uint32_t value_type = 0;
  std::uint64_t payload = 0;  // bytes
};

std::vector<char> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open compensation table");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The magic, the size of a header, the version and the header size; then the header's fields.
FileHeader read_header(const std::string& path, const std::vector<char>& bytes) {
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) {
    throw std::runtime_error(path + ": not a TAU compensation table (bad magic)");
  }
  if (bytes.size() < kHeaderBytes + kChecksumBytes) {
    throw std::runtime_error(path + ": truncated: " + std::to_string(bytes.size()) +
                             " bytes is shorter than the header" + kRebuild);
  }
  Reader r(bytes, sizeof kMagic);
  const auto version = r.get<std::uint32_t>();
  if (version != Table::kFormatVersion) {
    throw std::runtime_error(path + ": table format version " + std::to_string(version) +
                             " is not supported (this build reads version " +
                             std::to_string(Table::kFormatVersion) + ")" + kRebuild);
  }
  const auto header_bytes = r.get<std::uint32_t>();
  if (header_bytes != kHeaderBytes) {
    throw std::runtime_error(path + ": corrupt header (header size " +
                             std::to_string(header_bytes) + ")" + kRebuild);
  }
  FileHeader h;
  h.geometry_hash = r.get<std::uint64_t>();
  for (GridAxis& a : h.axes) {
    a.origin = r.get<double>();
    a.step = r.get<double>();
    a.count = r.get<std::uint32_t>();
    (void)r.get<std::uint32_t>();
  }
  // The box and the spacings, in file order.
  for (double* v : {&h.spec.r_min_m, &h.spec.r_max_m, &h.spec.phi_min_rad, &h.spec.phi_max_rad,
                    &h.spec.z_min_m, &h.spec.z_max_m, &h.spec.spacing_m, &h.spec.spacing_r_m,
                    &h.spec.spacing_phi_m, &h.spec.spacing_z_m}) {
    *v = r.get<double>();
  }
  h.components = r.get<std::uint32_t>();
  h.value_type = r.get<std::uint32_t>();
  h.payload = r.get<std::uint64_t>();
  return h;
}

// The file is as long as the header announces, and its checksum holds.
void check_size_and_checksum(const std::string& path, const std::vector<char>& bytes,
                             std::uint64_t payload) {
  const std::size_t expected_size = kHeaderBytes + payload + kChecksumBytes;
  if (payload > kMaxPayloadBytes || bytes.size() < expected_size) {
    throw std::runtime_error(path + ": truncated: " + std::to_string(bytes.size()) +
                             " bytes, the header announces " + std::to_string(expected_size) +
                             kRebuild);
  }
  if (bytes.size() > expected_size) {
    throw std::runtime_error(path + ": " + std::to_string(bytes.size() - expected_size) +
                             " unexpected bytes after the table" + kRebuild);
  }
  std::uint64_t stored_sum = 0;
  std::memcpy(&stored_sum, bytes.data() + kHeaderBytes + payload, sizeof stored_sum);
  if (kin::fnv1a64(bytes.data(), kHeaderBytes + payload) != stored_sum) {
    throw std::runtime_error(path + ": checksum mismatch, the file is corrupt" + kRebuild);
  }
}

// The checksum holds: the header is what we wrote, but check it is one we can use. The axes in
// the file are redundant with the box and spacing: they must be the ones make_axes() gives
// (the lookup uses them), else the table would be read on a shifted grid. Sets `axes` to
// those and returns the number of nodes.
std::size_t check_grid(const std::string& path, const FileHeader& h, GridAxis (&axes)[3]) {
  GridAxis ar;
  GridAxis ap;
  GridAxis az;
  try {
    Table::make_axes(h.spec, ar, ap, az);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": invalid grid: " + e.what());
  }
  const auto same_axis = [](const GridAxis& want, const GridAxis& got) {
    return want.count == got.count && std::abs(got.origin - want.origin) <= 1e-9 * want.step &&
           std::abs(got.step - want.step) <= 1e-9 * want.step;
  };
  const bool same =
      same_axis(ar, h.axes[0]) && same_axis(ap, h.axes[1]) && same_axis(az, h.axes[2]);
  const std::size_t nodes =
      static_cast<std::size_t>(h.axes[0].count) * h.axes[1].count * h.axes[2].count;
  if (!same || h.components != kComponents || h.value_type != kValueFloat32 ||
      h.payload != nodes * kComponents * sizeof(float)) {
    throw std::runtime_error(path + ": header and payload disagree" + kRebuild);
  }
  axes[0] = ar;
  axes[1] = ap;
  axes[2] = az;
  return nodes;
}

// A NaN or infinite correction would reach the drives as a setpoint: refuse the table.
void check_finite(const std::string& path, const std::vector<float>& nodes) {
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (!std::isfinite(nodes[i])) {
      throw std::runtime_error(path + ": node value at byte offset " +
                               std::to_string(kHeaderBytes + i * sizeof(float)) + " is not finite" +
                               kRebuild);
    }
  }
}

}  // namespace

Table Table::load(const std::string& path) {
  const std::vector<char> bytes = read_file(path);
  const FileHeader header = read_header(path, bytes);
  check_size_and_checksum(path, bytes, header.payload);
  Table t;
  t.geometry_hash_ = header.geometry_hash;
  t.spec_ = header.spec;
  const std::size_t nodes = check_grid(path, header, t.axes_);
  t.set_inverse_steps();
  t.nodes_.resize(nodes * kComponents);
  std::memcpy(t.nodes_.data(), bytes.data() + kHeaderBytes, header.payload);
  check_finite(path, t.nodes_);
  return t;
}

Table Table::load(const std::string& path, std::uint64_t expected_geometry_hash) {
  Table t = load(path);
  if (t.geometry_hash_ != expected_geometry_hash) {
    throw std::runtime_error(path + ": built for geometry " + fmt_hash(t.geometry_hash_) +
                             ", but the geometry in use is " + fmt_hash(expected_geometry_hash) +
                             "; rebuild the table for this geometry with 'tau-calib table'");
  }
  return t;
}

}  // namespace tau::comp
