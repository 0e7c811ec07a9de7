// Ground-truth boxes JSON (../shared/data/real/*.boxes.json convention); what parses must round-trip.
#include "fuzz_target.hpp"
#include "psa/data/boxes_json.hpp"

PSA_FUZZ_TARGET(boxes_json) {
  psa::fuzz::expect_clean_rejection([&] {
    const auto boxes = psa::data::parse_boxes_json(input, "fuzz.json");
    const auto again = psa::data::parse_boxes_json(psa::data::boxes_to_json(boxes), "again.json");
    if (again.size() != boxes.size()) std::abort();
  });
}
