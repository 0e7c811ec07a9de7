#include "psa/viz/plot/training_log.hpp"

#include <cmath>
#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::viz {

std::vector<std::string> TrainingLog::keys() const {
  std::vector<std::string> out;
  for (const auto& [k, v] : columns) out.push_back(k);
  return out;
}

TrainingLog read_training_log(const std::filesystem::path& file) {
  const std::string text = read_file(file);
  TrainingLog log;
  std::size_t begin = 0, line_number = 0;
  while (begin < text.size()) {
    ++line_number;
    const std::size_t end = text.find('\n', begin);
    const bool terminated = end != std::string::npos;
    const std::string line = text.substr(begin, terminated ? end - begin : std::string::npos);
    begin = terminated ? end + 1 : text.size();
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    nlohmann::json record;
    try {
      record = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception& e) {
      if (!terminated) break;  // the line a killed trainer was writing
      throw Error("log line " + std::to_string(line_number) + " is not JSON", {file.string(), ""});
    }
    if (!record.is_object()) throw Error("log line " + std::to_string(line_number) + " is not a JSON object", {file.string(), ""});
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
