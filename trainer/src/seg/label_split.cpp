#include "psa/trainer/seg/label_split.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/data/dataset.hpp"

namespace psa::trainer::seg {

std::string resolve_learning_map(const std::string& configured, const std::vector<data::FrameRef>& frames) {
  if (configured != "auto") return configured;
  if (frames.empty()) return "semantickitti";
  switch (data::resolve_frame_format(frames.front())) {
    case data::FrameFormat::nuscenes: return "nuscenes";
    case data::FrameFormat::waymo: return "waymo";
    default: return "semantickitti";
  }
}

int label_interval(const std::string& dataset, double percent) {
  if (!(percent > 0 && percent <= 100))
    throw UsageError("labels percent must lie in (0, 100], got " + std::to_string(percent));
  double full_interval = 0;  // the interval that gives 1 %
  if (dataset == "semantickitti" || dataset == "nuscenes")
    full_interval = 100;
  else if (dataset == "waymo")
    full_interval = 15;  // the Waymo seg-labelled frames are a subset; every 15th of them is the paper's 1 %
  else
    throw UsageError("no label-split rule for dataset '" + dataset + "' (known: semantickitti, nuscenes, waymo)");
  return std::max(1, static_cast<int>(std::lround(full_interval / percent)));
}

std::string sequence_of(const std::string& frame_id) {
  const std::size_t slash = frame_id.find('/');
  return slash == std::string::npos ? std::string() : frame_id.substr(0, slash);
}

std::string sequence_name(int sequence) {
  char name[16];
  std::snprintf(name, sizeof name, "%02d", sequence);
  return name;
}

LabelSplit select_label_split(const std::vector<data::FrameRef>& frames, const LabelSplitParams& params) {
  LabelSplit split;
  if (params.interval < 0) throw UsageError("label split interval must be >= 0, got " + std::to_string(params.interval));
  split.interval = params.interval > 0 ? params.interval : label_interval(params.dataset, params.percent);
  std::string current_sequence;
  std::size_t position = 0;  // frame index within the current sequence
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const std::string seq = sequence_of(frames[i].id);
    if (i == 0 || seq != current_sequence) {
      if (i > 0 && seq < current_sequence)
        throw Error("frame list is not sorted by id: '" + frames[i].id + "' follows '" + frames[i - 1].id + "'");
      current_sequence = seq;
      position = 0;
    }
    if (position % static_cast<std::size_t>(split.interval) == 0) split.frames.push_back(i);
    ++position;
  }
  return split;
}

std::vector<data::FrameRef> filter_sequences(const std::vector<data::FrameRef>& frames, const std::vector<int>& sequences) {
  if (sequences.empty()) return frames;
  std::vector<std::string> names;
  for (int s : sequences) names.push_back(sequence_name(s));
  std::vector<data::FrameRef> out;
  for (const data::FrameRef& f : frames) {
    const std::string seq = sequence_of(f.id);
    for (const std::string& n : names)
      if (seq == n) {
        out.push_back(f);
        break;
      }
  }
  return out;
}

std::string label_split_text(const std::vector<data::FrameRef>& frames, const LabelSplit& split, const LabelSplitParams& params) {
  std::ostringstream out;
  out << "# psa-finetune label split\n# dataset " << params.dataset << "\n# percent " << params.percent << "\n# interval "
      << split.interval << "\n# frames " << split.frames.size() << " of " << frames.size() << "\n";
  for (std::size_t i : split.frames) {
    if (i >= frames.size()) throw Error("label split index " + std::to_string(i) + " is outside the " + std::to_string(frames.size()) + " frames");
    out << frames[i].id << "\n";
  }
  return out.str();
}

std::vector<std::string> read_label_split_ids(const std::filesystem::path& file) {
  std::istringstream in(read_file(file));
  std::vector<std::string> ids;
  std::string line;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    ids.push_back(line);
  }
  return ids;
}

}  // namespace psa::trainer::seg
