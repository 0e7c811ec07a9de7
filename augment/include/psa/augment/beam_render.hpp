#pragma once
// Beam-pattern re-rendering (LiDomAug-style, as PSA-SSL does it): the scene is projected into the range image of a
// target sensor (H rings x W columns), the nearest point wins each pixel (a z-buffer; its intensity and cluster
// id travel with it), and every filled pixel is projected back to one point at the pixel's angles and the
// winner's range. Box centres go through the same mapping; sizes and headings are unchanged.
#include <cstdint>
#include <vector>

#include "psa/augment/scene.hpp"
#include "psa/data/sensor_model.hpp"

namespace psa::augment {

enum class PixelSampling {
  centre,  // back-project at the target's beam elevation and the column centre (correct; default)
  corner,  // the reference code's quirk: uniform rows over the nominal FoV, truncated indices,
           // back-projection at each pixel's top/left grid angle
};

enum class BoxCentreMode {
  snap,           // through the same mapping as the points: angles snapped, range kept (reference, default)
  follow_points,  // moved by the mean displacement of its cluster's rendered points (snap when none survive),
                  // so the box moves with its points rather than on its own
  keep,           // unchanged
};

struct RenderParams {
  double height_offset_m = 0;  // virtual sensor height minus source sensor height, metres (+ = higher)
  PixelSampling sampling = PixelSampling::centre;  // where points land inside their pixel
  BoxCentreMode box_centres = BoxCentreMode::snap;  // how box centres follow the re-rendering
  // Rows from the scene's ring channel instead of from elevation: only meaningful when the target is the sensor
  // that recorded the scene and the height is unchanged. Real beams wander in elevation with azimuth (KITTI:
  // over half the points lie nearer a neighbouring beam's mean elevation), so an identity re-rendering by
  // elevation merges rings; rings out of the target's range are dropped. Ignored when the scene has no rings.
  bool rows_from_source_rings = false;
};

// One rendering, as indices into the source scene plus the new positions.
struct Rendering {
  std::vector<std::uint32_t> source;  // per output point: index of the source point that won its pixel
  std::vector<float> x, y, z;         // per output point: back-projected position, source sensor frame
  std::vector<std::uint16_t> ring;    // per output point: target ring (row)
  std::vector<std::uint32_t> pixel;   // per output point: row * W + column, ascending
  std::vector<Box3D> boxes;           // per source box: the box with its centre snapped (or unchanged)
  int rows = 0, columns = 0;          // H and W of the target range image
};

// Renders `scene` into `sensor`. Throws psa::Error on an invalid scene (empty, NaN, size mismatch) and
// psa::UsageError on a non-finite height offset or a sensor without beams.
Rendering render_beam_pattern(const Scene& scene, const data::SensorModel& sensor, const RenderParams& params = {});

// The rendering as a scene: the winners' intensity and cluster id, ring = target ring, time dropped.
Scene to_scene(const Scene& source, const Rendering& rendering);

}  // namespace psa::augment
