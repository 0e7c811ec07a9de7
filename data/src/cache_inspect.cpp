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
// Insertion order keeps the output in reading order (file, kind, header, then the contents).
using json = nlohmann::ordered_json;

namespace {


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

}  // namespace

int inspect_caches(const InspectOptions& opt) {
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



}  // namespace psa::data
