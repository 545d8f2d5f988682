// tau-calib: identifiability, error budget, simulated tracker data, identification and the
// compensation table of a TAU robot (issue 4; paper §5–6, design note §6–7). The commands of
// issue 29 (poses, verify --measurements, the tracker frame) live in their own files
// (commands.hpp); the helpers they share in common.hpp.#include <chrono>
#include <exception>
#include <iomanip>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"
#include "common.hpp"
#include "plots.hpp"
#include "tau/calib/calibration.hpp"
#include "tau/calib/pose_selection.hpp"
#include "tau/calib/verify.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/kinematics.hpp"

namespace {

using namespace tau;
using namespace tau::calib_tool;

constexpr const char* kUsage = R"(usage: tau-calib COMMAND [OPTIONS]

Calibration and compensation of a TAU robot (SI units: metres, radians).

commands:
  analyze  [--poses N] [--seed S] [--measure position|pose] [--condition-limit C]
           [--frame base|tracker]
           SVD of the identification Jacobian stacked over N spread poses: rank, singular
           values, the redundant parameters (removed one at a time by the dominant entry of the
           last right singular vector) and the condition of the identifiable rest. Evaluated
           at the design (errors ignored), like budget. --frame tracker appends the tracker's
           6 frame columns (always kept) and names the parameters the frame absorbs.
  poses    --count N --out POSES.csv [--index o1|o3|o4|pv] [--seed S] [--candidates C]
           chooses N calibration poses among C random workspace candidates (away from the
           joint limits and singular configurations): greedy on the information of the
           identifiable parameters, then exchange maximising the index (default o1; pv
           minimises the predicted TCP error over the workspace instead); writes CSV
           theta1,theta2,theta3 and prints the indices, the condition and the predicted TCP
           error from 10 um noise against N spread poses.
  budget   --accuracy METRES [--poses N] [--seed S]
           error budget (paper eq. 12, Table 3): per identifiable parameter the tolerance that
           keeps the TCP within the accuracy over the workspace, alone and all at once (RSS).
  simulate (--poses N | --poses-file POSES.csv) --noise METRES --seed S --out FILE.csv
           [--truth-out REAL.toml] [--tracker-pose x,y,z,rx,ry,rz]
           synthetic laser-tracker data of the real robot (design + errors), CSV
           theta1,theta2,theta3,x,y,z (noise: standard deviation per coordinate), at N spread
           poses or at the poses of the file; --tracker-pose gives the TCPs in the frame of a
           tracker at that pose in the base frame (m; rad, R = Rz(rz)·Ry(ry)·Rx(rx));
           --truth-out also writes that real robot's geometry (to judge a calibration by).
  identify --measurements FILE.csv --out CALIBRATED.toml [--max-condition C]
           [--frame base|tracker] [--tracker-out TRACKER.csv]
           Levenberg-Marquardt on the identifiable parameters from zero errors; writes the
           design with the estimated errors; prints residuals and estimates with std devs.
           --frame tracker: the TCPs are in the tracker's frame; its pose is estimated too
           (written by --tracker-out as x,y,z,rx,ry,rz).
  table    --out FILE [--spacing METRES] [--threads N]
           precomputed exact joint corrections (full-model Newton) over the workspace of the
           geometry (use the calibrated one), tricubic interpolation in the loop. --spacing is
           the node distance along the azimuth (default 0.025); the radius uses 0.3x and z
           0.4x of it, where the correction field curves most.
  verify   --table FILE [--points N] [--seed S] [--plot FILE.png]
           TCP error on random workspace points against the exact solution: (a) no
           compensation, (b) the paper's first-order Jacobian correction, (c) the table.
  verify   --measurements HELDOUT.csv --geometry CALIBRATED.toml [--tracker TRACKER.csv]
           [--table FILE] [--plot HIST.png] [--histogram-out HIST.csv]
           held-out check: residuals of the calibrated model at measured poses not used for
           the identification (RMS, max, histogram); with --table also where the table sends
           the robot for each measured TCP.

