#pragma once
// JSON Lines files (one JSON value per line) as the training tools write them: appended and flushed per line, so
// a process killed mid-write leaves a torn last line. Readers of training logs (the resume truncation, the plot
// tool) share this parser.
#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

namespace psa::data {

// Every value of `file`, in order; blank lines are skipped and an unterminated last line that is not valid JSON
// (a torn write) is dropped. Throws psa::Error naming the file and the line for any other line that is not JSON.
std::vector<nlohmann::json> read_json_lines(const std::filesystem::path& file);

}  // namespace psa::data
