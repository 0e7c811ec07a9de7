#include "psa/data/cache_inspect.hpp"

#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cache_header.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/cache/labels_i32.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/frame_format.hpp"

namespace psa::data {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

namespace {

// ---- psa-inspect --verify: every frame of a dataset against its caches ----------------------------------


enum class CacheState { ok, missing, stale, corrupt };

const char* state_name(CacheState s) {
  switch (s) {
    case CacheState::ok: return "ok";
    case CacheState::missing: return "missing";
    case CacheState::stale: return "stale";
    case CacheState::corrupt: return "corrupt";
  }
  return "?";
}

struct CacheCheck {
  CacheState state = CacheState::ok;
  std::string reason;                      // why not ok
  fs::path file;
  std::optional<psa::cache::CacheHeader> header;  // when the whole file verified
};

std::uint64_t parse_hash(const std::string& text, const char* option) {
  std::string t = text;
  if (t.rfind("0x", 0) == 0 || t.rfind("0X", 0) == 0) t = t.substr(2);
  if (t.empty() || t.size() > 16 || t.find_first_not_of("0123456789abcdefABCDEF") != std::string::npos)
    throw psa::UsageError(std::string(option) + " expects up to 16 hex digits (the params_hash of a --summary), got '" + text + "'");
  return std::stoull(t, nullptr, 16);
}

// Full read: header checksum, payload checksum and layout (the kind's reader verifies everything).
CacheCheck read_check(const fs::path& file, psa::cache::CacheKind kind) {
  CacheCheck c;
  c.file = file;
  std::error_code ec;
  if (!fs::exists(file, ec)) {
    c.state = CacheState::missing;
    c.reason = "no cache file";
    return c;
  }
  try {
    c.header = kind == psa::cache::CacheKind::cluster ? psa::cache::read_cluster_cache(file).header : psa::cache::read_box_cache(file).header;
  } catch (const psa::Error& e) {
    c.state = CacheState::corrupt;
    c.reason = e.message();
  }
  return c;
}

// The params hash most caches carry (ties: the smallest), when none is given.
std::optional<std::uint64_t> consensus_hash(const std::vector<CacheCheck>& checks) {
  std::map<std::uint64_t, std::size_t> votes;
  for (const auto& c : checks)
    if (c.header) ++votes[c.header->provenance.params_hash];
  std::optional<std::uint64_t> best;
  std::size_t most = 0;
  for (const auto& [hash, n] : votes)
    if (n > most) {
      most = n;
      best = hash;
    }
  return best;
}

void check_freshness(CacheCheck& c, const psa::FileIdentity& source, const fs::path& source_path, std::optional<std::uint64_t> params_hash,
                     const std::string& params_origin) {
  if (c.state != CacheState::ok) return;
  try {
    psa::cache::verify_source(*c.header, source, source_path, c.file);
  } catch (const psa::Error& e) {
    c.state = CacheState::stale;
    c.reason = e.message();
    return;
  }
  if (params_hash && c.header->provenance.params_hash != *params_hash) {
    c.state = CacheState::stale;
    c.reason = "parameters changed: params hash " + psa::to_hex(c.header->provenance.params_hash) + ", expected " + psa::to_hex(*params_hash) +
               " (" + params_origin + ")";
  }
}

struct KindReport {
  psa::cache::CacheKind kind;
  std::string dir;
  std::optional<std::uint64_t> params_hash;
  std::string params_origin;
  std::vector<CacheCheck> checks;  // per frame, in frame order
  std::map<CacheState, std::size_t> counts;
};

// Reads every frame's caches of each kind, then checks them against their frames (source identity, parameters)
// and, with both kinds, each box cache's dependency on its frame's cluster cache.
std::vector<KindReport> check_caches(const VerifyOptions& opt, const std::vector<psa::data::FrameRef>& frames) {
  std::vector<KindReport> kinds;
  if (!opt.clusters_dir.empty()) kinds.push_back({psa::cache::CacheKind::cluster, opt.clusters_dir, {}, {}, {}, {}});
  if (!opt.boxes_dir.empty()) kinds.push_back({psa::cache::CacheKind::box, opt.boxes_dir, {}, {}, {}, {}});
  for (auto& k : kinds) {
    for (const auto& f : frames) k.checks.push_back(read_check(psa::data::cache_path(k.dir, f.id, psa::cache::extension_of(k.kind)), k.kind));
    const std::string& given = k.kind == psa::cache::CacheKind::cluster ? opt.cluster_params_hash : opt.box_params_hash;
    if (!given.empty()) {
      k.params_hash = parse_hash(given, k.kind == psa::cache::CacheKind::cluster ? "--cluster-params-hash" : "--box-params-hash");
      k.params_origin = "given";
    } else {
      k.params_hash = consensus_hash(k.checks);
      k.params_origin = "the hash most caches carry";
    }
  }
  // Sources are hashed once per frame, however many kinds are checked.
  for (std::size_t i = 0; i < frames.size(); ++i) {
    bool any_readable = false;
    for (const auto& k : kinds) any_readable = any_readable || k.checks[i].state == CacheState::ok;
    if (!any_readable) continue;
    const psa::FileIdentity source = psa::file_identity(frames[i].points);
    for (auto& k : kinds) check_freshness(k.checks[i], source, frames[i].points, k.params_hash, k.params_origin);
  }
  // A box cache must have been fitted to the current cluster cache of its frame.
  if (kinds.size() == 2) {
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const CacheCheck& clu = kinds[0].checks[i];
      CacheCheck& box = kinds[1].checks[i];
      if (box.state != CacheState::ok) continue;
      if (clu.state != CacheState::ok) {
        box.state = CacheState::stale;
        box.reason = "its cluster cache is " + std::string(state_name(clu.state));
      } else if (box.header->provenance.dependency_hash != psa::cache::content_id(*clu.header)) {
        box.state = CacheState::stale;
        box.reason = "cluster cache changed: dependency " +
                     (box.header->provenance.dependency_hash ? psa::to_hex(*box.header->provenance.dependency_hash) : std::string("none")) +
                     ", cluster cache content id " + psa::to_hex(psa::cache::content_id(*clu.header));
      }
    }
  }
  return kinds;
}

// Counts per kind and state, the problem list and the frames to re-run, as text and JSON.
struct VerifyReport {
  std::vector<std::string> rerun;  // frames with a missing, stale or corrupt cache
  json summary;
  std::string text;
};

VerifyReport report_checks(const VerifyOptions& opt, const std::vector<psa::data::FrameRef>& frames, std::vector<KindReport>& kinds) {
  VerifyReport r;
  json problems = json::array();
  std::ostringstream text;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    bool bad = false;
    for (auto& k : kinds) {
      const CacheCheck& c = k.checks[i];
      ++k.counts[c.state];
      if (c.state == CacheState::ok) continue;
      bad = true;
      problems.push_back({{"frame", frames[i].id}, {"kind", std::string(psa::cache::kind_name(k.kind))}, {"state", state_name(c.state)},
                          {"file", c.file.string()}, {"reason", c.reason}});
      text << frames[i].id << "  " << psa::cache::kind_name(k.kind) << "  " << state_name(c.state) << "  " << c.file.string() << ": " << c.reason
           << "\n";
    }
    if (bad) r.rerun.push_back(frames[i].id);
  }