  reframe  --geometry G.toml --from TRACKER_A.csv --to TRACKER_B.csv --out G2.toml
           the same robot described in another base frame: G is given in a base frame in
           which a tracker stands at pose A; G2 in the one in which that tracker stands at B
           (e.g. B as identify --frame tracker estimated it: the frame the calibration
           defines). Only arm positions, tilts and drive offsets change; the TCP moves rigidly.

common options:
  --geometry FILE        geometry TOML (default: the embedded tau-ref-1)
  --add NAME=DELTA       add DELTA [m or rad] to the error of parameter NAME (repeatable)
  --random-errors SIGMA  put all 63 parameters in error, normal with SIGMA [m for lengths,
                         rad for angles], e.g. 0.0005 for 0.5 mm / 0.5 mrad
  --error-seed S         seed of --random-errors (default 1)
  --json                 machine-readable output on stdout
  --help                 this text
)";

/// The options, each allowed with its commands; values are kept as text for the command.
cli::Parser make_parser(Args& a) {
  cli::Parser p("tau-calib");
  p.set_help(kUsage);
  p.command("analyze", "", 0, "identifiability")
      .command("budget", "", 0, "error budget")
      .command("simulate", "", 0, "synthetic tracker data")
      .command("identify", "", 0, "identification")
      .command("poses", "", 0, "pose selection")
      .command("reframe", "", 0, "a geometry in another base frame")
      .command("table", "", 0, "compensation table")
      .command("verify", "", 0, "verification of a table");
  const auto value = [&](const char* name, const char* value_name,
                         std::vector<std::string> commands) {
    cli::Option& o = p.option(name, value_name,
                              [&a, name](std::string_view v) { a.values[name] = std::string(v); });
    if (!commands.empty()) o.only_for(std::move(commands));
  };
  value("--geometry", "FILE", {});
  value("--random-errors", "SIGMA", {});
  value("--error-seed", "S", {});
  p.option("--add", "NAME=DELTA", [&a](std::string_view v) { a.adds.emplace_back(v); })
      .repeatable();
  p.flag("--json", a.json);
  value("--poses", "N", {"analyze", "budget", "simulate"});
  value("--seed", "S", {"analyze", "budget", "simulate", "verify", "poses"});
  value("--count", "N", {"poses"});
  value("--index", "o1|o3|o4|pv", {"poses"});
  value("--candidates", "C", {"poses"});
  value("--poses-file", "POSES.csv", {"simulate"});
  value("--tracker-pose", "x,y,z,rx,ry,rz", {"simulate"});
  value("--frame", "base|tracker", {"analyze", "identify"});
  value("--tracker-out", "TRACKER.csv", {"identify"});
  value("--tracker", "TRACKER.csv", {"verify"});
  value("--histogram-out", "HIST.csv", {"verify"});
  value("--from", "TRACKER_A.csv", {"reframe"});
  value("--to", "TRACKER_B.csv", {"reframe"});
  value("--measure", "KIND", {"analyze"});
  value("--condition-limit", "C", {"analyze"});
  value("--accuracy", "METRES", {"budget"});
  value("--noise", "METRES", {"simulate"});
  value("--out", "FILE", {"simulate", "identify", "table", "poses", "reframe"});
  value("--truth-out", "REAL.toml", {"simulate"});
  value("--measurements", "FILE", {"identify", "verify"});
  value("--max-condition", "C", {"identify"});
  value("--spacing", "METRES", {"table"});
  value("--threads", "N", {"table"});
  value("--table", "FILE", {"verify"});
  value("--points", "N", {"verify"});
  value("--plot", "FILE.png", {"verify"});
  return p;
}

