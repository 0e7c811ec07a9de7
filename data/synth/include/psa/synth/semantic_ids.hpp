#pragma once
// Raw SemanticKITTI class ids (semantic-kitti-api's semantic-kitti.yaml) used by the synthetic scenes, and the class
// groups the generator and its checks need.
#include <cstdint>
#include <string_view>

namespace psa::synth::semantic {

inline constexpr std::uint16_t unlabeled = 0;
inline constexpr std::uint16_t outlier = 1;
inline constexpr std::uint16_t car = 10;
inline constexpr std::uint16_t bicycle = 11;
inline constexpr std::uint16_t bus = 13;
inline constexpr std::uint16_t truck = 18;
inline constexpr std::uint16_t person = 30;
inline constexpr std::uint16_t bicyclist = 31;
inline constexpr std::uint16_t road = 40;
inline constexpr std::uint16_t parking = 44;
inline constexpr std::uint16_t sidewalk = 48;
inline constexpr std::uint16_t other_ground = 49;
inline constexpr std::uint16_t building = 50;
inline constexpr std::uint16_t fence = 51;
inline constexpr std::uint16_t other_structure = 52;
inline constexpr std::uint16_t lane_marking = 60;
inline constexpr std::uint16_t vegetation = 70;
inline constexpr std::uint16_t trunk = 71;
inline constexpr std::uint16_t terrain = 72;
inline constexpr std::uint16_t pole = 80;
inline constexpr std::uint16_t traffic_sign = 81;
inline constexpr std::uint16_t moving_car = 252;
inline constexpr std::uint16_t moving_bicyclist = 253;
inline constexpr std::uint16_t moving_person = 254;
inline constexpr std::uint16_t moving_bus = 257;
inline constexpr std::uint16_t moving_truck = 258;

// The six ground classes of the strict ground-segmentation protocol (../shared/data/real/README.md).
constexpr bool is_ground(std::uint16_t id) {
  return id == road || id == parking || id == sidewalk || id == other_ground || id == lane_marking || id == terrain;
}

// The moving variant of a class (252-259), or the class itself when SemanticKITTI has none.
constexpr std::uint16_t moving_variant(std::uint16_t id) {
  switch (id) {
    case car: return moving_car;
    case bicyclist: return moving_bicyclist;
    case person: return moving_person;
    case bus: return moving_bus;
    case truck: return moving_truck;
    default: return id;
  }
}

}  // namespace psa::synth::semantic
