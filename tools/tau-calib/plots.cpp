#include "plots.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <numbers>
#include <stdexcept>
#include <string>

namespace tau::calib_tool {
namespace {

// A private temporary folder for one plot's data and script (under $TMPDIR, else /tmp), removed
// however the plot ends.
class PlotDir {
 public:
  PlotDir() {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") +
                          "/tau-calib-plot-XXXXXX";
    if (mkdtemp(pattern.data()) == nullptr) {
      throw std::runtime_error("--plot: cannot create a temporary directory");
    }
    path_ = pattern;
  }
  ~PlotDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  PlotDir(const PlotDir&) = delete;
  PlotDir& operator=(const PlotDir&) = delete;
  [[nodiscard]] std::string file(const char* name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// Runs gnuplot on `script`; throws with its output when it fails.
void run_gnuplot(const std::string& script) {
  const std::string cmd = "gnuplot '" + script + "' 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) throw std::runtime_error("--plot: cannot run gnuplot (install gnuplot-nox)");
  std::string output;
  char buf[256];
  while (std::fgets(buf, sizeof buf, p) != nullptr) output += buf;
  if (pclose(p) != 0) {
    throw std::runtime_error("--plot: gnuplot failed (is gnuplot-nox installed?): " + output);
  }
}

}  // namespace

void plot(const std::string& png, const std::vector<kin::Vec3>& pts, const std::vector<double>& e0,
          const std::vector<double>& e1, const std::vector<double>& e2, const std::string& title) {
  const PlotDir dir;
  const std::string data = dir.file("errors.dat");
  const std::string script = dir.file("plot.gp");
  {
    std::ofstream d(data);
    d << std::setprecision(9);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const double az = std::atan2(pts[i].y(), pts[i].x()) * 180.0 / std::numbers::pi;
      d << az << ' ' << std::hypot(pts[i].x(), pts[i].y()) << ' ' << pts[i].z() << ' ' << e0[i] * 1e6
        << ' ' << e1[i] * 1e6 << ' ' << e2[i] * 1e6 << '\n';
    }
  }
  {
    std::ofstream s(script);
    s << "set terminal pngcairo size 1200,900 font 'sans,10'\n"
      << "set output '" << png << "'\n"
      << "set multiplot layout 2,1 title '" << title << "'\n"
      << "set logscale y\nset format y '10^{%L}'\nset grid\nset key outside right\n"
      << "set xlabel 'azimuth [deg]'\nset ylabel 'TCP error [um]'\n"
      << "plot '" << data << "' u 1:4 w p pt 7 ps 0.3 t 'no compensation', "
      << "'' u 1:5 w p pt 7 ps 0.3 t 'first-order (paper)', '' u 1:6 w p pt 7 ps 0.3 t 'table'\n"
      << "unset logscale y\nset format y '%g'\nset ylabel 'z [m]'\n"
      << "set cblabel 'table TCP error [um]'\nset palette rgbformulae 33,13,10\n"
      << "plot '" << data << "' u 1:3:6 w p pt 7 ps 0.6 palette t 'table error over azimuth and height'\n"
      << "unset multiplot\n";
  }
  run_gnuplot(script);
}

void plot_histogram(const std::string& png, const std::vector<double>& residual_m, const std::string& title) {
  const PlotDir dir;
  const std::string data = dir.file("residuals.dat");
  const std::string script = dir.file("plot.gp");
  {
    std::ofstream d(data);
    d << std::setprecision(9);
    for (double r : residual_m) d << r * 1e6 << '\n';
  }
  const double top = *std::max_element(residual_m.begin(), residual_m.end()) * 1e6;
  const double width = std::max(top / 20.0, 1e-3);
  {
    std::ofstream s(script);
    s << "set terminal pngcairo size 900,600 font 'sans,10'\n"
      << "set output '" << png << "'\nset title '" << title << "'\n"
      << "set xlabel 'held-out TCP residual [um]'\nset ylabel 'poses'\nset grid\n"
      << "set style fill solid 0.6 border -1\nbw = " << width << "\n"
      << "bin(x) = bw * floor(x / bw) + bw / 2\nset boxwidth bw\nset xrange [0:*]\n"
      << "plot '" << data << "' u (bin($1)):(1.0) smooth freq w boxes lc rgb '#1f77b4' notitle\n";
  }
  run_gnuplot(script);
}

}  // namespace tau::calib_tool
