#include "pretrain_test_data.hpp"

#include <algorithm>
#include <cstring>
#include <map>
#include <random>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/data/frame.hpp"

namespace fs = std::filesystem;

namespace psa::trainer::test_data {
namespace {

void put_float(std::string& out, float v) {
  char b[4];
  std::memcpy(b, &v, 4);
  out.append(b, 4);
}

template <typename T>
void put_vector(std::string& out, const std::vector<T>& v) {
  const std::uint64_t n = v.size();
  out.append(reinterpret_cast<const char*>(&n), sizeof n);
  if (!v.empty()) out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

void put_voxels(std::string& out, const Voxelization& v) {
  put_vector(out, v.coordinates);
  put_vector(out, v.features);
  put_vector(out, v.representative);
  put_vector(out, v.point_to_voxel);
}

}  // namespace

void write_caches(const fs::path& frame_file, const std::vector<std::int32_t>& labels, const fs::path& cluster_file,
                  const fs::path& box_file, const std::vector<std::int32_t>& rejected) {
  psa::data::FrameRef ref;
  ref.points = frame_file;
  ref.format = psa::data::FrameFormat::kitti;
  const auto frame = psa::data::read_frame(ref);
  cache::Provenance prov;
  prov.source = file_identity(frame_file);
  const auto cluster_header = cache::write_cluster_cache(cluster_file, labels, prov);

  // Axis-aligned extents of each cluster's points.
  std::map<std::int32_t, std::array<double, 7>> extent;  // min x, y, z, max x, y, z, count
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0) continue;
    auto [it, fresh] = extent.try_emplace(labels[i], std::array<double, 7>{1e9, 1e9, 1e9, -1e9, -1e9, -1e9, 0});
    auto& e = it->second;
    const double p[3] = {frame.cloud.x[i], frame.cloud.y[i], frame.cloud.z[i]};
    for (int k = 0; k < 3; ++k) {
      e[k] = std::min(e[k], p[k]);
      e[3 + k] = std::max(e[3 + k], p[k]);
    }
    e[6] += 1;
  }
  std::vector<cache::BoxRecord> records;
  for (const auto& [id, e] : extent) {
    cache::BoxRecord r;
    r.cluster = id;
    r.box = {(e[0] + e[3]) / 2, (e[1] + e[4]) / 2, (e[2] + e[5]) / 2, std::max(e[3] - e[0], 0.05),
             std::max(e[4] - e[1], 0.05), std::max(e[5] - e[2], 0.05), 0.0};
    r.points = static_cast<std::uint64_t>(e[6]);
    r.method = "axis-aligned-test";
    if (std::find(rejected.begin(), rejected.end(), id) != rejected.end()) {
      r.tag = "too_few_pts";
      r.reason = "rejected by the test";
    }
    records.push_back(r);
  }
  cache::Provenance box_prov;
  box_prov.source = prov.source;
  box_prov.dependency_hash = cache::content_id(cluster_header);
  cache::write_box_cache(box_file, labels.size(), records, box_prov);
}

TinyDataset write_tiny_dataset(const fs::path& root, const std::vector<TinyFrame>& frames, std::uint64_t seed) {
  TinyDataset out;
  out.paths = {root / "frames", root / "clusters", root / "boxes"};
  fs::create_directories(out.paths.dataset);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> unit(-0.5f, 0.5f), intensity(0.f, 1.f);
  for (const auto& f : frames) {
    std::string bytes;
    std::vector<std::int32_t> labels;
    const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(f.ground_points))));
    for (int g = 0; g < f.ground_points; ++g) {
      // A 0.4 m ground grid around the sensor, 1.7 m below it.
      put_float(bytes, static_cast<float>(g % side - side / 2) * 0.4f);
      put_float(bytes, static_cast<float>(g / side - side / 2) * 0.4f);
      put_float(bytes, -1.7f);
      put_float(bytes, intensity(rng));
      labels.push_back(cache::kGroundLabel);
    }
    std::vector<std::int32_t> rejected;
    for (std::size_t c = 0; c < f.clusters.size(); ++c) {
      const auto& cl = f.clusters[c];
      for (int p = 0; p < cl.points; ++p) {
        put_float(bytes, cl.cx + unit(rng));
        put_float(bytes, cl.cy + unit(rng));
        put_float(bytes, -1.0f + unit(rng));
        put_float(bytes, intensity(rng));
        labels.push_back(static_cast<std::int32_t>(c));
      }
      if (!cl.accepted) rejected.push_back(static_cast<std::int32_t>(c));
    }
    const fs::path frame_file = out.paths.dataset / (f.name + ".bin");
    write_file_atomic(frame_file, bytes);
    write_caches(frame_file, labels, out.paths.clusters / (f.name + ".clu"), out.paths.boxes / (f.name + ".box"),
                 rejected);
    out.frame_files.push_back(frame_file);
  }
  return out;
}

