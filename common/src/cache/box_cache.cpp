#include "psa/common/cache/box_cache.hpp"

#include <cmath>
#include <limits>
#include <map>
#include <string>

#include "byte_io.hpp"
#include "psa/common/cache/cache_file.hpp"
#include "psa/common/error.hpp"

namespace psa::cache {
namespace {

// Payload: a table of fixed-size records, then a string table the records point into (docs/formats.md).
constexpr std::size_t kRecordSize = 96;

[[noreturn]] void fail(const std::string& message, const std::filesystem::path& path) {
  throw Error(message, {path.string(), ""});
}

std::string record_name(std::size_t index, std::int32_t cluster) {
  return "box " + std::to_string(index) + " (cluster " + std::to_string(cluster) + ")";
}

// Returns an empty string if the record can be stored, else what is wrong with it.
std::string record_problem(const BoxRecord& b) {
  if (b.cluster < 0) return "has negative cluster id " + std::to_string(b.cluster);
  const std::pair<const char*, double> values[] = {{"cx", b.box.cx}, {"cy", b.box.cy}, {"cz", b.box.cz},
                                                   {"l", b.box.l},   {"w", b.box.w},   {"h", b.box.h},
                                                   {"yaw", b.box.yaw}};
  for (const auto& [name, v] : values)
    if (!std::isfinite(v)) return std::string("has non-finite ") + name + " (" + std::to_string(v) + ")";
  for (const auto& [name, v] : {values[3], values[4], values[5]})
    if (v < 0) return std::string("has negative size ") + name + " = " + std::to_string(v);
  if (b.tag.empty()) return "has an empty tag (use \"accepted\" or a rejection tag)";
  return {};
}

// Identical strings (tags, methods) are stored once.
class StringTable {
 public:
  std::pair<std::uint32_t, std::uint32_t> add(const std::string& s) {
    auto [it, inserted] = offsets_.try_emplace(s, 0);
    if (inserted) {
      it->second = text_.size();
      text_.append(s);
    }
    return {static_cast<std::uint32_t>(it->second), static_cast<std::uint32_t>(s.size())};
  }
  const std::string& text() const { return text_; }

 private:
  std::map<std::string, std::size_t> offsets_;
  std::string text_;
};

}  // namespace

CacheHeader write_box_cache(const std::filesystem::path& path, std::uint64_t point_count,
                            std::span<const BoxRecord> boxes, const Provenance& provenance) {
  StringTable strings;
  std::string payload;
  payload.reserve(boxes.size() * kRecordSize);
  detail::ByteWriter w(payload);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const BoxRecord& b = boxes[i];
    if (const std::string problem = record_problem(b); !problem.empty())
      fail(record_name(i, b.cluster) + " " + problem, path);
    w.i32(b.cluster);
    w.u32(b.aggregated_frames);
    for (double v : {b.box.cx, b.box.cy, b.box.cz, b.box.l, b.box.w, b.box.h, b.box.yaw}) w.f64(v);
    w.u64(b.points);
    for (const std::string* s : {&b.tag, &b.reason, &b.method}) {
      const auto [offset, length] = strings.add(*s);
      w.u32(offset);
      w.u32(length);
    }
  }
  if (strings.text().size() > std::numeric_limits<std::uint32_t>::max())
    fail("string table of " + std::to_string(strings.text().size()) + " bytes exceeds the 4 GiB the format allows",
         path);
  w.bytes(strings.text());
  return write_cache_file(path, CacheKind::box, point_count, boxes.size(), provenance, payload);
}

BoxCache read_box_cache(const std::filesystem::path& path) {
  RawCache raw = read_cache_file(path, CacheKind::box);
  BoxCache cache;
  cache.header = raw.header;
  const std::uint64_t count = cache.header.record_count;
  const std::string_view payload = raw.payload;
  if (count > payload.size() / kRecordSize)
    fail("payload of " + std::to_string(payload.size()) + " bytes is too short for " + std::to_string(count) +
             " box records of " + std::to_string(kRecordSize) + " bytes",
         path);
  const std::string_view strings = payload.substr(count * kRecordSize);

  detail::ByteReader r(payload);
  cache.boxes.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    BoxRecord& b = cache.boxes[i];
    b.cluster = r.i32();
    b.aggregated_frames = r.u32();
    if (b.aggregated_frames == 1)
      fail(record_name(i, b.cluster) + ": aggregated from 1 frame (0 means a single-frame fit, aggregates have at least 2)", path);
    for (double* v : {&b.box.cx, &b.box.cy, &b.box.cz, &b.box.l, &b.box.w, &b.box.h, &b.box.yaw}) *v = r.f64();
    b.points = r.u64();
    const char* names[] = {"tag", "reason", "method"};
    std::string* fields[] = {&b.tag, &b.reason, &b.method};
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t offset = r.u32(), length = r.u32();
      if (offset + length > strings.size())
        fail(record_name(i, b.cluster) + ": " + names[k] + " string at offset " + std::to_string(offset) +
                 " with length " + std::to_string(length) + " runs past the " + std::to_string(strings.size()) +
                 "-byte string table",
             path);
      fields[k]->assign(strings.substr(offset, length));
    }
    if (const std::string problem = record_problem(b); !problem.empty())
      fail(record_name(i, b.cluster) + " " + problem, path);
  }
  return cache;
}

}  // namespace psa::cache
