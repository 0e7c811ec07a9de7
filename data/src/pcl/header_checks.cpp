#include "header_checks.hpp"

#include <cctype>
#include <cstdint>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "psa/common/error.hpp"

namespace psa::data::detail {
namespace {

constexpr std::size_t kMaxHeaderBytes = 1 << 20;  // far above any real header; bounds the scan of a junk file

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& why) {
  throw Error(why, {path.string(), ""});
}

std::vector<std::string> split(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string t; in >> t;) out.push_back(t);
  return out;
}

// Words separated by runs of spaces and tabs only (how PCL's PLY reader splits obj_info lines).
std::vector<std::string> split_at_spaces_and_tabs(const std::string& line) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

std::optional<std::uint64_t> parse_count(const std::string& s) {
  if (s.empty() || s.size() > 19) return std::nullopt;
  std::uint64_t v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return std::nullopt;
    v = v * 10 + static_cast<std::uint64_t>(c - '0');
  }
  return v;
}

std::uint64_t count_or_fail(const std::filesystem::path& path, const std::string& s, const std::string& what) {
  const auto v = parse_count(s);
  if (!v) fail(path, what + " '" + s + "' is not a non-negative integer");
  return *v;
}

// a * b, or nullopt on overflow.
std::optional<std::uint64_t> times(std::uint64_t a, std::uint64_t b) {
  if (a != 0 && b > std::numeric_limits<std::uint64_t>::max() / a) return std::nullopt;
  return a * b;
}

// Reads header lines up to and including the one starting with `last_keyword`; returns them and the byte
// offset just after that line.
struct HeaderLines {
  std::vector<std::string> lines;         // without a trailing '\r'
  std::vector<bool> raw_empty;            // the line had no byte at all before the '\r' was taken off
  std::uint64_t body_offset = 0;
  std::uint64_t file_size = 0;
};

HeaderLines read_header(const std::filesystem::path& path, const std::string& last_keyword, const char* format) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) fail(path, "file does not exist");
  if (std::filesystem::is_directory(status)) fail(path, "is a directory, expected a file");
  HeaderLines h;
  h.file_size = std::filesystem::file_size(path, ec);
  std::ifstream in(path, std::ios::binary);
  if (!in || ec) fail(path, "cannot open for reading");
  std::string line;
  while (std::getline(in, line)) {
    h.body_offset += line.size() + 1;
    if (h.body_offset > kMaxHeaderBytes) break;
    h.raw_empty.push_back(line.empty());
    if (!line.empty() && line.back() == '\r') line.pop_back();
    h.lines.push_back(line);
    const auto words = split(line);
    if (!words.empty() && words[0] == last_keyword) {
      h.body_offset = std::min(h.body_offset, h.file_size);
      return h;
    }
  }
  fail(path, std::string("not a ") + format + " file: no '" + last_keyword + "' line ends the header");
}

// The PCD header keywords besides VERSION (which PCL reads and ignores).
constexpr const char* kPcdKeywords[] = {"FIELDS", "COLUMNS", "SIZE",      "TYPE",   "COUNT",
                                        "WIDTH",  "HEIGHT",  "VIEWPOINT", "POINTS", "DATA"};

// PCL's PCD header loop does not stop at DATA: it goes on reading lines, skipping empty and '#' lines and taking
// any line whose first word *starts with* a keyword as more header. Binary data that begins like "COLUMNS..."
// thus redefines the fields after the sizes were read, and PCL then reads with garbage sizes (found by fuzzing:
// a 0x2020202020202020-byte allocation). Such a file is refused here, since no PCD writer produces it.
void check_nothing_after_data_reads_as_header(const std::filesystem::path& path, std::uint64_t body_offset) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(body_offset));
  std::string line;
  std::uint64_t scanned = 0;
  while (scanned < kMaxHeaderBytes && std::getline(in, line)) {
    scanned += line.size() + 1;
    if (line.empty()) continue;
    const auto words = split(line);
    if (words.empty()) return;  // PCL stops at a line of blanks
    const std::string& first = words[0];
    if (first[0] == '#' || first.rfind("VERSION", 0) == 0) continue;  // skipped by PCL, which reads on
    for (const char* keyword : kPcdKeywords)
      if (first.rfind(keyword, 0) == 0)
        fail(path, "corrupt PCD: the data after the DATA line starts with '" + std::string(keyword) +
                       "', which PCL would read as another header line");
    return;
  }
}

using PcdEntries = std::map<std::string, std::vector<std::string>>;

