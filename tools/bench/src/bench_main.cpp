// tclf-bench: cost per control step of every controller and minimizing-input solver.
//   tclf-bench [--per-step-json FILE] [--per-step-samples N] [Google Benchmark flags]
// Google Benchmark gives the mean per batch (use --benchmark_repetitions for its spread);
// --per-step-json times every single call (steady_clock around each, the clock's own cost
// measured and subtracted) and writes median, p99 and max per method.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "tclf/bench/scenarios.hpp"
#include "tclf/bench/state_set.hpp"
#include "tclf/core/baselines/kanayama.hpp"
#include "tclf/core/controllers/norm_constrained.hpp"
#include "tclf/core/controllers/proposed.hpp"
#include "tclf/core/controllers/scaled_sontag.hpp"
#include "tclf/core/controllers/sontag.hpp"
#include "tclf/core/minimizing_input.hpp"

namespace {

using namespace tclf;
using namespace tclf::bench;

constexpr int kStates = 4096;

const PaperScenario& paper() {
  static const PaperScenario s;
  return s;
}
const WheelchairScenario& chair() {
  static const WheelchairScenario s;
  return s;
}
const std::vector<StatePoint>& paper_states() {
  static const auto v = make_state_set(paper().trajectory, paper().duration_s, kStates);
  return v;
}
const std::vector<StatePoint>& chair_states() {
  static const auto v = make_state_set(chair().trajectory, chair().duration_s, kStates);
  return v;
}

// The calls being measured, one per method key: each returns something to keep.
struct Methods {
  ProposedController<UnicycleTclf, PaperConstraint> proposed{paper().tclf, paper().constraint,
                                                             paper().params};
  ProposedController<UnicycleTclf, WheelchairConstraint> proposed_generic{
      chair().tclf, chair().constraint, chair().params};
  SontagController<UnicycleTclf> sontag{paper().tclf};
  NormConstrainedController<UnicycleTclf> norm_constrained{paper().tclf, paper().norm_beta,
                                                           paper().params};
  ScaledSontagController<UnicycleTclf, PaperConstraint> scaled_sontag{paper().tclf,
                                                                      paper().constraint};
  KanayamaSaturatedController<PaperConstraint> kanayama{KanayamaGains{}, paper().constraint};
  BallWithoutClosedForm ball_generic{paper().constraint};
};

const Methods& methods() {
  static const Methods m;
  return m;
}

Vec<2> lgv_at(const StatePoint& p, const UnicycleTclf& tclf) {
  return tclf.evaluate(p.t_s, Vec<3>(p.x - p.ref.x_d), p.ref).LgV;
}

template <class F>
void bench_over(benchmark::State& state, const std::vector<StatePoint>& set, F&& call) {
  std::size_t i = 0;
  for (auto _ : state) {
    const StatePoint& p = set[i];
    auto out = call(p);
    benchmark::DoNotOptimize(out);
    i = (i + 1) & (set.size() - 1);
  }
}

void BM_proposed(benchmark::State& s) {
  bench_over(s, paper_states(),
             [](const StatePoint& p) { return methods().proposed.compute(p.t_s, p.x, p.ref).u; });
}
void BM_proposed_generic(benchmark::State& s) {
  bench_over(s, chair_states(), [](const StatePoint& p) {
    return methods().proposed_generic.compute(p.t_s, p.x, p.ref).u;
  });
}
void BM_sontag(benchmark::State& s) {
  bench_over(s, paper_states(),
             [](const StatePoint& p) { return methods().sontag.compute(p.t_s, p.x, p.ref).u; });
}
void BM_norm_constrained(benchmark::State& s) {
  bench_over(s, paper_states(), [](const StatePoint& p) {
    return methods().norm_constrained.compute(p.t_s, p.x, p.ref).u;
  });
}
void BM_scaled_sontag(benchmark::State& s) {
  bench_over(s, paper_states(), [](const StatePoint& p) {
    return methods().scaled_sontag.compute(p.t_s, p.x, p.ref).u;
  });
}
void BM_kanayama_saturated(benchmark::State& s) {
  bench_over(s, paper_states(),
             [](const StatePoint& p) { return methods().kanayama.compute(p.t_s, p.x, p.ref).u; });
}

// The minimizing-input solvers alone, at the L_g̃V of each state (precomputed).
struct SolverInput {
  Vec<3> x;
  Vec<2> u_r;
  Vec<2> LgV;
};
std::vector<SolverInput> solver_inputs(const std::vector<StatePoint>& set,
                                       const UnicycleTclf& tclf) {
  std::vector<SolverInput> v;
  for (const auto& p : set) v.push_back({p.x, p.ref.u_r, lgv_at(p, tclf)});
  return v;
}
const std::vector<SolverInput>& paper_solver_inputs() {
  static const auto v = solver_inputs(paper_states(), paper().tclf);
  return v;
}
const std::vector<SolverInput>& chair_solver_inputs() {
  static const auto v = solver_inputs(chair_states(), chair().tclf);
  return v;
}
template <class F>
void bench_solver(benchmark::State& state, const std::vector<SolverInput>& set, F&& call) {
  std::size_t i = 0;
  for (auto _ : state) {
    auto out = call(set[i]);
    benchmark::DoNotOptimize(out);
    i = (i + 1) & (set.size() - 1);
  }
}
void BM_solver_closed_form_ball(benchmark::State& s) {
  bench_solver(s, paper_solver_inputs(), [](const SolverInput& in) {
    return minimizing_input(paper().constraint, in.x, in.u_r, in.LgV).k_bar;
  });
}
void BM_solver_generic_ball(benchmark::State& s) {
  bench_solver(s, paper_solver_inputs(), [](const SolverInput& in) {
    return minimizing_input(methods().ball_generic, in.x, in.u_r, in.LgV).k_bar;
  });
}
void BM_solver_generic_wheelchair(benchmark::State& s) {
  bench_solver(s, chair_solver_inputs(), [](const SolverInput& in) {
    return minimizing_input(chair().constraint, in.x, in.u_r, in.LgV).k_bar;
  });
}

BENCHMARK(BM_proposed);
BENCHMARK(BM_proposed_generic);
BENCHMARK(BM_sontag);
BENCHMARK(BM_norm_constrained);
BENCHMARK(BM_scaled_sontag);
BENCHMARK(BM_kanayama_saturated);
BENCHMARK(BM_solver_closed_form_ball);
BENCHMARK(BM_solver_generic_ball);
BENCHMARK(BM_solver_generic_wheelchair);

// ---- per-call timing ----
using Clock = std::chrono::steady_clock;

struct PerStep {
  double median_ns, p99_ns, max_ns;
};

template <class F>
PerStep time_each(int samples, double clock_overhead_ns, std::size_t set_size, F&& call) {
  std::vector<double> ns(static_cast<std::size_t>(samples));
  for (int i = 0; i < std::min(samples, 1000); ++i) benchmark::DoNotOptimize(call(i % set_size));
  for (int i = 0; i < samples; ++i) {
    const auto t0 = Clock::now();
    auto out = call(static_cast<std::size_t>(i) % set_size);
    benchmark::DoNotOptimize(out);
    const auto t1 = Clock::now();
    ns[static_cast<std::size_t>(i)] =
        std::max(0.0, static_cast<double>((t1 - t0).count()) - clock_overhead_ns);
  }
  std::sort(ns.begin(), ns.end());
  const auto at = [&](double q) {
    return ns[std::min(ns.size() - 1,
                       static_cast<std::size_t>(q * static_cast<double>(ns.size())))];
  };
  return {at(0.5), at(0.99), ns.back()};
}

int per_step(const char* path, int samples) {
  // The clock's own cost: median of back-to-back reads.
  std::vector<double> empty(20000);
  for (auto& v : empty) {
    const auto t0 = Clock::now();
    const auto t1 = Clock::now();
    v = static_cast<double>((t1 - t0).count());
  }
  std::sort(empty.begin(), empty.end());
  const double overhead = empty[empty.size() / 2];
  const auto& ps = paper_states();
  const auto& cs = chair_states();
  const Methods& m = methods();
  struct Row {
    const char* key;
    PerStep r;
  };
  std::vector<Row> rows;
  const std::size_t n = ps.size();
  rows.push_back({"proposed", time_each(samples, overhead, n, [&](std::size_t i) {
                    return m.proposed.compute(ps[i].t_s, ps[i].x, ps[i].ref).u;
                  })});
  rows.push_back({"proposed_generic", time_each(samples, overhead, n, [&](std::size_t i) {
                    return m.proposed_generic.compute(cs[i].t_s, cs[i].x, cs[i].ref).u;
                  })});
  rows.push_back({"sontag", time_each(samples, overhead, n, [&](std::size_t i) {
                    return m.sontag.compute(ps[i].t_s, ps[i].x, ps[i].ref).u;
                  })});
  rows.push_back({"norm_constrained", time_each(samples, overhead, n, [&](std::size_t i) {
                    return m.norm_constrained.compute(ps[i].t_s, ps[i].x, ps[i].ref).u;
                  })});
  rows.push_back({"scaled_sontag", time_each(samples, overhead, n, [&](std::size_t i) {
                    return m.scaled_sontag.compute(ps[i].t_s, ps[i].x, ps[i].ref).u;
                  })});
  rows.push_back({"kanayama_saturated", time_each(samples, overhead, n, [&](std::size_t i) {
                    return m.kanayama.compute(ps[i].t_s, ps[i].x, ps[i].ref).u;
                  })});
  const auto& pin = paper_solver_inputs();
  const auto& cin = chair_solver_inputs();
  rows.push_back(
      {"solver_closed_form_ball", time_each(samples, overhead, n, [&](std::size_t i) {
         return minimizing_input(paper().constraint, pin[i].x, pin[i].u_r, pin[i].LgV).k_bar;
       })});
  rows.push_back({"solver_generic_ball", time_each(samples, overhead, n, [&](std::size_t i) {
                    return minimizing_input(m.ball_generic, pin[i].x, pin[i].u_r, pin[i].LgV).k_bar;
                  })});
  rows.push_back(
      {"solver_generic_wheelchair", time_each(samples, overhead, n, [&](std::size_t i) {
         return minimizing_input(chair().constraint, cin[i].x, cin[i].u_r, cin[i].LgV).k_bar;
       })});
  std::FILE* f = std::fopen(path, "w");
  if (f == nullptr) {
    std::fprintf(stderr, "tclf-bench: cannot write %s\n", path);
    return 1;
  }
  std::fprintf(f, "{\"samples\": %d, \"clock_overhead_ns\": %.1f, \"methods\": {\n", samples,
               overhead);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    std::fprintf(f,
                 "  \"%s\": {\"ns_per_step_median\": %.1f, \"ns_per_step_p99\": %.1f, "
                 "\"ns_per_step_max\": %.1f}%s\n",
                 rows[i].key, rows[i].r.median_ns, rows[i].r.p99_ns, rows[i].r.max_ns,
                 i + 1 == rows.size() ? "" : ",");
  }
  std::fprintf(f, "}}\n");
  std::fclose(f);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const char* per_step_path = nullptr;
  int samples = 200000;
  std::vector<char*> rest{argv[0]};
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--per-step-json") == 0 && i + 1 < argc) {
      per_step_path = argv[++i];
    } else if (std::strcmp(argv[i], "--per-step-samples") == 0 && i + 1 < argc) {
      samples = std::max(1, std::atoi(argv[++i]));
    } else {
      rest.push_back(argv[i]);
    }
  }
  if (per_step_path != nullptr) {
    const int rc = per_step(per_step_path, samples);
    if (rc != 0 || rest.size() == 1) return rc;  // per-step only unless benchmark flags follow
  }
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
