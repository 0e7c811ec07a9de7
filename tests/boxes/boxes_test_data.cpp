#include "boxes_test_data.hpp"

#include <cmath>
#include <numbers>
#include <random>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/hash.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/kitti.hpp"

namespace fs = std::filesystem;

namespace psa::test {
namespace {

struct Car {
  double cx, cy, yaw;
};

std::vector<Car> cars_of(unsigned seed) {
  const double d = std::numbers::pi / 180;
  return {{8, 4, (20 + 7.0 * seed) * d}, {-9, 5, (100 + 3.0 * seed) * d}, {12, -7, (5 + 11.0 * seed) * d}};
}

}  // namespace

std::string frame_name(int frame) {
  char name[16];
  std::snprintf(name, sizeof name, "%06d", frame);
  return name;
}

BoxScene box_scene(unsigned seed) {
  BoxScene s;
  auto add = [&](double x, double y, double z, std::int32_t label) {
    s.cloud.push_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z), 0.4f);
    s.labels.push_back(label);
  };
  for (int i = -40; i <= 40; ++i)
    for (int j = -40; j <= 40; ++j) add(0.5 * i, 0.5 * j, -1.7, -2);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, 0.01);
  const auto cars = cars_of(seed);
  for (std::size_t k = 0; k < cars.size(); ++k) {
    const Car& c = cars[k];
    const double cs = std::cos(c.yaw), sn = std::sin(c.yaw);
    // The two sides facing the sensor, 12 layers from 0.1 m above the ground up to 1.5 m.
    for (int layer = 0; layer < 12; ++layer)
      for (int i = 0; i <= 40; ++i) {
        const double t = i / 40.0;
        const double u[2] = {-2.1 + 4.2 * t, -2.1}, v[2] = {-0.9, -0.9 + 1.8 * t};
        for (int e = 0; e < 2; ++e)
          add(c.cx + cs * u[e] - sn * v[e] + noise(rng), c.cy + sn * u[e] + cs * v[e] + noise(rng),
              -1.6 + 0.12 * layer, static_cast<std::int32_t>(k));
      }
  }
  std::uniform_real_distribution<double> unit(-1, 1);
  for (int i = 0; i < 80; ++i) add(-5 + 0.6 * unit(rng), -10 + 0.6 * unit(rng), 0.3 + 0.3 * unit(rng), 3);
  for (int i = 0; i < 15; ++i) add(20 * unit(rng), 20 * unit(rng), -1.0, -1);
  return s;
}

void write_clusters(const fs::path& root, const fs::path& clusters, int frame, const std::vector<std::int32_t>& labels,
                    std::uint64_t params_hash) {
  const fs::path bin = root / "sequences/00/velodyne" / (frame_name(frame) + ".bin");
  cache::Provenance prov;
  prov.source = file_identity(bin);
  prov.params_hash = params_hash;
  cache::write_cluster_cache(clusters / "00" / (frame_name(frame) + ".clu"), labels, prov);
}

void make_box_dataset(const fs::path& root, const fs::path& clusters, int frames) {
  for (int f = 0; f < frames; ++f) {
    const BoxScene s = box_scene(static_cast<unsigned>(f));
    const std::string name = frame_name(f);
    data::write_kitti_bin(root / "sequences/00/velodyne" / (name + ".bin"), s.cloud);
    std::vector<data::GtBox> gt;
    for (const Car& c : cars_of(static_cast<unsigned>(f))) {
      data::GtBox g;
      g.box.cx = c.cx, g.box.cy = c.cy, g.box.cz = -0.95, g.box.l = 4.2, g.box.w = 1.8, g.box.h = 1.5, g.box.yaw = c.yaw;
      g.label = 10;
      g.name = "car";
      gt.push_back(g);
    }
    data::write_boxes_json(root / "sequences/00/boxes" / (name + ".json"), gt);
    write_clusters(root, clusters, f, s.labels);
  }
}

}  // namespace psa::test