  r.summary = json{{"dataset", opt.dataset}, {"frames", frames.size()}, {"frames_to_rerun", r.rerun.size()}, {"ok", r.rerun.empty()}};
  for (const auto& k : kinds) {
    json kj = {{"dir", k.dir},
               {"params_hash", k.params_hash ? json(psa::to_hex(*k.params_hash)) : json(nullptr)},
               {"params_hash_from", k.params_origin}};
    for (CacheState s : {CacheState::ok, CacheState::missing, CacheState::stale, CacheState::corrupt})
      kj[state_name(s)] = k.counts.count(s) ? k.counts.at(s) : 0;
    r.summary[std::string(psa::cache::kind_name(k.kind))] = kj;
    text << psa::cache::kind_name(k.kind) << " caches in " << k.dir << ": " << kj["ok"].get<std::size_t>() << " ok, "
         << kj["missing"].get<std::size_t>() << " missing, " << kj["stale"].get<std::size_t>() << " stale, "
         << kj["corrupt"].get<std::size_t>() << " corrupt of " << frames.size() << " frames"
         << (k.params_hash ? " (params hash " + psa::to_hex(*k.params_hash) + ", " + k.params_origin + ")" : std::string()) << "\n";
  }
  text << (r.rerun.empty() ? "all " + std::to_string(frames.size()) + " frames verified"
                         : std::to_string(r.rerun.size()) + " of " + std::to_string(frames.size()) + " frames need a re-run")
       << "\n";
  r.summary["problems"] = problems;
  r.text = text.str();
  return r;
}

}  // namespace

int verify_dataset_caches(const VerifyOptions& opt) {
  if (opt.clusters_dir.empty() && opt.boxes_dir.empty())
    throw psa::UsageError("--verify needs --clusters DIR and/or --boxes DIR: the caches to check");
  if (!opt.box_params_hash.empty() && opt.boxes_dir.empty()) throw psa::UsageError("--box-params-hash needs --boxes");
  if (!opt.cluster_params_hash.empty() && opt.clusters_dir.empty()) throw psa::UsageError("--cluster-params-hash needs --clusters");
  psa::data::DiscoveryParams dp;
  dp.format = psa::data::parse_frame_format(opt.format);
  const std::vector<psa::data::FrameRef> frames = psa::data::discover_frames(opt.dataset, dp);
  std::vector<KindReport> kinds = check_caches(opt, frames);
  const VerifyReport report = report_checks(opt, frames, kinds);
  if (!opt.missing_list.empty()) {
    std::string list;
    for (const auto& id : report.rerun) list += id + "\n";
    psa::write_file_atomic(opt.missing_list, list);
  }
  if (opt.json_output)
    std::puts(report.summary.dump(1, ' ', false, json::error_handler_t::replace).c_str());
  else
    std::fputs(report.text.c_str(), stdout);
  return report.rerun.empty() ? 0 : 1;
}


}  // namespace psa::data
