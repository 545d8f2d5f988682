#pragma once
// Benchmarks in a smoke run (`tools/run-benchmarks --smoke`, which CI runs): every benchmark once,
// briefly, to see that it runs and passes its own checks; its figures mean nothing. The run
// sets TAU_BENCHMARK_SMOKE and a short --benchmark_min_time. A benchmark with a fixed
// iteration count (where min_time does not apply) takes it from smoke_iterations() so that
// its smoke run is short too.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>

namespace tau::test {

/// True when TAU_BENCHMARK_SMOKE is set and not empty.
inline bool benchmark_smoke() {
  static const bool smoke = [] {
    const char* v = std::getenv("TAU_BENCHMARK_SMOKE");
    return v != nullptr && *v != '\0';
  }();
  return smoke;
}

/// `full`; in a smoke run a hundredth of it, at least `at_least`.
inline benchmark::IterationCount smoke_iterations(benchmark::IterationCount full,
                                                  benchmark::IterationCount at_least = 3) {
  return benchmark_smoke() ? std::min(full, std::max(at_least, full / 100)) : full;
}

}  // namespace tau::test
