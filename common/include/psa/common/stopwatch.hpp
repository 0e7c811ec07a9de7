#pragma once
// Wall-clock time since a start point, for the per-stage timings that logs, results and benchmarks report, and the
// repeated-run timing every benchmark uses.
#include <algorithm>
#include <chrono>
#include <vector>

namespace psa {

using SteadyClock = std::chrono::steady_clock;

// Milliseconds from `start` to now.
inline double ms_since(SteadyClock::time_point start) {
  return std::chrono::duration<double, std::milli>(SteadyClock::now() - start).count();
}

// Seconds from `start` to now.
inline double seconds_since(SteadyClock::time_point start) {
  return std::chrono::duration<double>(SteadyClock::now() - start).count();
}

// Of `runs` timed calls (at least one): the median says what a run takes on a shared machine, the minimum what the
// code takes undisturbed. Milliseconds.
struct RunTimes {
  double median_ms = 0;
  double min_ms = 0;
};

// Times `runs` calls of body after `warmup` untimed ones (allocator, caches and lazily built state warm).
template <class Body>
RunTimes time_runs(int runs, int warmup, Body&& body) {
  for (int i = 0; i < warmup; ++i) body();
  std::vector<double> ms;
  for (int i = 0; i < std::max(runs, 1); ++i) {
    const SteadyClock::time_point start = SteadyClock::now();
    body();
    ms.push_back(ms_since(start));
  }
  std::sort(ms.begin(), ms.end());
  return {ms[ms.size() / 2], ms.front()};
}

}  // namespace psa