void write_caches_from_instances(const fs::path& frame_file, const fs::path& cluster_file, const fs::path& box_file) {
  psa::data::FrameRef ref;
  ref.points = frame_file;
  ref.labels = fs::path(frame_file).replace_extension(".label");
  ref.format = psa::data::FrameFormat::semantickitti;
  const auto frame = psa::data::read_frame(ref);
  std::vector<std::int32_t> labels(frame.cloud.size(), cache::kNoiseLabel);
  std::map<std::uint32_t, std::int32_t> cluster_of;  // (semantic << 16 | instance) -> compact cluster id
  std::map<std::int32_t, int> sizes;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const auto instance = frame.labels->instance[i];
    if (instance == 0) continue;
    const std::uint32_t key = static_cast<std::uint32_t>(frame.labels->semantic[i]) << 16 | instance;
    const auto [it, fresh] = cluster_of.try_emplace(key, static_cast<std::int32_t>(cluster_of.size()));
    labels[i] = it->second;
    ++sizes[it->second];
  }
  std::vector<std::int32_t> rejected;
  for (const auto& [id, n] : sizes)
    if (n < 10) rejected.push_back(id);
  write_caches(frame_file, labels, cluster_file, box_file, rejected);
}

fs::path write_pipeline(const fs::path& path, const std::string& steps_flow) {
  write_file_atomic(path, "view_augmentations: " + steps_flow + "\n");
  return path;
}

PretrainDataParams plain_params(const fs::path& empty_pipeline) {
  PretrainDataParams p;
  p.lidar_aug = "off";
  p.pipeline_yaml = empty_pipeline.string();
  p.max_voxels = 0;
  p.format = "kitti";
  return p;
}

std::string serialize_scene(const PretrainBatch& batch, std::int64_t scene) {
  std::string out;
  for (const PretrainView* view : {&batch.query, &batch.key}) {
    const auto s = static_cast<std::size_t>(scene);
    put_voxels(out, view->scenes[s]);
    const auto begin = static_cast<std::size_t>(view->voxel_offset[s]), end = static_cast<std::size_t>(view->voxel_offset[s + 1]);
    put_vector(out, std::vector<std::int32_t>(view->voxel_cluster.begin() + static_cast<std::ptrdiff_t>(begin),
                                              view->voxel_cluster.begin() + static_cast<std::ptrdiff_t>(end)));
    put_vector(out, std::vector<float>(view->voxel_box.begin() + static_cast<std::ptrdiff_t>(begin * kBoxValues),
                                       view->voxel_box.begin() + static_cast<std::ptrdiff_t>(end * kBoxValues)));
  }
  out += batch.frame_id[static_cast<std::size_t>(scene)];
  return out;
}

std::string serialize(const PretrainBatch& batch) {
  std::string out;
  for (const PretrainView* view : {&batch.query, &batch.key}) {
    for (const auto& v : view->scenes) put_voxels(out, v);
    put_vector(out, view->voxel_segment);
    put_vector(out, view->voxel_box);
    put_vector(out, view->segment_box);
    put_vector(out, view->voxel_cluster);
    put_vector(out, view->voxel_offset);
  }
  put_vector(out, batch.segment_scene);
  put_vector(out, batch.segment_cluster);
  put_vector(out, batch.sample_index);
  for (const auto& id : batch.frame_id) out += id + '\n';
  const std::int64_t scalars[] = {batch.segment_count, batch.epoch, batch.batch_in_epoch, batch.replacements,
                                  batch.skipped_bad};
  out.append(reinterpret_cast<const char*>(scalars), sizeof scalars);
  return out;
}

}  // namespace psa::trainer::test_data
