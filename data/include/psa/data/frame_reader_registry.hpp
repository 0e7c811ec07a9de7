#pragma once
// Extra frame readers plugged into read_frame() at run time. PCD and PLY need PCL, which must not leak into
// psa_data (the trainer links psa_data without PCL), so psa_data_pcl registers its readers here when linked.
#include <functional>

#include "psa/data/frame.hpp"

namespace psa::data {

// Reads the cloud (and labels, if the file carries them) of `ref`; read_frame() does the common checks after.
using FrameFileReader = std::function<Frame(const FrameRef& ref)>;

// Installs (or replaces) the reader for `format`. Thread-safe.
void register_frame_reader(FrameFormat format, FrameFileReader reader);
// The registered reader, or an empty function when none is.
FrameFileReader registered_frame_reader(FrameFormat format);

}  // namespace psa::data
