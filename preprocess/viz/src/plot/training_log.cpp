#include "psa/viz/plot/training_log.hpp"

#include <cmath>
#include <nlohmann/json.hpp>

#include "psa/common/error.hpp"
#include "psa/data/json_lines.hpp"

namespace psa::viz {

std::vector<std::string> TrainingLog::keys() const {
  std::vector<std::string> out;
  for (const auto& [k, v] : columns) out.push_back(k);
  return out;
}

TrainingLog read_training_log(const std::filesystem::path& file) {
  TrainingLog log;
  std::size_t record_number = 0;
  for (const nlohmann::json& record : data::read_json_lines(file)) {
    ++record_number;
    if (!record.is_object()) throw Error("log record " + std::to_string(record_number) + " is not a JSON object", {file.string(), ""});
    const std::size_t row = log.step.size();
    const auto step = record.find("step");
    log.step.push_back(step != record.end() && step->is_number() ? step->get<double>() : static_cast<double>(row + 1));
    for (const auto& [key, value] : record.items()) {
      if (!value.is_number() || key == "step") continue;
      auto& column = log.columns[key];
      column.resize(row, std::nan(""));  // a key first seen late is missing in the earlier rows
      column.push_back(value.get<double>());
    }
    for (auto& [key, column] : log.columns) column.resize(row + 1, std::nan(""));
  }
  return log;
}

}  // namespace psa::viz
