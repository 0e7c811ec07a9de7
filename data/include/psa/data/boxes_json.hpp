#pragma once
// Ground-truth 3-D boxes as JSON, in the convention of ../shared/data/real/*.boxes.json:
//   {"boxes": [{"center": [x, y, z], "lwh": [l, w, h], "yaw": a, "label": 10, "instance": 7, "points": 812,
//               "name": "car"}, ...]}
// center is the geometric centre in the LiDAR frame (metres), lwh the length along the heading, width and
// height, yaw the heading about +z from +x (radians). The reader also accepts the real files' point-count
// key "num_pts_in_box_here" and a null or missing name/instance.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "psa/common/box3d.hpp"

namespace psa::data {

struct GtBox {
  Box3D box;                 // geometry in the LiDAR frame
  int label = 0;             // class id (raw SemanticKITTI id for psa-synth, dataset class index otherwise)
  std::int64_t instance = -1;  // instance id within the sequence (SemanticKITTI label >> 16); -1 if unknown
  std::int64_t points = -1;  // number of points of the instance in this frame; -1 if unknown
  std::string name;          // class name, empty if unknown
};

// Parses a boxes document; `ctx` names the file in errors. Throws psa::Error on malformed JSON, a missing
// "boxes" list, or a box whose center/lwh are not 3 finite numbers, whose sizes are negative or yaw is missing.
std::vector<GtBox> parse_boxes_json(std::string_view text, const std::string& source = "");
std::vector<GtBox> read_boxes_json(const std::filesystem::path& path);

// Serialises boxes; `extra` members (e.g. {"frame": "00/000012"}) are added at the top level.
// Output is deterministic: keys in a fixed order, numbers in shortest round-trip form.
std::string boxes_to_json(const std::vector<GtBox>& boxes, const nlohmann::json& extra = nlohmann::json::object());
// Writes boxes_to_json atomically.
void write_boxes_json(const std::filesystem::path& path, const std::vector<GtBox>& boxes,
                      const nlohmann::json& extra = nlohmann::json::object());

}  // namespace psa::data
