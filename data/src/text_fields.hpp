#pragma once
// Private helpers of the line-oriented text readers (KITTI label_2 and calib, poses.txt).
#include <algorithm>
#include <charconv>
#include <optional>
#include <string_view>
#include <system_error>
#include <vector>

namespace psa::data::detail {

// Whitespace-separated fields of one line.
inline std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

// The whole field as a number; nullopt for anything else.
inline std::optional<double> to_number(std::string_view field) {
  double value = 0;
  const char* end = field.data() + field.size();
  const char* begin = field.data();
  if (begin != end && *begin == '+') ++begin;  // from_chars rejects a leading '+', which printf-style writers may emit
  const auto [ptr, ec] = std::from_chars(begin, end, value);
  if (ec != std::errc() || ptr != end) return std::nullopt;
  return value;
}

// Each line of `text` with its 1-based number.
template <typename Each>
void for_each_line(std::string_view text, Each each) {
  std::size_t start = 0;
  int number = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find('\n', start), text.size());
    ++number;
    each(text.substr(start, end - start), number);
    if (end == text.size()) break;
    start = end + 1;
  }
}

}  // namespace psa::data::detail
