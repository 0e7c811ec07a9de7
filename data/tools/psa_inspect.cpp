// psa-inspect: prints and verifies per-frame cluster and box caches (docs/formats.md), optionally against
// their source frame, and exports cluster labels as an .i32 file.
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cache_header.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/cache/labels_i32.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/frame_format.hpp"

namespace fs = std::filesystem;
// Insertion order keeps the output in reading order (file, kind, header, then the contents).
using json = nlohmann::ordered_json;

namespace {

struct InspectOptions {
  std::vector<std::string> caches;  // cache files to inspect
  bool json_output = false;         // JSON instead of text
  bool list = false;                // text: one line per box / cluster
  std::string frame;                // source frame to verify every cache against; empty = no check
  std::string labels_i32;           // cluster cache only: write its labels here ("-" = stdout); empty = no export
};

// The source frame, hashed and counted once however many caches are checked against it.
struct FrameFacts {
  fs::path path;
  psa::FileIdentity identity;
  std::uint64_t points = 0;
};

// Point count of a frame file, by the format its name implies (points only: a label file beside it is not
// this check's business).
std::uint64_t frame_point_count(const fs::path& frame) {
  psa::data::FrameRef ref;
  ref.points = frame;
  ref.format = psa::data::format_from_file_name(frame);
  if (ref.format == psa::data::FrameFormat::automatic)
    throw psa::UsageError("cannot count the points of " + frame.string() +
                          ": unknown frame format (the name ends in none of .bin, .pcd.bin, .npy, .pcd, .ply)");
  return psa::data::read_frame(ref).cloud.size();
}

FrameFacts load_frame(const fs::path& frame) {
  FrameFacts f;
  f.path = frame;
  f.identity = psa::file_identity(frame);
  f.points = frame_point_count(frame);
  return f;
}

using AnyCache = std::variant<psa::cache::ClusterCache, psa::cache::BoxCache>;

const psa::cache::CacheHeader& header_of(const AnyCache& c) {
  return std::visit([](const auto& x) -> const psa::cache::CacheHeader& { return x.header; }, c);
}

AnyCache read_any_cache(const fs::path& path) {
  // The header alone tells the kind; the kind's reader then verifies the whole file.
  switch (psa::cache::read_cache_header(path).kind) {
    case psa::cache::CacheKind::cluster: return psa::cache::read_cluster_cache(path);
    case psa::cache::CacheKind::box: return psa::cache::read_box_cache(path);
  }
  throw psa::Error("unknown cache kind", {path.string(), ""});
}

// Empty when the cache belongs to the frame, else the failed check's message.
std::string frame_check_failure(const psa::cache::CacheHeader& header, const FrameFacts& frame, const fs::path& path) {
  try {
    psa::cache::verify_source(header, frame.identity, frame.path, path);
    psa::cache::check_point_count(header, frame.points, path);
  } catch (const psa::Error& e) {
    return e.what();
  }
  return {};
}

json metadata_json(const std::string& text) {
  json parsed = json::parse(text, nullptr, /*allow_exceptions=*/false);
  // A producer may store any text; show it verbatim when it is not JSON.
  if (parsed.is_discarded()) return text;
  return parsed;
}

json header_json(const psa::cache::CacheHeader& h) {
  const psa::cache::Provenance& p = h.provenance;
  return json{
      {"magic", std::string(psa::cache::magic_of(h.kind))},
      {"format_version", h.format_version},
      {"header_size", h.header_size},
      {"point_count", h.point_count},
      {"record_count", h.record_count},
      {"source", {{"size", p.source.size}, {"hash", psa::to_hex(p.source.hash)}}},
      {"params_hash", psa::to_hex(p.params_hash)},
      {"dependency_hash", p.dependency_hash ? json(psa::to_hex(*p.dependency_hash)) : json(nullptr)},
      {"tool_version", p.tool_version},
      {"metadata", metadata_json(p.metadata_json)},
      {"payload_size", h.payload_size},
      {"payload_checksum", psa::to_hex(h.payload_checksum)},
      {"header_checksum", psa::to_hex(h.header_checksum)},
      {"content_id", psa::to_hex(psa::cache::content_id(h))},
  };
}

json cluster_json(const psa::cache::ClusterCache& c) {
  return json{{"counts",
               {{"points", c.labels.size()},
                {"ground", c.counts.ground},
                {"noise", c.counts.noise},
                {"clustered", c.counts.clustered},
                {"clusters", c.counts.clusters}}},
              {"cluster_sizes", c.cluster_sizes}};
}

std::map<std::string, std::size_t> tag_counts(const psa::cache::BoxCache& c) {
  std::map<std::string, std::size_t> tags;
  for (const auto& b : c.boxes) ++tags[b.tag];
  return tags;
}

// The convention of ../shared/data/real/*.boxes.json (center, lwh, yaw), plus the cache's own fields.
json box_json(const psa::cache::BoxCache& c) {
  json boxes = json::array();
  for (const auto& b : c.boxes) {
    boxes.push_back({{"center", {b.box.cx, b.box.cy, b.box.cz}},
                     {"lwh", {b.box.l, b.box.w, b.box.h}},
                     {"yaw", b.box.yaw},
                     {"points", b.points},
                     {"tag", b.tag},
                     {"reason", b.reason},
                     {"method", b.method},
                     {"cluster", b.cluster}});
    if (b.aggregated_frames > 0) boxes.back()["aggregated_frames"] = b.aggregated_frames;  // psa-fitboxes --aggregate
  }
  return json{{"boxes", std::move(boxes)}, {"tags", tag_counts(c)}};
}

std::string percent(std::uint64_t part, std::uint64_t whole) {
  if (whole == 0) return "";
  char buf[32];
  std::snprintf(buf, sizeof buf, " (%.1f%%)", 100.0 * static_cast<double>(part) / static_cast<double>(whole));
  return buf;
}

void print_header_text(std::ostream& out, const psa::cache::CacheHeader& h) {
  const psa::cache::Provenance& p = h.provenance;
  out << "  source frame     " << p.source.size << " bytes, xxh3 " << psa::to_hex(p.source.hash) << "\n"
      << "  params hash      " << psa::to_hex(p.params_hash) << "\n"
      << "  dependency       " << (p.dependency_hash ? psa::to_hex(*p.dependency_hash) : std::string("none")) << "\n"
      << "  tool version     " << p.tool_version << "\n"
      << "  metadata         " << p.metadata_json << "\n"
      << "  header           " << h.header_size << " bytes, checksum " << psa::to_hex(h.header_checksum) << " ok\n"
      << "  payload          " << h.payload_size << " bytes, checksum " << psa::to_hex(h.payload_checksum) << " ok\n";
}

void print_cluster_text(std::ostream& out, const psa::cache::ClusterCache& c, bool list) {
  const std::uint64_t n = c.labels.size();
  out << "  points           " << n << "\n"
      << "  clusters         " << c.counts.clusters << "\n"
      << "  ground           " << c.counts.ground << percent(c.counts.ground, n) << "\n"
      << "  noise            " << c.counts.noise << percent(c.counts.noise, n) << "\n"
      << "  clustered        " << c.counts.clustered << percent(c.counts.clustered, n) << "\n";
  if (!c.cluster_sizes.empty()) {
    std::size_t largest = 0, smallest = 0;
    for (std::size_t id = 1; id < c.cluster_sizes.size(); ++id) {
      if (c.cluster_sizes[id] > c.cluster_sizes[largest]) largest = id;
      if (c.cluster_sizes[id] < c.cluster_sizes[smallest]) smallest = id;
    }
    out << "  cluster sizes    largest " << c.cluster_sizes[largest] << " (id " << largest << "), smallest "
        << c.cluster_sizes[smallest] << " (id " << smallest << ")\n";
  }
  if (list)
    for (std::size_t id = 0; id < c.cluster_sizes.size(); ++id)
      out << "    cluster " << id << ": " << c.cluster_sizes[id] << " points\n";
}

void print_box_text(std::ostream& out, const psa::cache::BoxCache& c, bool list) {
  out << "  points           " << c.header.point_count << " in the source frame\n"
      << "  boxes            " << c.boxes.size();
  const char* sep = ": ";
  for (const auto& [tag, count] : tag_counts(c)) {
    out << sep << tag << " " << count;
    sep = ", ";
  }
  out << "\n";
  if (!list) return;
  for (std::size_t i = 0; i < c.boxes.size(); ++i) {
    const auto& b = c.boxes[i];
    char buf[256];
    std::snprintf(buf, sizeof buf, "center (%.3f, %.3f, %.3f) lwh (%.3f, %.3f, %.3f) yaw %.4f", b.box.cx, b.box.cy,
                  b.box.cz, b.box.l, b.box.w, b.box.h, b.box.yaw);
    out << "    box " << i << " cluster " << b.cluster << ": " << buf << " points " << b.points << " " << b.tag;
    if (!b.reason.empty()) out << " (" << b.reason << ")";
    if (!b.method.empty()) out << " method " << b.method;
    if (b.aggregated_frames > 0) out << " aggregated over " << b.aggregated_frames << " frames";
    out << "\n";
  }
}

struct InspectResult {
  bool ok = false;
  json as_json;      // --json output for this cache
  std::string text;  // text output for this cache
};

InspectResult inspect_one(const fs::path& path, const InspectOptions& opt, const std::optional<FrameFacts>& frame) {
  InspectResult r;
  r.as_json = json{{"file", path.string()}};
  AnyCache cache;
  try {
    cache = read_any_cache(path);
  } catch (const psa::Error& e) {
    std::fprintf(stderr, "psa-inspect: error: %s\n", e.what());
    r.as_json["error"] = e.what();
    return r;
  }
  const psa::cache::CacheHeader& header = header_of(cache);
  r.ok = true;
  std::ostringstream text;
  text << path.string() << ": " << psa::cache::kind_name(header.kind) << " cache, format " << header.format_version
       << "\n";
  r.as_json["kind"] = std::string(psa::cache::kind_name(header.kind));
  r.as_json["header"] = header_json(header);
  if (const auto* c = std::get_if<psa::cache::ClusterCache>(&cache)) {
    r.as_json.update(cluster_json(*c));
    print_cluster_text(text, *c, opt.list);
  } else {
    const auto& b = std::get<psa::cache::BoxCache>(cache);
    r.as_json.update(box_json(b));
    print_box_text(text, b, opt.list);
  }
  print_header_text(text, header);

  if (frame) {
    const std::string failure = frame_check_failure(header, *frame, path);
    r.as_json["frame_check"] = {{"frame", frame->path.string()}, {"ok", failure.empty()}};
    if (failure.empty()) {
      text << "  frame check      ok: " << frame->path.string() << " (identity and " << frame->points
           << " points match)\n";
    } else {
      r.ok = false;
      r.as_json["frame_check"]["error"] = failure;
      text << "  frame check      FAILED: " << failure << "\n";
      std::fprintf(stderr, "psa-inspect: error: %s\n", failure.c_str());
    }
  }

  if (!opt.labels_i32.empty() && r.ok) {
    const auto* c = std::get_if<psa::cache::ClusterCache>(&cache);
    if (!c)
      throw psa::UsageError("--labels-i32 needs a cluster cache; " + path.string() + " is a " +
                            std::string(psa::cache::kind_name(header.kind)) + " cache");
    if (opt.labels_i32 == "-") {
      const std::string bytes = psa::cache::encode_i32(c->labels);
      if (std::fwrite(bytes.data(), 1, bytes.size(), stdout) != bytes.size() || std::fflush(stdout) != 0)
        throw psa::Error("cannot write the labels to stdout");
    } else {
      psa::cache::write_i32_file(opt.labels_i32, c->labels);
      psa::log::info("wrote " + std::to_string(c->labels.size()) + " labels to " + opt.labels_i32);
    }
  }
  r.text = text.str();
  return r;
}

int inspect_all(const InspectOptions& opt) {
  if (!opt.labels_i32.empty() && opt.caches.size() != 1)
    throw psa::UsageError("--labels-i32 exports one cache; got " + std::to_string(opt.caches.size()));
  const bool labels_to_stdout = opt.labels_i32 == "-";
  if (labels_to_stdout && opt.json_output)
    throw psa::UsageError("--labels-i32 - and --json would both write to stdout; give --labels-i32 a file");

  std::optional<FrameFacts> frame;
  if (!opt.frame.empty()) frame = load_frame(opt.frame);

  std::vector<InspectResult> results;
  for (const auto& c : opt.caches) results.push_back(inspect_one(c, opt, frame));

  // stdout carries one data stream at a time: the labels, or the summaries.
  if (!labels_to_stdout) {
    if (opt.json_output) {
      json out;
      if (results.size() == 1) {
        out = results.front().as_json;
      } else {
        out = json::array();
        for (const auto& r : results) out.push_back(r.as_json);
      }
      std::puts(out.dump(1, ' ', false, json::error_handler_t::replace).c_str());
    } else {
      for (const auto& r : results) std::fputs(r.text.c_str(), stdout);
    }
  }
  std::size_t failed = 0;
  for (const auto& r : results) failed += r.ok ? 0 : 1;
  if (failed > 0 && results.size() > 1)
    std::fprintf(stderr, "psa-inspect: %zu of %zu caches failed verification\n", failed, results.size());
  return failed == 0 ? 0 : 1;
}


// ---- psa-inspect --verify: every frame of a dataset against its caches ----------------------------------

struct VerifyOptions {
  std::string dataset;                // dataset folder / frame list whose frames must have caches
  std::string format = "auto";        // frame format for discovery (as psa-cluster --format)
  std::string clusters_dir;           // cluster caches, CACHE_DIR/<id>.clu; empty = not checked
  std::string boxes_dir;              // box caches, CACHE_DIR/<id>.box; empty = not checked
  std::string cluster_params_hash;    // expected params hash (hex, from the psa-cluster --summary); empty = consensus
  std::string box_params_hash;        // expected params hash of the box caches; empty = consensus
  std::string missing_list;           // write the ids of frames needing a re-run here (psa-cluster --frames)
  bool json_output = false;           // JSON report on stdout instead of text
};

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

int verify_dataset(const VerifyOptions& opt) {
  if (opt.clusters_dir.empty() && opt.boxes_dir.empty())
    throw psa::UsageError("--verify needs --clusters DIR and/or --boxes DIR: the caches to check");
  if (!opt.box_params_hash.empty() && opt.boxes_dir.empty()) throw psa::UsageError("--box-params-hash needs --boxes");
  if (!opt.cluster_params_hash.empty() && opt.clusters_dir.empty()) throw psa::UsageError("--cluster-params-hash needs --clusters");
  psa::data::DiscoveryParams dp;
  dp.format = psa::data::parse_frame_format(opt.format);
  const std::vector<psa::data::FrameRef> frames = psa::data::discover_frames(opt.dataset, dp);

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

  std::vector<std::string> rerun;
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
    if (bad) rerun.push_back(frames[i].id);
  }

