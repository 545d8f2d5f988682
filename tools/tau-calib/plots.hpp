#pragma once
// PNG plots of tau-calib verify through gnuplot (gnuplot-nox), as the cell report draws them.
#include <string>
#include <vector>

#include "tau/kin/types.hpp"

namespace tau::calib_tool {

/// verify --table --plot: the TCP errors e0 (none), e1 (first order), e2 (table) [m] at the
/// points over azimuth, and the table's over azimuth and height.
void plot(const std::string& png, const std::vector<kin::Vec3>& pts, const std::vector<double>& e0,
          const std::vector<double>& e1, const std::vector<double>& e2, const std::string& title);

/// verify --measurements --plot: a histogram of the held-out residuals [m].
void plot_histogram(const std::string& png, const std::vector<double>& residual_m, const std::string& title);

}  // namespace tau::calib_tool