int cmd_analyze(const Args& a) {
  const kin::Geometry g = design_of(a);
  const int poses = static_cast<int>(parse_int("--poses", a.str("--poses", "100"), 1, 100000));
  const auto seed = static_cast<std::uint64_t>(parse_int("--seed", a.str("--seed", "1"), 0, 1L << 62));
  const std::string measure = a.str("--measure", "position");
  if (measure != "position" && measure != "pose") {
    throw UsageError("--measure: expected position or pose, got '" + measure + "'");
  }
  calib::IdentifiabilityOptions opt;
  if (a.has("--condition-limit")) {
    opt.condition_limit = positive("--condition-limit", parse_double("--condition-limit", a.str("--condition-limit")));
  }
  const auto kind = measure == "pose" ? calib::MeasureKind::kPose : calib::MeasureKind::kPosition;
  if (frame_of(a) == calib::MeasurementFrame::kTracker) {
    if (kind == calib::MeasureKind::kPose) throw UsageError("--frame tracker: only with --measure position");
    return analyze_tracker(a, g, poses, seed);
  }
  const calib::Identifiability r = calib::analyze(g, poses, seed, kind, opt);
  const std::vector<double> sv(r.singular_values.data(), r.singular_values.data() + r.singular_values.size());
  if (a.json) {
    std::cout << "{\"geometry\":" << json_string(g.name) << ",\"poses\":" << poses
              << ",\"measure\":" << json_string(measure) << ",\"rank\":" << r.rank
              << ",\"identifiable\":" << names_json(r.identifiable)
              << ",\"redundant\":" << names_json(r.redundant)
              << ",\"singular_values\":" << json_array(sv, json_number)
              << ",\"condition\":" << json_number(r.condition) << "}\n";
    return 0;
  }
  const int rows = (kind == calib::MeasureKind::kPose ? 6 : 3) * poses;
  std::cout << "geometry " << g.name << " (design, errors ignored): " << poses << " spread poses (seed " << seed << "), "
            << measure << " measurements, " << rows << " x " << kin::kNumParams << " Jacobian\n"
            << "rank " << r.rank << " of " << kin::kNumParams << " (singular values below "
            << fmt(opt.rank_tolerance) << " x the largest count as zero)\n"
            << "identifiable " << r.identifiable.size() << ", condition " << fmt(r.condition, 4)
            << " (limit " << fmt(opt.condition_limit) << ")\n"
            << "redundant " << r.redundant.size() << " (in order of removal): "
            << names_text(r.redundant) << "\n"
            << "identifiable: " << names_text(r.identifiable) << "\n"
            << "singular values:";
  for (double s : sv) std::cout << " " << fmt(s);
  std::cout << "\n";
  return 0;
}

int cmd_budget(const Args& a) {
  const kin::Geometry g = design_of(a);
  const double accuracy = positive("--accuracy", parse_double("--accuracy", a.required("--accuracy")));
  const int poses = static_cast<int>(parse_int("--poses", a.str("--poses", "200"), 1, 100000));
  const auto seed = static_cast<std::uint64_t>(parse_int("--seed", a.str("--seed", "1"), 0, 1L << 62));
  const std::vector<kin::Vec3> thetas = calib::spread_poses(g, poses, seed);
  const Eigen::MatrixXd J = calib::identification_jacobian(g, thetas);
  const calib::Identifiability id = calib::analyze_identifiability(J);
  const std::vector<calib::BudgetEntry> budget = calib::error_budget(J, id.identifiable, accuracy);
  std::map<int, const calib::BudgetEntry*> by_param;
  for (const auto& e : budget) by_param[e.parameter] = &e;
  if (a.json) {
    std::cout << "{\"geometry\":" << json_string(g.name) << ",\"accuracy_m\":" << json_number(accuracy)
              << ",\"poses\":" << poses << ",\"parameters\":"
              << json_array(budget, [](const calib::BudgetEntry& e) {
                   return "{\"name\":" + json_string(kin::param_name(e.parameter)) +
                          ",\"unit\":" + json_string(unit_of(e.parameter)) +
                          ",\"tolerance\":" + json_number(e.alone) +
                          ",\"shared_tolerance\":" + json_number(e.shared) +
                          ",\"sensitivity\":" + json_number(e.worst_sensitivity) + "}";
                 })
              << ",\"redundant\":" << names_json(id.redundant) << "}\n";
    return 0;
  }
  std::cout << "error budget of " << g.name << " for a TCP accuracy of " << fmt_param(0, accuracy)
            << " over " << poses << " spread poses (eq. 12 per parameter; D = dependent, not identifiable)\n";
  std::cout << std::left << std::setw(5) << "No." << std::setw(12) << "Name" << std::setw(16)
            << "Budget (alone)" << "Budget (all at once, RSS)\n";
  for (int i = 0; i < kin::kNumParams; ++i) {
    std::cout << std::left << std::setw(5) << i + 1 << std::setw(12) << kin::param_name(i);
    const auto it = by_param.find(i);
    if (it == by_param.end()) {
      std::cout << "D\n";
    } else {
      std::cout << std::setw(16) << fmt_param(i, it->second->alone) << fmt_param(i, it->second->shared) << "\n";
    }
  }
  return 0;
}

