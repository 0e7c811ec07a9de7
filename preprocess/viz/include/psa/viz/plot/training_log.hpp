#pragma once
// A psa-train log.jsonl as columns for plotting: one row per line, one column per numeric key. Plain reading only
// (no torch), so the plot tool stays out of psa_trainer.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace psa::viz {

struct TrainingLog {
  std::vector<double> step;                            // the "step" of each row (row index + 1 where absent)
  std::map<std::string, std::vector<double>> columns;  // numeric key -> value per row (NaN where the row lacks it)

  std::size_t rows() const { return step.size(); }
  bool has(const std::string& key) const { return columns.count(key) != 0; }
  std::vector<std::string> keys() const;  // numeric keys, sorted
};

// Reads the log; a torn (unterminated, unparsable) last line is skipped, a malformed line elsewhere is a
// psa::Error naming the file and line number.
TrainingLog read_training_log(const std::filesystem::path& file);

}  // namespace psa::viz
