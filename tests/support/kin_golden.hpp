#pragma once
// Values of shared/design/kinematics-golden.json (an independent implementation of the design
// note at tau-ref-1), copied here so the tests do not depend on a path outside the repository.
#include <array>
#include <utility>
#include <vector>

namespace tau::kin::golden {

struct IkCase {
  std::array<double, 3> tcp, theta;
};
inline const std::array<IkCase, 4> kIk = {{
    {{1.35, 0.0, 0.0}, {0.000297746085, 6.274007e-06, 0.000246287476}},
    {{1.25, 0.3, -0.15}, {0.232446589071, 0.180039501135, 0.337388350863}},
    {{1.0, -0.9, 0.12}, {-0.714992110419, -0.726640795451, -0.787494966435}},
    {{-0.6, 1.3, 0.05}, {1.966894403963, 2.094144641527, 1.903283542932}},
}};

struct FullFkCase {
  std::vector<std::pair<const char*, double>> add;
  std::array<double, 3> theta, tcp;
  std::array<double, 6> pose;
};
inline const std::array<FullFkCase, 3> kFullFk = {{
    {{{"link1.L", 0.001}},
     {0.0, 0.0, 0.0},
     {1.35103575533, -0.001244800612, -0.000583281844},
     {1.350676428366, -0.000824498537, 0.19941595373, -0.00210151531, -0.001796635784,
      -0.000179335856}},
    {{{"arm2.brx", 0.0005}, {"link6.wz", -0.0008}, {"tcp.x", 0.0003}},
     {0.1, -0.05, 0.2},
     {1.228538690704, 0.078250183134, -0.108205021109},
     {1.228176409514, 0.078176206012, 0.09179486209, 0.000187372364, -0.000339283512,
      -0.000115584177}},
    {{{"arm1.off", 0.001}, {"link4.uy", 0.0007}, {"link5.L", -0.0006}},
     {-0.3, -0.25, -0.2},
     {1.299054619973, -0.342970886056, -0.175986599166},
     {1.299550981773, -0.34279147682, 0.024012704426, -0.001590409854, 0.002105868976,
      0.001973105419}},
}};

/// Jacobian approximation vs Newton–Raphson, 1 mm on link1.L at theta = 0 [µm, 3 decimals].
inline constexpr double kApproxDifferenceUm = 1.696;

/// The golden values are printed with 12 decimals: compare to this absolute tolerance
/// (1e-9 relative or better for every value above 1e-3).
inline constexpr double kTolerance = 1e-12;

}  // namespace tau::kin::golden
