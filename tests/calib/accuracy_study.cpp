// The accuracy measurement of issue 29 (not a unit test: it takes minutes). For each seed, a
// hidden real robot (all 63 parameters in error, normal 0.2 mm / 0.2 mrad) is measured with
// 10 µm tracker noise at (a) N random spread poses, (b) N chosen poses, (c) fewer chosen poses,
// optionally in a tracker's frame, identified, and judged by the compensated TCP error of the
// identified model on random workspace points (exact inverse of the model commanded to the
// real robot).
//   calib_accuracy_study [--seeds 10] [--points 1000] [--count 60] [--small 35]
//                        [--index o1|o3|o4|pv] [--tracker x,y,z,rx,ry,rz] [--prior SIGMA]
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "tau/calib/calibration.hpp"
#include "tau/calib/frame.hpp"
#include "tau/calib/pose_selection.hpp"
#include "tau/calib/verify.hpp"
#include "tau/kin/kinematics.hpp"

namespace {

namespace calib = tau::calib;
namespace kin = tau::kin;

struct Result {
  calib::ErrorStats error;
  calib::ErrorStats predicted;
};

Result run(const kin::Geometry& truth, const std::vector<kin::Vec3>& poses, std::uint64_t seed,
           const std::vector<kin::Vec3>& targets, const calib::RigidTransform* tracker,
           const std::vector<int>& parameters, double prior_sigma) {
  const std::vector<calib::Measurement> m = calib::simulate_measurements_at(truth, poses, 10e-6, seed, tracker);
  calib::IdentifyOptions opt;
  opt.prior_sigma = prior_sigma;
  opt.frame = tracker ? calib::MeasurementFrame::kTracker : calib::MeasurementFrame::kBase;
  const calib::Identification id = calib::identify(truth, m, opt);
  // With a tracker the identified model lives in its own base frame; the real robot seen from
  // there (the frame the tracker defines) is T_est·T_true⁻¹ of the truth.
  const kin::Geometry real =
      tracker ? calib::transform_geometry(truth, id.tracker * tracker->inverse()) : truth;
  Result r;
  r.error = calib::error_stats(calib::compensated_errors(id.calibrated, real, targets));
  r.predicted = calib::error_stats(calib::predicted_errors(truth, poses, parameters, targets, 10e-6, prior_sigma));
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    int seeds = 10;
    int points = 1000;
    int count = 60;
    int small = 35;
    std::string index = "o1";
    std::string tracker_text;
    double prior = 1e-3;
    for (int i = 1; i + 1 < argc; i += 2) {
      const std::string k = argv[i];
      const std::string v = argv[i + 1];
      if (k == "--seeds") seeds = std::stoi(v);
      else if (k == "--points") points = std::stoi(v);
      else if (k == "--count") count = std::stoi(v);
      else if (k == "--small") small = std::stoi(v);
      else if (k == "--index") index = v;
      else if (k == "--tracker") tracker_text = v;
      else if (k == "--prior") prior = std::stod(v);
      else throw std::invalid_argument("unknown option " + k);
    }
    const kin::Geometry& design = kin::reference_geometry();
    calib::PoseSelectionOptions sel_opt;
    sel_opt.index = calib::parse_observability_index(index);
    sel_opt.prior_sigma = prior;
    const calib::PoseSelection chosen = calib::select_poses(design, count, sel_opt);
    const calib::PoseSelection fewer = calib::select_poses(design, small, sel_opt);
    calib::RigidTransform tracker_pose;
    const bool tracker = !tracker_text.empty();
    if (tracker) tracker_pose = calib::from_pose6(calib::parse_pose6(tracker_text, "--tracker"));
    std::printf("# %d seeds, %d random workspace points each, 10 um noise per coordinate, errors 0.2 mm / 0.2 mrad, "
                "%s frame, identify's prior sigma %g m|rad\n", seeds, points, tracker ? "tracker" : "base", prior);
    std::printf("# chosen by %s (seed 1): %d poses O1 %.4g O3 %.3g O4 %.3g cond %.3g; %d poses O1 %.4g O3 %.3g O4 %.3g cond %.3g\n",
                index.c_str(), count, chosen.chosen.o1, chosen.chosen.o3, chosen.chosen.o4, chosen.chosen.condition,
                small, fewer.chosen.o1, fewer.chosen.o3, fewer.chosen.o4, fewer.chosen.condition);
    std::printf("# seed | random %d: RMS max (pred RMS) | chosen %d: RMS max (pred RMS) | chosen %d: RMS max (pred RMS)  [um]\n",
                count, count, small);
    double worst_rms[3] = {0, 0, 0};
    double worst_max[3] = {0, 0, 0};
    double sum_rms[3] = {0, 0, 0};
    for (int s = 1; s <= seeds; ++s) {
      kin::Geometry truth = design;
      calib::randomize_errors(truth, 0.2e-3, 0.2e-3, static_cast<std::uint64_t>(s));
      const std::vector<kin::Vec3> targets = calib::random_workspace_points(design, points, 1000 + static_cast<std::uint64_t>(s));
      const std::vector<kin::Vec3> spread = calib::spread_poses(design, count, static_cast<std::uint64_t>(s));
      const calib::RigidTransform* tp = tracker ? &tracker_pose : nullptr;
      const Result r[3] = {run(truth, spread, static_cast<std::uint64_t>(s), targets, tp, chosen.parameters, prior),
                           run(truth, chosen.theta_rad, static_cast<std::uint64_t>(s), targets, tp, chosen.parameters, prior),
                           run(truth, fewer.theta_rad, static_cast<std::uint64_t>(s), targets, tp, chosen.parameters, prior)};
      std::printf("%4d", s);
      for (int i = 0; i < 3; ++i) {
        std::printf(" | %6.2f %6.2f (%5.2f)", r[i].error.rms_m * 1e6, r[i].error.max_m * 1e6, r[i].predicted.rms_m * 1e6);
        worst_rms[i] = std::max(worst_rms[i], r[i].error.rms_m);
        worst_max[i] = std::max(worst_max[i], r[i].error.max_m);
        sum_rms[i] += r[i].error.rms_m;
      }
      std::printf("\n");
      std::fflush(stdout);
    }
    std::printf("mean RMS | %6.2f        | %6.2f        | %6.2f\n", sum_rms[0] / seeds * 1e6, sum_rms[1] / seeds * 1e6,
                sum_rms[2] / seeds * 1e6);
    std::printf("worst    | %6.2f %6.2f | %6.2f %6.2f | %6.2f %6.2f\n", worst_rms[0] * 1e6, worst_max[0] * 1e6,
                worst_rms[1] * 1e6, worst_max[1] * 1e6, worst_rms[2] * 1e6, worst_max[2] * 1e6);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "calib_accuracy_study: %s\n", e.what());
    return 1;
  }
}