  json summary = json{{"dataset", opt.dataset}, {"frames", frames.size()}, {"frames_to_rerun", rerun.size()}, {"ok", rerun.empty()}};
  for (const auto& k : kinds) {
    json kj = {{"dir", k.dir},
               {"params_hash", k.params_hash ? json(psa::to_hex(*k.params_hash)) : json(nullptr)},
               {"params_hash_from", k.params_origin}};
    for (CacheState s : {CacheState::ok, CacheState::missing, CacheState::stale, CacheState::corrupt})
      kj[state_name(s)] = k.counts.count(s) ? k.counts.at(s) : 0;
    summary[std::string(psa::cache::kind_name(k.kind))] = kj;
    text << psa::cache::kind_name(k.kind) << " caches in " << k.dir << ": " << kj["ok"].get<std::size_t>() << " ok, "
         << kj["missing"].get<std::size_t>() << " missing, " << kj["stale"].get<std::size_t>() << " stale, "
         << kj["corrupt"].get<std::size_t>() << " corrupt of " << frames.size() << " frames"
         << (k.params_hash ? " (params hash " + psa::to_hex(*k.params_hash) + ", " + k.params_origin + ")" : std::string()) << "\n";
  }
  text << (rerun.empty() ? "all " + std::to_string(frames.size()) + " frames verified"
                         : std::to_string(rerun.size()) + " of " + std::to_string(frames.size()) + " frames need a re-run")
       << "\n";
  summary["problems"] = problems;

