// tau-calib analyze --frame tracker and reframe: what a tracker's frame absorbs, and a geometry
// in the base frame a tracker calibration defines.
#include <Eigen/Geometry>

#include <iostream>

#include "commands.hpp"

namespace tau::calib_tool {

// analyze --frame tracker: the 63 parameters and the tracker's 6 frame columns.
int analyze_tracker(const Args& a, const kin::Geometry& g, int poses, std::uint64_t seed) {
  const calib::Identifiability r = calib::analyze_tracker_frame(g, poses, seed);
  std::vector<int> absorbed;
  (void)calib::identifiable_parameters(g, calib::MeasurementFrame::kTracker, &absorbed);
  const std::vector<double> sv(r.singular_values.data(), r.singular_values.data() + r.singular_values.size());
  if (a.json) {
    std::cout << "{\"geometry\":" << json_string(g.name) << ",\"poses\":" << poses
              << ",\"frame\":\"tracker\",\"rank\":" << r.rank
              << ",\"identifiable\":" << columns_json(r.identifiable)
              << ",\"redundant\":" << columns_json(r.redundant)
              << ",\"absorbed_by_frame\":" << names_json(absorbed)
              << ",\"singular_values\":" << json_array(sv, json_number)
              << ",\"condition\":" << json_number(r.condition) << "}\n";
    return 0;
  }
  std::cout << "geometry " << g.name << " (design, errors ignored): " << poses << " spread poses (seed " << seed
            << "), positions in the tracker's frame, " << 3 * poses << " x " << kin::kNumParams + 6
            << " Jacobian (63 parameters + the tracker's x y z rx ry rz, always kept)\n"
            << "rank " << r.rank << " of " << kin::kNumParams + 6 << "\n"
            << "identifiable " << r.identifiable.size() << " (" << r.identifiable.size() - 6
            << " parameters + 6 frame), condition " << fmt(r.condition, 4) << "\n"
            << "redundant " << r.redundant.size() << " (in order of removal): " << columns_text(r.redundant) << "\n"
            << "absorbed by the tracker frame (identifiable in the base frame, not here): "
            << names_text(absorbed) << "\n"
            << "identifiable: " << columns_text(r.identifiable) << "\n"
            << "singular values:";
  for (double x : sv) std::cout << " " << fmt(x);
  std::cout << "\n";
  return 0;
}

int cmd_reframe(const Args& a) {
  if (!a.has("--geometry")) throw UsageError("reframe: --geometry is required");
  const kin::Geometry g = load_geometry(a);
  const calib::RigidTransform from = calib::from_pose6(calib::read_pose6_csv(a.required("--from")));
  const calib::RigidTransform to = calib::from_pose6(calib::read_pose6_csv(a.required("--to")));
  const std::string out = a.required("--out");
  // A point x in G's frame is from⁻¹·x in the tracker's, and to·from⁻¹·x in the new frame.
  const calib::RigidTransform T = to * from.inverse();
  const kin::Geometry moved = calib::transform_geometry(g, T);
  const calib::FramePose6 d = calib::to_pose6(T);
  write_atomically(out, [&](const std::string& tmp) {
    kin::save_geometry(moved, tmp, "tau-calib reframe of " + a.str("--geometry") + ": the same robot in the base frame of " +
                                       a.str("--to"));
  });
  if (a.json) {
    std::cout << "{\"out\":" << json_string(out) << ",\"transform\":"
              << json_array(std::vector<double>(d.data(), d.data() + 6), json_number) << "}\n";
  } else {
    std::cout << "moved " << g.name << " by " << fmt(T.p.norm() * 1e6) << " um and "
              << fmt(Eigen::AngleAxisd(T.R).angle() * kArcsecPerRad) << " arcsec; wrote " << out << "\n";
  }
  return 0;
}

}  // namespace tau::calib_tool
