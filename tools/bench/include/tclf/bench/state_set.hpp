#pragma once
// A realistic, varied set of (t, x, ref) at which the benchmarks call the controllers: errors of
// every size from 1 mm to 1.5 m (log-uniform, random direction, heading error up to ±0.8 rad) at
// random times of the run, so branch predictors and caches see what a real loop sees.
#include <cmath>
#include <random>
#include <vector>

#include "tclf/core/reference.hpp"
#include "tclf/core/types.hpp"

namespace tclf::bench {

struct StatePoint {
  double t_s = 0.0;
  Vec<3> x = Vec<3>::Zero();
  Reference<3, 2> ref{};
};

template <class Trajectory>
[[nodiscard]] std::vector<StatePoint> make_state_set(const Trajectory& trajectory,
                                                     double duration_s, int count,
                                                     unsigned seed = 7) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_real_distribution<double> log_size(std::log(1e-3), std::log(1.5));
  std::uniform_real_distribution<double> time(0.0, duration_s);
  std::vector<StatePoint> set(static_cast<std::size_t>(count));
  for (auto& p : set) {
    p.t_s = time(rng);
    p.ref = trajectory.reference(p.t_s);
    Vec<3> dir(unit(rng), unit(rng), 0.8 * unit(rng));
    dir /= std::max(1e-12, dir.norm());
    p.x = p.ref.x_d + std::exp(log_size(rng)) * dir;
  }
  return set;
}

}  // namespace tclf::bench
