// NumPy .npy parsing in memory, the element conversions, and the Waymo readers that sit on top.
#include "fuzz_target.hpp"
#include "psa/data/npy.hpp"
#include "psa/data/waymo.hpp"

PSA_FUZZ_TARGET(npy) {
  psa::fuzz::expect_clean_rejection([&] {
    const auto array = psa::data::parse_npy(input, "fuzz.npy");
    if (array.payload.size() != array.element_count() * array.dtype.item_size) std::abort();
    psa::fuzz::expect_clean_rejection([&] { (void)psa::data::npy_to_float32(array); });
    psa::fuzz::expect_clean_rejection([&] { (void)psa::data::npy_to_int64(array, "fuzz.npy"); });
    // What parses must survive a round trip unchanged.
    const auto again = psa::data::parse_npy(psa::data::encode_npy(array), "again.npy");
    if (again.shape != array.shape || again.payload != array.payload || !(again.dtype == array.dtype)) std::abort();
  });
  const auto path = psa::fuzz::write_scratch("frame.npy", input);
  psa::fuzz::expect_clean_rejection([&] { (void)psa::data::read_waymo_npy(path); });
  psa::fuzz::expect_clean_rejection([&] { (void)psa::data::read_waymo_labels(path); });
}
