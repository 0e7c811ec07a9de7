#include "psa/preprocess/batch/batch_runner.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <charconv>
#include <mutex>
#include <thread>

#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"

namespace psa::preprocess {

Shard Shard::parse(const std::string& text) {
  const auto slash = text.find('/');
  Shard s;
  auto num = [&](std::string_view v, std::uint32_t& out) {
    const auto r = std::from_chars(v.data(), v.data() + v.size(), out);
    return r.ec == std::errc() && r.ptr == v.data() + v.size() && !v.empty();
  };
  if (slash == std::string::npos || !num(std::string_view(text).substr(0, slash), s.index) ||
      !num(std::string_view(text).substr(slash + 1), s.count) || s.count == 0 || s.index >= s.count)
    throw UsageError("--shard expects I/N with 0 <= I < N (e.g. 0/16), got '" + text + "'");
  return s;
}

bool Shard::owns(const std::string& unit_key) const {
  return count <= 1 || hash64(unit_key, 0x5ba7d5eedULL) % count == index;
}

BatchOptions batch_options_from_cli(const std::string& label, const cli::CommonOptions& common,
                                    const std::string& shard_text) {
  BatchOptions bo;
  bo.label = label;
  bo.jobs = common.resolved_jobs();
  if (!shard_text.empty()) bo.shard = Shard::parse(shard_text);
  bo.progress = progress_mode_for(common.quiet);
  return bo;
}

std::string sequence_of(const std::string& frame_id) {
  const auto slash = frame_id.find('/');
  return slash == std::string::npos ? std::string() : frame_id.substr(0, slash);
}

BatchReport run_batch(const std::vector<data::FrameRef>& frames, const BatchOptions& opt, const FrameFn& process) {
  const auto t0 = std::chrono::steady_clock::now();
  BatchReport report;
  report.total_in_dataset = frames.size();
  // Units: consecutive frames sharing a sequence (frames arrive sorted by id), or single frames.
  std::vector<std::vector<std::size_t>> units;
  std::vector<std::string> keys;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const std::string key = opt.sequential_units ? sequence_of(frames[i].id) : frames[i].id;
    if (opt.sequential_units && !keys.empty() && keys.back() == key) {
      units.back().push_back(i);
      continue;
    }
    units.push_back({i});
    keys.push_back(key);
  }
  std::vector<std::size_t> mine;
  for (std::size_t u = 0; u < units.size(); ++u)
    if (opt.shard.owns(keys[u])) mine.push_back(u);
  std::size_t n_frames = 0;
  for (auto u : mine) n_frames += units[u].size();

  std::vector<char> failed_flag(frames.size(), 0);
  std::vector<std::string> errors(frames.size());  // empty strings: no allocation unless a frame fails
  std::mutex summary_mutex;                         // guards report's value lists
  Progress progress(opt.label, n_frames, opt.progress);
  std::atomic<std::size_t> next{0}, n_done{0}, n_skip{0}, n_fail{0};
  auto worker = [&](int w) {
    for (;;) {
      const std::size_t k = next++;
      if (k >= mine.size()) return;
      for (std::size_t i : units[mine[k]]) {
        FrameOutcome o;
        try {
          o = process(frames[i], w);
        } catch (const Error& e) {
          o.status = FrameStatus::failed;
          o.error = e.with_context({frames[i].points.string(), frames[i].id}).what();
        } catch (const std::exception& e) {
          o.status = FrameStatus::failed;
          o.error = Error(e.what(), {frames[i].points.string(), frames[i].id}).what();
        }
        (o.status == FrameStatus::done ? n_done : o.status == FrameStatus::skipped ? n_skip : n_fail)++;
        progress.set_status(std::to_string(n_skip) + " skipped, " + std::to_string(n_fail) + " failed");
        if (o.status == FrameStatus::failed) {
          failed_flag[i] = 1;
          errors[i] = std::move(o.error);
        } else {
          std::lock_guard<std::mutex> lock(summary_mutex);
          if (o.status == FrameStatus::done)
            for (const auto& [key, v] : o.ms) report.ms_values[key].push_back(v);
          for (const auto& [key, v] : o.stats.items())
            if (v.is_number()) report.stat_values[key].push_back(v.get<double>());
        }
        progress.advance();
      }
    }
  };
  const int jobs = std::max(1, std::min<int>(opt.jobs, static_cast<int>(std::max<std::size_t>(mine.size(), 1))));
  std::vector<std::thread> threads;
  for (int w = 1; w < jobs; ++w) threads.emplace_back(worker, w);
  worker(0);
  for (auto& t : threads) t.join();
  progress.finish();

  report.frames = n_frames;
  for (std::size_t i = 0; i < frames.size(); ++i)
    if (failed_flag[i]) report.failures.push_back({frames[i].id, std::move(errors[i])});
  // Workers append in completion order; sorted values make the summary independent of --jobs.
  for (auto* values : {&report.ms_values, &report.stat_values})
    for (auto& [key, v] : *values) std::sort(v.begin(), v.end());
  report.done = n_done, report.skipped = n_skip, report.failed = n_fail;
  report.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

namespace {
// Mean, median, min, max and total of values sorted ascending.
nlohmann::json aggregate(const std::vector<double>& v) {
  double sum = 0;
  for (double x : v) sum += x;
  return {{"mean", v.empty() ? 0.0 : sum / v.size()}, {"median", v.empty() ? 0.0 : v[v.size() / 2]},
          {"min", v.empty() ? 0.0 : v.front()}, {"max", v.empty() ? 0.0 : v.back()}, {"total", sum}};
}
}  // namespace

nlohmann::json BatchReport::to_json() const {
  nlohmann::json j;
  j["frames_in_dataset"] = total_in_dataset;
  j["frames"] = frames;
  j["done"] = done;
  j["skipped"] = skipped;
  j["failed"] = failed;
  j["wall_s"] = wall_s;
  j["frames_per_s"] = wall_s > 0 ? done / wall_s : 0.0;
  nlohmann::json list = nlohmann::json::array();
  for (const auto& f : failures) list.push_back({{"frame", f.id}, {"error", f.error}});
  j["failed_frames"] = list;
  for (const auto& [k, v] : ms_values) j["ms"][k] = aggregate(v);
  for (const auto& [k, v] : stat_values) j["stats"][k] = aggregate(v);
  return j;
}

std::string BatchReport::to_text() const {
  auto j = to_json();
  char buf[256];
  std::string out;
  std::snprintf(buf, sizeof buf, "%zu frames: %zu done, %zu skipped (up to date), %zu failed in %.1f s (%.2f frames/s)\n",
                frames, done, skipped, failed, wall_s, j["frames_per_s"].get<double>());
  out += buf;
  if (j.contains("ms")) {
    out += "time per frame (mean ms):";
    for (auto& [k, v] : j["ms"].items()) {
      std::snprintf(buf, sizeof buf, " %s %.1f", k.c_str(), v["mean"].get<double>());
      out += buf;
    }
    out += "\n";
  }
  if (j.contains("stats"))
    for (auto& [k, v] : j["stats"].items()) {
      std::snprintf(buf, sizeof buf, "%s per frame: mean %.4g, median %.4g, max %.4g\n", k.c_str(),
                    v["mean"].get<double>(), v["median"].get<double>(), v["max"].get<double>());
      out += buf;
    }
  for (const auto& f : failures) out += "FAILED " + f.id + ": " + f.error + "\n";
  return out;
}

}  // namespace psa::preprocess
