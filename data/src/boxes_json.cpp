#include "psa/data/boxes_json.hpp"

#include <cmath>
#include <limits>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::data {
namespace {

using nlohmann::json;

std::array<double, 3> read_triple(const json& box, const char* key, std::size_t index, const std::string& source) {
  const std::string where = "box " + std::to_string(index) + ": ";
  if (!box.contains(key)) throw Error(where + "missing \"" + key + "\"", {source, ""});
  const json& v = box[key];
  if (!v.is_array() || v.size() != 3)
    throw Error(where + "\"" + key + "\" must be a list of 3 numbers", {source, ""});
  std::array<double, 3> out{};
  for (std::size_t k = 0; k < 3; ++k) {
    if (!v[k].is_number()) throw Error(where + "\"" + key + "\" must be a list of 3 numbers", {source, ""});
    out[k] = v[k].get<double>();
    if (!std::isfinite(out[k])) throw Error(where + "\"" + key + "\" has a non-finite value", {source, ""});
  }
  return out;
}

std::int64_t read_count(const json& box, std::initializer_list<const char*> keys) {
  for (const char* k : keys)
    if (box.contains(k) && box[k].is_number_integer()) return box[k].get<std::int64_t>();
  return -1;
}

}  // namespace

std::vector<GtBox> parse_boxes_json(std::string_view text, const std::string& source) {
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {
    // parse_error for bad syntax, out_of_range for a number that overflows a double ("1e400"): both bad input.
    throw Error(std::string("invalid JSON: ") + e.what(), {source, ""});
  }
  if (!doc.is_object() || !doc.contains("boxes") || !doc["boxes"].is_array())
    throw Error("a boxes file needs a top-level \"boxes\" list", {source, ""});
  std::vector<GtBox> out;
  out.reserve(doc["boxes"].size());
  std::size_t index = 0;
  for (const json& b : doc["boxes"]) {
    if (!b.is_object()) throw Error("box " + std::to_string(index) + " is not an object", {source, ""});
    const auto c = read_triple(b, "center", index, source);
    const auto s = read_triple(b, "lwh", index, source);
    if (s[0] < 0 || s[1] < 0 || s[2] < 0)
      throw Error("box " + std::to_string(index) + ": negative size in \"lwh\"", {source, ""});
    if (!b.contains("yaw") || !b["yaw"].is_number() || !std::isfinite(b["yaw"].get<double>()))
      throw Error("box " + std::to_string(index) + ": missing or invalid \"yaw\"", {source, ""});
    GtBox g;
    g.box = {c[0], c[1], c[2], s[0], s[1], s[2], b["yaw"].get<double>()};
    if (b.contains("label") && b["label"].is_number_integer()) {
      const auto label = b["label"].get<std::int64_t>();
      // -1 marks an unknown class in the real files; anything that does not fit an int would be truncated.
      if (label < std::numeric_limits<int>::min() || label > std::numeric_limits<int>::max())
        throw Error("box " + std::to_string(index) + ": label " + std::to_string(label) + " does not fit an int",
                    {source, ""});
      g.label = static_cast<int>(label);
    }
    g.instance = read_count(b, {"instance"});
    g.points = read_count(b, {"points", "num_pts_in_box_here", "num_lidar_pts_info"});
    if (b.contains("name") && b["name"].is_string()) g.name = b["name"].get<std::string>();
    out.push_back(std::move(g));
    ++index;
  }
  return out;
}

std::vector<GtBox> read_boxes_json(const std::filesystem::path& path) {
  return parse_boxes_json(read_file(path), path.string());
}

std::string boxes_to_json(const std::vector<GtBox>& boxes, const json& extra) {
  // ordered_json keeps the documented key order, so files diff cleanly and hash identically.
  nlohmann::ordered_json doc = nlohmann::ordered_json::object();
  doc["box_convention"] = "center=geometric centre, lwh=[length along yaw, width, height], yaw about +z from +x";
  for (auto it = extra.begin(); it != extra.end(); ++it) doc[it.key()] = it.value();
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const auto& g : boxes) {
    nlohmann::ordered_json b;
    b["center"] = {g.box.cx, g.box.cy, g.box.cz};
    b["lwh"] = {g.box.l, g.box.w, g.box.h};
    b["yaw"] = g.box.yaw;
    b["label"] = g.label;
    b["instance"] = g.instance;
    b["points"] = g.points;
    b["name"] = g.name;
    list.push_back(std::move(b));
  }
  doc["boxes"] = std::move(list);
  return doc.dump(1) + "\n";
}

void write_boxes_json(const std::filesystem::path& path, const std::vector<GtBox>& boxes, const json& extra) {
  write_file_atomic(path, boxes_to_json(boxes, extra));
}

}  // namespace psa::data