// The header's keyword lines, each keyword once (COLUMNS read as FIELDS), its values after it.
PcdEntries pcd_entries(const std::filesystem::path& path, const HeaderLines& h) {
  PcdEntries entries;
  for (std::size_t i = 0; i < h.lines.size(); ++i) {
    const std::string& line = h.lines[i];
    auto words = split(line);
    // PCL skips empty lines but ends its header at a line of blanks (a lone '\r' or '\v' included) and then reads
    // fields it never got (a null dereference; found by fuzzing).
    if (words.empty() && !h.raw_empty[i])
      fail(path, "PCD header line " + std::to_string(i + 1) + " holds only blanks (PCL would end the header there)");
    if (words.empty() || words[0][0] == '#') continue;
    bool known = words[0] == "VERSION";
    for (const char* k : kPcdKeywords) known = known || words[0] == k;
    if (!known) fail(path, "not a PCD file: unexpected header line '" + line + "'");
    const std::string key = words[0] == "COLUMNS" ? "FIELDS" : words[0];
    // PCL acts on each line as it comes (POINTS sizes its buffer by the SIZE/COUNT seen so far), so a repeated
    // keyword makes it use values this check never compared (found by fuzzing: a 46-petabyte allocation).
    if (entries.count(key)) fail(path, "PCD header repeats " + key + " (line " + std::to_string(i + 1) + ")");
    words.erase(words.begin());
    entries[key] = std::move(words);
  }
  return entries;
}

const std::vector<std::string>& need(const std::filesystem::path& path, const PcdEntries& entries, const char* key) {
  const auto it = entries.find(key);
  if (it == entries.end() || it->second.empty()) fail(path, std::string("PCD header lacks ") + key);
  return it->second;
}

// Bytes and values of one point, from FIELDS, SIZE, TYPE and COUNT.
struct PcdPointLayout {
  std::uint64_t point_step = 0;        // bytes per point in the binary forms
  std::uint64_t values_per_point = 0;  // numbers per point in the ascii form
};

PcdPointLayout pcd_point_layout(const std::filesystem::path& path, const PcdEntries& entries) {
  const auto& fields = need(path, entries, "FIELDS");
  const auto& sizes = need(path, entries, "SIZE");
  const auto& types = need(path, entries, "TYPE");
  const std::vector<std::string> ones(fields.size(), "1");
  const auto count_entry = entries.find("COUNT");
  const auto& counts = count_entry != entries.end() ? count_entry->second : ones;
  if (sizes.size() != fields.size() || types.size() != fields.size() || counts.size() != fields.size())
    fail(path, "PCD header has " + std::to_string(fields.size()) + " FIELDS but " + std::to_string(sizes.size()) +
                   " SIZE, " + std::to_string(types.size()) + " TYPE and " + std::to_string(counts.size()) +
                   " COUNT entries");
  PcdPointLayout layout;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    const std::uint64_t size = count_or_fail(path, sizes[i], "SIZE");
    const std::uint64_t count = count_or_fail(path, counts[i], "COUNT");
    const std::string& type = types[i];
    const bool ok = (type == "F" && (size == 4 || size == 8)) ||
                    ((type == "I" || type == "U") && (size == 1 || size == 2 || size == 4 || size == 8));
    if (!ok || count == 0 || count > 1'000'000)
      fail(path, "PCD field '" + fields[i] + "' has an unsupported TYPE " + type + " / SIZE " + sizes[i] + " / COUNT " +
                     counts[i]);
    layout.point_step += size * count;
    layout.values_per_point += count;
  }
  return layout;
}

// POINTS, which must equal WIDTH x HEIGHT (HEIGHT 1 and POINTS = WIDTH x HEIGHT when absent).
std::uint64_t pcd_point_count(const std::filesystem::path& path, const PcdEntries& entries) {
  const std::uint64_t width = count_or_fail(path, need(path, entries, "WIDTH")[0], "WIDTH");
  const std::uint64_t height =
      entries.count("HEIGHT") ? count_or_fail(path, need(path, entries, "HEIGHT")[0], "HEIGHT") : 1;
  const auto area = times(width, height);
  if (!area) fail(path, "PCD WIDTH x HEIGHT overflows");
  const std::uint64_t points =
      entries.count("POINTS") ? count_or_fail(path, need(path, entries, "POINTS")[0], "POINTS") : *area;
  if (points != *area)
    fail(path, "PCD header says POINTS " + std::to_string(points) + " but WIDTH x HEIGHT = " + std::to_string(*area));
  return points;
}

