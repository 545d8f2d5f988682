// tau-calib verify --measurements: the held-out check of a calibration (issue 29).
#include <fstream>
#include <iostream>
#include <optional>

#include "commands.hpp"
#include "plots.hpp"
#include "tau/calib/verify.hpp"
#include "tau/comp/compensation.hpp"

namespace tau::calib_tool {

int cmd_verify_heldout(const Args& a) {
  if (!a.has("--geometry")) throw UsageError("verify --measurements: --geometry CALIBRATED.toml is required");
  for (const char* o : {"--points", "--seed"}) {
    if (a.has(o)) throw UsageError(std::string("verify --measurements: ") + o + " is for the table check");
  }
  const kin::Geometry g = load_geometry(a);
  const std::string in = a.str("--measurements");
  const std::vector<calib::Measurement> m = calib::read_measurements_csv(in);
  calib::RigidTransform tracker;
  if (a.has("--tracker")) tracker = calib::from_pose6(calib::read_pose6_csv(a.str("--tracker")));
  std::optional<comp::Table> table;
  if (a.has("--table")) table = comp::load_table(a.str("--table"), g);
  const calib::HeldOutCheck c =
      naming_file(in, [&] { return calib::verify_heldout(g, m, tracker, table ? &*table : nullptr); });
  constexpr int kBins = 20;
  const double top = c.residual.max_m > 0.0 ? c.residual.max_m : 1e-6;
  const std::vector<int> hist = calib::histogram(c.residual_m, kBins, top * (1.0 + 1e-9));
  if (a.has("--histogram-out")) {
    write_atomically(a.str("--histogram-out"), [&](const std::string& tmp) {
      std::ofstream o(tmp);
      o << "bin_low_um,bin_high_um,poses\n";
      for (int i = 0; i < kBins; ++i) {
        o << top * 1e6 * i / kBins << ',' << top * 1e6 * (i + 1) / kBins << ',' << hist[static_cast<std::size_t>(i)] << '\n';
      }
      o.close();
      if (!o) throw std::runtime_error(a.str("--histogram-out") + ": write failed");
    });
  }
  if (a.has("--plot")) {
    const std::string png = a.str("--plot");
    write_atomically(png, [&](const std::string& tmp) {
      plot_histogram(tmp, c.residual_m, g.name + ": held-out residuals at " + std::to_string(m.size()) + " poses");
    });
  }
  if (a.json) {
    std::cout << "{\"measurements\":" << json_string(in) << ",\"poses\":" << m.size()
              << ",\"frame\":" << json_string(a.has("--tracker") ? "tracker" : "base")
              << ",\"rms_m\":" << json_number(c.residual.rms_m) << ",\"max_m\":" << json_number(c.residual.max_m)
              << ",\"histogram\":{\"bin_width_m\":" << json_number(top / kBins)
              << ",\"counts\":" << json_array(hist, [](int n) { return std::to_string(n); }) << "}";
    if (table) {
      std::cout << ",\"table\":{\"rms_m\":" << json_number(c.table.rms_m)
                << ",\"max_m\":" << json_number(c.table.max_m) << "}";
    }
    std::cout << "}\n";
    return 0;
  }
  std::cout << "held-out check of " << a.str("--geometry") << " on " << m.size() << " poses of " << in << " ("
            << (a.has("--tracker") ? "tracker" : "base") << " frame): residual |model - measured| RMS "
            << fmt_param(0, c.residual.rms_m) << ", max " << fmt_param(0, c.residual.max_m)
            << " (includes the tracker's noise)\n";
  if (table) {
    std::cout << "with the table: where it sends the robot for each measured TCP, RMS " << fmt_param(0, c.table.rms_m)
              << ", max " << fmt_param(0, c.table.max_m) << "\n";
  }
  std::cout << "histogram (um: poses):";
  for (int i = 0; i < kBins; ++i) {
    if (hist[static_cast<std::size_t>(i)] > 0) std::cout << " " << fmt(top * 1e6 * (i + 0.5) / kBins) << ":" << hist[static_cast<std::size_t>(i)];
  }
  std::cout << "\n";
  if (a.has("--histogram-out")) std::cout << "wrote " << a.str("--histogram-out") << "\n";
  if (a.has("--plot")) std::cout << "wrote " << a.str("--plot") << "\n";
  return 0;
}

}  // namespace tau::calib_tool