int cmd_simulate(const Args& a) {
  const kin::Geometry g = load_geometry(a);
  if (a.has("--poses") == a.has("--poses-file")) {
    throw UsageError("simulate: give either --poses N or --poses-file POSES.csv");
  }
  const double noise = parse_double("--noise", a.required("--noise"));
  if (noise < 0.0) throw UsageError("--noise: must be >= 0");
  const auto seed = static_cast<std::uint64_t>(parse_int("--seed", a.required("--seed"), 0, 1L << 62));
  const std::string out = a.required("--out");
  std::optional<calib::RigidTransform> tracker;
  if (a.has("--tracker-pose")) {
    try {
      tracker = calib::from_pose6(calib::parse_pose6(a.str("--tracker-pose"), "--tracker-pose"));
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  std::vector<kin::Vec3> thetas;
  if (a.has("--poses-file")) {
    const std::string file = a.str("--poses-file");
    std::vector<int> lines;
    thetas = calib::read_poses_csv(file, &lines);
    // Every pose must be one the real robot reaches within its limits: name the first that is not.
    for (std::size_t k = 0; k < thetas.size(); ++k) {
      const int line = lines[k];
      if (!g.within_limits(thetas[k])) {
        throw std::runtime_error(file + ":" + std::to_string(line) + ": the pose is outside the joint limits");
      }
      if (kin::full_fk(g, thetas[k]).status != kin::Status::kOk) {
        throw std::runtime_error(file + ":" + std::to_string(line) + ": the robot cannot reach these joint angles");
      }
    }
  } else {
    const int poses = static_cast<int>(parse_int("--poses", a.required("--poses"), 1, 1000000));
    thetas = calib::spread_poses(g, poses, seed);
  }
  const std::vector<calib::Measurement> m =
      calib::simulate_measurements_at(g, thetas, noise, seed, tracker ? &*tracker : nullptr);
  write_atomically(out, [&](const std::string& tmp) { calib::write_measurements_csv(tmp, m); });
  if (a.has("--truth-out")) {
    write_atomically(a.str("--truth-out"), [&](const std::string& tmp) {
      kin::save_geometry(g, tmp, "the simulated real robot of tau-calib simulate (design + its errors)");
    });
  }
  const std::string frame = tracker ? "tracker" : "base";
  if (a.json) {
    std::cout << "{\"out\":" << json_string(out) << ",\"poses\":" << m.size()
              << ",\"noise_m\":" << json_number(noise) << ",\"seed\":" << seed
              << ",\"frame\":" << json_string(frame) << "}\n";
  } else {
    std::cout << "wrote " << m.size() << " poses of " << g.name << " (noise " << fmt_param(0, noise)
              << " per coordinate, seed " << seed << ", " << frame << " frame) to " << out << "\n";
  }
  return 0;
}

int cmd_identify(const Args& a) {
  const kin::Geometry g = load_geometry(a);
  const std::string in = a.required("--measurements");
  const std::string out = a.required("--out");
  calib::IdentifyOptions opt;
  if (a.has("--max-condition")) {
    opt.max_condition = positive("--max-condition", parse_double("--max-condition", a.str("--max-condition")));
  }
  opt.frame = frame_of(a);
  if (a.has("--tracker-out") && opt.frame != calib::MeasurementFrame::kTracker) {
    throw UsageError("--tracker-out: only with --frame tracker");
  }
  const std::vector<calib::Measurement> m = calib::read_measurements_csv(in);
  const calib::Identification id = naming_file(in, [&] { return calib::identify(g, m, opt); });
  kin::Geometry cal = id.calibrated;
  std::ostringstream comment;
  comment << "calibrated by tau-calib identify from " << in << " (" << m.size()
          << " poses, residual RMS " << fmt(id.rms_after_m * 1e6) << " um"
          << (opt.frame == calib::MeasurementFrame::kTracker ? ", tracker frame" : "") << ")";
  const calib::FramePose6 tp = calib::to_pose6(id.tracker);
  if (a.has("--tracker-out")) {
    write_atomically(a.str("--tracker-out"), [&](const std::string& tmp) { calib::write_pose6_csv(tmp, tp); });
  }
  write_atomically(out, [&](const std::string& tmp) { kin::save_geometry(cal, tmp, comment.str()); });
  if (a.json) {
    std::vector<int> idx(id.parameters.size());
    for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<int>(i);
    std::cout << "{\"out\":" << json_string(out) << ",\"poses\":" << m.size()
              << ",\"rms_before_m\":" << json_number(id.rms_before_m)
              << ",\"rms_after_m\":" << json_number(id.rms_after_m)
              << ",\"max_before_m\":" << json_number(id.max_before_m)
              << ",\"max_after_m\":" << json_number(id.max_after_m)
              << ",\"iterations\":" << id.iterations << ",\"converged\":" << (id.converged ? "true" : "false")
              << ",\"condition\":" << json_number(id.condition)
              << ",\"frame\":" << json_string(opt.frame == calib::MeasurementFrame::kTracker ? "tracker" : "base")
              << ",\"tracker_pose\":" << json_array(std::vector<double>(tp.data(), tp.data() + 6), json_number)
              << ",\"tracker_stddev\":"
              << json_array(std::vector<double>(id.tracker_stddev.data(), id.tracker_stddev.data() + 6), json_number)
              << ",\"absorbed_by_frame\":" << names_json(id.absorbed) << ",\"estimates\":"
              << json_array(idx, [&](int i) {
                   const int p = id.parameters[static_cast<std::size_t>(i)];
                   return "{\"name\":" + json_string(kin::param_name(p)) + ",\"unit\":" +
                          json_string(unit_of(p)) + ",\"value\":" + json_number(id.estimate(i)) +
                          ",\"stddev\":" + json_number(id.stddev(i)) + "}";
                 })
              << "}\n";
    return 0;
  }
  std::cout << "identified " << id.parameters.size() << " parameters of " << g.name << " from "
            << m.size() << " poses in " << id.iterations << " iterations"
            << (id.converged ? "" : " (NOT converged)") << ", condition " << fmt(id.condition, 4) << "\n"
            << "residual RMS per coordinate " << fmt(id.rms_before_m * 1e6, 4) << " um -> "
            << fmt(id.rms_after_m * 1e6, 4) << " um, max |TCP residual| "
            << fmt(id.max_before_m * 1e6, 4) << " um -> " << fmt(id.max_after_m * 1e6, 4) << " um\n";
  if (opt.frame == calib::MeasurementFrame::kTracker) {
    std::cout << "tracker pose in the base frame (x y z, rx ry rz):";
    for (int i = 0; i < 3; ++i) std::cout << " " << fmt(tp(i), 7) << " m";
    for (int i = 3; i < 6; ++i) std::cout << " " << fmt(tp(i) * 180.0 / std::numbers::pi, 7) << " deg";
    std::cout << "\n  +- " << fmt(id.tracker_stddev.head<3>().maxCoeff() * 1e6) << " um, "
              << fmt(id.tracker_stddev.tail<3>().maxCoeff() * kArcsecPerRad) << " arcsec (largest); rigid start misfit RMS "
              << fmt(id.registration_rms_m * 1e6) << " um\n"
              << "absorbed by the tracker frame (held at the design): " << names_text(id.absorbed) << "\n";
  }
  for (std::size_t i = 0; i < id.parameters.size(); ++i) {
    const int p = id.parameters[i];
    std::cout << "  " << std::left << std::setw(10) << kin::param_name(p) << std::right << std::setw(14)
              << fmt_param(p, id.estimate(static_cast<Eigen::Index>(i))) << "  +- "
              << fmt_param(p, id.stddev(static_cast<Eigen::Index>(i))) << "\n";
  }
  if (a.has("--tracker-out")) std::cout << "wrote " << a.str("--tracker-out") << "\n";
  std::cout << "wrote " << out << "\n";
  return 0;
}

int cmd_table(const Args& a) {
  const kin::Geometry g = load_geometry(a);
  const std::string out = a.required("--out");
  const double spacing =
      positive("--spacing", parse_double("--spacing", a.str("--spacing", fmt(comp::kDefaultSpacingM))));
  const auto threads = static_cast<unsigned>(parse_int("--threads", a.str("--threads", "0"), 0, 256));
  const auto t0 = std::chrono::steady_clock::now();
  const comp::Table t = comp::build_table(g, spacing, threads);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  t.save(out);
  const double mb = static_cast<double>(t.payload_bytes()) / 1e6;
  if (a.json) {
    std::cout << "{\"out\":" << json_string(out) << ",\"geometry_hash\":" << json_string(hash_text(t.geometry_hash()))
              << ",\"spacing_m\":" << json_number(spacing) << ",\"nodes\":" << t.node_count()
              << ",\"grid\":[" << t.r_axis().count << "," << t.phi_axis().count << "," << t.z_axis().count
              << "],\"size_mb\":" << json_number(mb) << ",\"build_s\":" << json_number(seconds) << "}\n";
  } else {
    std::cout << "built the compensation table of " << g.name << " (hash " << hash_text(t.geometry_hash())
              << "): " << t.node_count() << " nodes (r x azimuth x z = " << t.r_axis().count << " x "
              << t.phi_axis().count << " x " << t.z_axis().count << ", spacing r/azimuth/z "
              << fmt(t.spec().spacing_r_m * 1e3) << " / " << fmt(t.spec().spacing_phi_m * 1e3) << " / "
              << fmt(t.spec().spacing_z_m * 1e3) << " mm), " << fmt(mb) << " MB, in " << fmt(seconds) << " s\nwrote " << out << "\n";
  }
  return 0;
}

int cmd_verify(const Args& a) {
  if (a.has("--measurements")) return cmd_verify_heldout(a);
  for (const char* o : {"--tracker", "--histogram-out"}) {
    if (a.has(o)) throw UsageError(std::string("verify: ") + o + " is for the held-out check (--measurements)");
  }
  const kin::Geometry g = load_geometry(a);
  const std::string path = a.required("--table");
  const int n = static_cast<int>(parse_int("--points", a.str("--points", "2000"), 1, 10000000));
  const auto seed = static_cast<std::uint64_t>(parse_int("--seed", a.str("--seed", "1"), 0, 1L << 62));
  const comp::Table table = comp::load_table(path, g);
  const calib::CompensationCheck check = calib::verify_compensation(g, table, n, seed);
  const calib::ErrorStats& s0 = check.none;
  const calib::ErrorStats& s1 = check.first_order;
  const calib::ErrorStats& s2 = check.table;
  if (a.has("--plot")) {
    plot(a.str("--plot"), check.points, check.none_m, check.first_order_m, check.table_m,
         g.name + ": compensated TCP error on " + std::to_string(n) + " random workspace points");
  }
  const auto js = [](const calib::ErrorStats& s) {
    return "{\"max_m\":" + json_number(s.max_m) + ",\"rms_m\":" + json_number(s.rms_m) + "}";
  };
  if (a.json) {
    std::cout << "{\"table\":" << json_string(path) << ",\"points\":" << n << ",\"none\":" << js(s0)
              << ",\"first_order\":" << js(s1) << ",\"table_compensation\":" << js(s2) << "}\n";
    return 0;
  }
  std::cout << "TCP error of " << g.name << " on " << n << " random workspace points (seed " << seed
            << ") against the exact full-model solution:\n"
            << std::left << std::setw(34) << "  (a) no compensation" << "max " << std::setw(12)
            << fmt_param(0, s0.max_m) << " RMS " << fmt_param(0, s0.rms_m) << "\n"
            << std::setw(34) << "  (b) first-order (paper §4.2)" << "max " << std::setw(12)
            << fmt_param(0, s1.max_m) << " RMS " << fmt_param(0, s1.rms_m) << "\n"
            << std::setw(34) << "  (c) table (tricubic)" << "max " << std::setw(12)
            << fmt_param(0, s2.max_m) << " RMS " << fmt_param(0, s2.rms_m) << "\n";
  if (a.has("--plot")) std::cout << "wrote " << a.str("--plot") << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  cli::Parser parser = make_parser(a);
  try {
    const cli::Parsed parsed = parser.parse(argc, argv);
    if (parsed.help) {
      std::cout << parser.help();
      return 0;
    }
    a.command = parsed.command;
    if (a.command == "analyze") return cmd_analyze(a);
    if (a.command == "budget") return cmd_budget(a);
    if (a.command == "simulate") return cmd_simulate(a);
    if (a.command == "identify") return cmd_identify(a);
    if (a.command == "table") return cmd_table(a);
    if (a.command == "poses") return cmd_poses(a);
    if (a.command == "reframe") return cmd_reframe(a);
    return cmd_verify(a);
  } catch (const cli::UsageError& e) {
    return cli::usage_error(parser.prog(), e);
  } catch (const std::exception& e) {
    std::cerr << "tau-calib: " << e.what() << "\n";
    return 1;
  }
}