  if (!opt.missing_list.empty()) {
    std::string list;
    for (const auto& id : rerun) list += id + "\n";
    psa::write_file_atomic(opt.missing_list, list);
  }
  if (opt.json_output)
    std::puts(summary.dump(1, ' ', false, json::error_handler_t::replace).c_str());
  else
    std::fputs(text.str().c_str(), stdout);
  return rerun.empty() ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Prints and verifies psa cluster and box caches; exports cluster labels as int32 per point; "
               "--verify checks a whole dataset's caches (docs/distributed.md).",
               "psa-inspect"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, /*with_config=*/false, /*with_jobs=*/false);
  InspectOptions opt;
  VerifyOptions verify;
  app.add_option("CACHE", opt.caches, "Cluster (.clu) or box (.box) cache files");
  app.add_flag("--json", opt.json_output, "Print JSON instead of text (an array when several caches are given)");
  app.add_flag("--list", opt.list, "Text output: one line per cluster or box");
  app.add_option("--frame", opt.frame, "Verify each cache against this source frame (identity and point count)")
      ->check(CLI::ExistingFile);
  app.add_option("--labels-i32", opt.labels_i32,
                 "Write the cluster cache's labels as little-endian int32 per point to this file ('-' = stdout)");
  const std::string vg = "Dataset verification";
  app.add_option("--verify", verify.dataset,
                 "Check every frame of this dataset (folder or frame list) for a present, fresh, intact cache; exit 1 if any is not")
      ->group(vg);
  app.add_option("--clusters", verify.clusters_dir, "--verify: cluster cache folder (CACHE_DIR/<frame id>.clu)")->group(vg);
  app.add_option("--boxes", verify.boxes_dir, "--verify: box cache folder (CACHE_DIR/<frame id>.box); with --clusters also checks each box cache's cluster dependency")->group(vg);
  app.add_option("--format", verify.format, "--verify: frame format for discovery: " + psa::data::frame_format_choices())->group(vg);
  app.add_option("--cluster-params-hash", verify.cluster_params_hash,
                 "--verify: expected params hash of the cluster caches (params_hash of psa-cluster --summary); default: the hash most caches carry")
      ->group(vg);
  app.add_option("--box-params-hash", verify.box_params_hash, "--verify: expected params hash of the box caches (psa-fitboxes --summary)")->group(vg);
  app.add_option("--missing-list", verify.missing_list,
                 "--verify: write the ids of frames with a missing, stale or corrupt cache here, one per line (psa-cluster --frames FILE)")
      ->group(vg);
  return psa::cli::run(app, argc, argv, common, [&] {
    if (!verify.dataset.empty()) {
      if (!opt.caches.empty()) throw psa::UsageError("--verify checks a dataset; give no CACHE files with it");
      if (opt.list || !opt.frame.empty() || !opt.labels_i32.empty())
        throw psa::UsageError("--list, --frame and --labels-i32 inspect single caches; they do not combine with --verify");
      verify.json_output = opt.json_output;
      return verify_dataset(verify);
    }
    if (!verify.clusters_dir.empty() || !verify.boxes_dir.empty() || !verify.missing_list.empty() || !verify.cluster_params_hash.empty() ||
        !verify.box_params_hash.empty())
      throw psa::UsageError("--clusters, --boxes, --missing-list and the params hashes belong to --verify DATASET");
    if (opt.caches.empty()) throw psa::UsageError("give CACHE files to inspect, or --verify DATASET");
    return inspect_all(opt);
  });
}
