// tau-calib poses: calibration poses chosen for observability (issue 29).
#include <iomanip>
#include <iostream>

#include "commands.hpp"
#include "tau/calib/pose_selection.hpp"
#include "tau/calib/verify.hpp"

namespace tau::calib_tool {

int cmd_poses(const Args& a) {
  const kin::Geometry g = design_of(a);
  const int count = static_cast<int>(parse_int("--count", a.required("--count"), 1, 100000));
  const std::string out = a.required("--out");
  calib::PoseSelectionOptions opt;
  try {
    opt.index = calib::parse_observability_index(a.str("--index", "o1"));
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  opt.seed = static_cast<std::uint64_t>(parse_int("--seed", a.str("--seed", "1"), 0, 1L << 62));
  opt.candidates = static_cast<int>(parse_int("--candidates", a.str("--candidates", "1500"), 1, 1000000));
  const calib::PoseSelection sel = [&] {
    try {
      return calib::select_poses(g, count, opt);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("poses: ") + e.what());
    }
  }();
  // The comparison: as many spread poses (what simulate --poses draws), same seed.
  const std::vector<kin::Vec3> spread = calib::spread_poses(g, count, opt.seed);
  Eigen::MatrixXd Js = calib::identification_jacobian(g, spread);
  Eigen::MatrixXd Jr(Js.rows(), static_cast<Eigen::Index>(sel.parameters.size()));
  for (std::size_t i = 0; i < sel.parameters.size(); ++i) Jr.col(static_cast<Eigen::Index>(i)) = Js.col(sel.parameters[i]);
  const calib::Observability rnd = calib::observability(Jr);
  const std::vector<kin::Vec3> targets = calib::random_workspace_points(g, 1000, opt.seed + 1000);
  const calib::ErrorStats pc = calib::error_stats(calib::predicted_errors(g, sel.theta_rad, sel.parameters, targets));
  const calib::ErrorStats pr = calib::error_stats(calib::predicted_errors(g, spread, sel.parameters, targets));
  write_atomically(out, [&](const std::string& tmp) { calib::write_poses_csv(tmp, sel.theta_rad); });
  const auto js = [](const calib::Observability& o, const calib::ErrorStats& p) {
    return "{\"o1\":" + json_number(o.o1) + ",\"o3\":" + json_number(o.o3) + ",\"o4\":" + json_number(o.o4) +
           ",\"condition\":" + json_number(o.condition) + ",\"predicted_rms_m\":" + json_number(p.rms_m) +
           ",\"predicted_max_m\":" + json_number(p.max_m) + "}";
  };
  if (a.json) {
    std::cout << "{\"out\":" << json_string(out) << ",\"count\":" << count << ",\"index\":"
              << json_string(calib::to_string(opt.index)) << ",\"seed\":" << opt.seed
              << ",\"candidates\":" << sel.candidates << ",\"exchanges\":" << sel.exchanges
              << ",\"parameters\":" << sel.parameters.size() << ",\"chosen\":" << js(sel.chosen, pc)
              << ",\"spread\":" << js(rnd, pr) << "}\n";
    return 0;
  }
  std::cout << "chose " << count << " poses of " << g.name << " among " << sel.candidates
            << " candidates (seed " << opt.seed << ") maximising " << calib::to_string(opt.index) << " of the "
            << sel.parameters.size() << " identifiable parameters (" << sel.exchanges << " exchanges)\n"
            << std::left << std::setw(22) << "" << std::setw(12) << "O1" << std::setw(12) << "O3" << std::setw(12)
            << "O4" << std::setw(12) << "condition" << "predicted TCP error from 10 um noise, RMS / max\n";
  const auto row = [](const char* name, const calib::Observability& o, const calib::ErrorStats& p) {
    std::cout << std::left << std::setw(22) << name << std::setw(12) << fmt(o.o1) << std::setw(12) << fmt(o.o3)
              << std::setw(12) << fmt(o.o4) << std::setw(12) << fmt(o.condition) << fmt(p.rms_m * 1e6) << " / "
              << fmt(p.max_m * 1e6) << " um\n";
  };
  row("  chosen", sel.chosen, pc);
  row("  spread (random)", rnd, pr);
  std::cout << "wrote " << out << "\n";
  return 0;
}

}  // namespace tau::calib_tool