// The binary_compressed block header (compressed and uncompressed sizes, little-endian u32) against the body.
// Zero points too: PCL still reads the block header and allocates the size it claims (found by fuzzing).
void check_compressed_block(const std::filesystem::path& path, const HeaderLines& h, std::uint64_t points,
                            std::uint64_t bytes) {
  const std::uint64_t body = h.file_size - h.body_offset;
  if (body < 8) fail(path, "truncated PCD: the compressed block header is missing");
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(h.body_offset));
  unsigned char sizes_raw[8];
  in.read(reinterpret_cast<char*>(sizes_raw), 8);
  const auto u32 = [&](int at) {
    return static_cast<std::uint64_t>(sizes_raw[at]) | static_cast<std::uint64_t>(sizes_raw[at + 1]) << 8 |
           static_cast<std::uint64_t>(sizes_raw[at + 2]) << 16 | static_cast<std::uint64_t>(sizes_raw[at + 3]) << 24;
  };
  const std::uint64_t compressed = u32(0), uncompressed = u32(4);
  if (compressed > body - 8)
    fail(path, "truncated PCD: compressed block of " + std::to_string(compressed) + " bytes, " +
                   std::to_string(body - 8) + " present");
  if (uncompressed != bytes)
    fail(path, "corrupt PCD: compressed block unpacks to " + std::to_string(uncompressed) + " bytes, " +
                   std::to_string(points) + " points need " + std::to_string(bytes));
}

// The body after DATA holds at least what the header promises.
void check_pcd_body(const std::filesystem::path& path, const HeaderLines& h, const std::string& data,
                    std::uint64_t points, const PcdPointLayout& layout) {
  const std::uint64_t body = h.file_size - h.body_offset;
  const auto bytes = times(points, layout.point_step);
  if (!bytes) fail(path, "PCD point count overflows");
  if (data == "binary") {
    if (body < *bytes)
      fail(path, "truncated PCD: " + std::to_string(body) + " data bytes, " + std::to_string(points) + " points of " +
                     std::to_string(layout.point_step) + " bytes need " + std::to_string(*bytes));
  } else if (data == "binary_compressed") {
    check_compressed_block(path, h, points, *bytes);
  } else if (data == "ascii") {
    // Every value takes at least one character and one separator.
    const auto min_text = times(points, layout.values_per_point * 2);
    if (!min_text || *min_text > body + 1)
      fail(path, "truncated PCD: " + std::to_string(body) + " bytes of text cannot hold " + std::to_string(points) +
                     " points");
  } else {
    fail(path, "unsupported PCD DATA '" + data + "' (ascii, binary or binary_compressed)");
  }
}

