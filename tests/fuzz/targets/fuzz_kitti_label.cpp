// KITTI label_2 text; what parses must write and parse back to the same text, and convert to LiDAR boxes.
#include "fuzz_target.hpp"
#include "psa/data/gt_boxes.hpp"
#include "psa/data/kitti_object.hpp"

PSA_FUZZ_TARGET(kitti_label) {
  psa::fuzz::expect_clean_rejection([&] {
    const auto objects = psa::data::parse_kitti_label(input, "fuzz.txt");
    const std::string text = psa::data::kitti_label_to_text(objects);
    if (psa::data::kitti_label_to_text(psa::data::parse_kitti_label(text, "again.txt")) != text) std::abort();
    psa::data::KittiCalib calib;
    calib.Tr_velo_to_cam << 0, -1, 0, 0, 0, 0, -1, 0, 1, 0, 0, 0;
    for (auto& p : calib.P) p << 700, 0, 600, 0, 0, 700, 180, 0, 0, 0, 1, 0;
    (void)psa::data::kitti_objects_to_gt_boxes(objects, calib);
    for (const auto& o : objects) (void)psa::data::project_to_image_box(o, calib);
  });
}
