#pragma once
// IPOPT solving NmpcProblem once per sample, warm-started from the previous solution shifted by
// one stage (primal and dual). IPOPT's headers stay in the .cpp: callers see plain C++.
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "tclf/bench/nmpc_problem.hpp"

namespace tclf::bench {

struct NmpcSolveResult {
  std::array<double, 2> u{};  // first input of the plan (applied with ZOH)
  bool solved = false;        // IPOPT reported Solve_Succeeded / Solved_To_Acceptable_Level
  int status = 0;             // IPOPT ApplicationReturnStatus
  int iterations = 0;
  std::int64_t solve_ns = 0;  // wall time of OptimizeTNLP
};

class NmpcIpopt {
 public:
  NmpcIpopt(int horizon, double sample_s, const NmpcConstraint& constraint,
            const NmpcWeights& weights = {});
  ~NmpcIpopt();
  NmpcIpopt(const NmpcIpopt&) = delete;
  NmpcIpopt& operator=(const NmpcIpopt&) = delete;

  // references: N + 1 stages from the current time on.
  NmpcSolveResult solve(const std::array<double, 3>& x_now,
                        const std::vector<NmpcStageReference>& references);

  [[nodiscard]] const NmpcProblem& problem() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tclf::bench