// Byte sizes of the PLY scalar types.
const std::map<std::string, std::uint64_t>& ply_type_sizes() {
  static const std::map<std::string, std::uint64_t> kTypeSize = {
      {"char", 1},  {"uchar", 1},   {"int8", 1},   {"uint8", 1},  {"short", 2}, {"ushort", 2},
      {"int16", 2}, {"uint16", 2},  {"int", 4},    {"uint", 4},   {"int32", 4}, {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  return kTypeSize;
}

// One pass over the PLY header lines, keeping what the body must hold and what PCL will make of the size.
// PCL's PLYReader sizes its buffer by the cloud's width x height, not by the vertex count, and a mismatch makes it
// write past the buffer (an assert abort in Debian's build). "obj_info num_cols/num_rows" set width/height whenever
// they come; "element vertex N" sets N x 1 only if one of them is still 0. Both found by fuzzing
// (tests/fuzz/regressions/ply/): both obj_info values before the vertex element, and a single num_cols after it.
// PCL splits obj_info lines at spaces and tabs only, so the same split decides what it sees.
class PlyHeaderScan {
 public:
  explicit PlyHeaderScan(const std::filesystem::path& path) : path_(path) {}

  void line(const std::string& text, std::size_t number) {
    // PCL finds keywords after skipping blanks but then splits obj_info lines at every blank and asserts that
    // the first piece is "obj_info": a leading blank aborts the process (found by fuzzing).
    if (!text.empty() && std::isspace(static_cast<unsigned char>(text[0])))
      fail(path_, "PLY header line " + std::to_string(number) + " starts with a blank");
    const auto w = split(text);
    if (!w.empty() && w[0] == "obj_info") return obj_info(text);
    if (w.empty() || w[0] == "comment" || w[0] == "end_header") return;
    if (w[0] == "format") {
      if (w.size() != 3 || (w[1] != "ascii" && w[1] != "binary_little_endian" && w[1] != "binary_big_endian"))
        fail(path_, "bad PLY format line '" + text + "'");
      format_ = w[1];
    } else if (w[0] == "element") {
      element(w, text);
    } else if (w[0] == "property") {
      property(w, text);
    } else {
      fail(path_, "unexpected PLY header line '" + text + "'");
    }
  }

  // After the last line: the format, PCL's width x height against the vertex count, the body size.
  void finish(std::uint64_t body) {
    close_element();
    if (format_.empty()) fail(path_, "PLY header lacks a format line");
    if (vertex_elements_ > 0 && pcl_width_ * pcl_height_ != vertex_count_)
      fail(path_, "PLY obj_info gives " + std::to_string(pcl_width_) + " x " + std::to_string(pcl_height_) +
                      " points (num_cols x num_rows), the vertex element has " + std::to_string(vertex_count_));
    if (format_ == "ascii") {
      const auto min_text = times(min_values_, 2);
      if (!min_text || *min_text > body + 1)
        fail(path_, "truncated PLY: " + std::to_string(body) + " bytes of text cannot hold the declared elements");
    } else if (body < min_binary_) {
      fail(path_, "truncated PLY: " + std::to_string(body) + " data bytes, the declared elements need at least " +
                      std::to_string(min_binary_));
    }
  }

 private:
  void obj_info(const std::string& text) {
    const auto pcl_words = split_at_spaces_and_tabs(text);
    if (pcl_words.size() < 3 || (pcl_words[1] != "num_cols" && pcl_words[1] != "num_rows")) return;
    if (pcl_words.size() != 3) fail(path_, "bad PLY obj_info line '" + text + "'");
    const std::uint64_t v = count_or_fail(path_, pcl_words[2], "PLY obj_info " + pcl_words[1]);
    if (v > 0xFFFFFFFFu) fail(path_, "PLY obj_info " + pcl_words[1] + " " + pcl_words[2] + " is too large");
    (pcl_words[1] == "num_cols" ? pcl_width_ : pcl_height_) = v;
  }

  void element(const std::vector<std::string>& w, const std::string& text) {
    if (w.size() != 3) fail(path_, "bad PLY element line '" + text + "'");
    close_element();
    in_element_ = true;
    element_count_ = count_or_fail(path_, w[2], "PLY element count");
    element_min_size_ = element_values_ = 0;
    if (w[1] != "vertex") return;
    if (++vertex_elements_ > 1) fail(path_, "PLY header declares more than one vertex element");
    vertex_count_ = element_count_;
    if (pcl_width_ == 0 || pcl_height_ == 0) {
      pcl_width_ = element_count_;
      pcl_height_ = 1;
    }
  }

  void property(const std::vector<std::string>& w, const std::string& text) {
    if (!in_element_) fail(path_, "PLY property before any element: '" + text + "'");
    const bool list = w.size() == 5 && w[1] == "list";
    if (!(list || w.size() == 3)) fail(path_, "bad PLY property line '" + text + "'");
    const auto& sizes = ply_type_sizes();
    const auto type = sizes.find(w[1 + (list ? 1 : 0)]);
    if (type == sizes.end() || (list && !sizes.count(w[3])))
      fail(path_, "unknown PLY property type in '" + text + "'");
    element_min_size_ += type->second;  // a list costs at least its count
    element_values_ += 1;
  }

  void close_element() {
    if (!in_element_) return;
    const auto b = times(element_count_, element_min_size_), v = times(element_count_, element_values_);
    if (!b || !v) fail(path_, "PLY element count overflows");
    min_binary_ += *b;
    min_values_ += *v;
  }

  const std::filesystem::path& path_;
  std::string format_;
  std::uint64_t min_binary_ = 0, min_values_ = 0;  // least body bytes (binary) and values (ascii) of all elements
  std::uint64_t element_count_ = 0, element_min_size_ = 0, element_values_ = 0;  // the element being declared
  bool in_element_ = false;
  std::uint64_t pcl_width_ = 0, pcl_height_ = 0, vertex_count_ = 0;
  int vertex_elements_ = 0;
};

}  // namespace

void check_pcd_header(const std::filesystem::path& path) {
  const HeaderLines h = read_header(path, "DATA", "PCD");
  const PcdEntries entries = pcd_entries(path, h);
  const PcdPointLayout layout = pcd_point_layout(path, entries);
  const std::uint64_t points = pcd_point_count(path, entries);
  check_nothing_after_data_reads_as_header(path, h.body_offset);
  check_pcd_body(path, h, need(path, entries, "DATA")[0], points, layout);
}

void check_ply_header(const std::filesystem::path& path) {
  const HeaderLines h = read_header(path, "end_header", "PLY");
  if (h.lines.empty() || h.lines[0] != "ply") fail(path, "not a PLY file: it does not start with 'ply'");
  PlyHeaderScan scan(path);
  for (std::size_t i = 1; i < h.lines.size(); ++i) scan.line(h.lines[i], i + 1);
  scan.finish(h.file_size - h.body_offset);
}

}  // namespace psa::data::detail
