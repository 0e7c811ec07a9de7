#pragma once
// Atomic file output: data goes to a temporary file beside the target, which is fsync'ed and renamed
// over the target only on commit(). A crash or exception leaves either the old file or the new one,
// never a half-written one; the temporary is removed if commit() is never reached.
#include <cstddef>
#include <filesystem>
#include <string_view>

namespace psa {

class AtomicFile {
 public:
  // Creates the parent directory if needed. Throws psa::Error naming the path on failure.
  explicit AtomicFile(std::filesystem::path target);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  void write(const void* data, std::size_t size);
  void write(std::string_view s) { write(s.data(), s.size()); }
  // Flushes, fsyncs and renames onto the target. Throws on any failure (e.g. disk full), leaving no temp file.
  void commit();

  const std::filesystem::path& target() const { return target_; }
  const std::filesystem::path& temp_path() const { return temp_; }

 private:
  void discard() noexcept;
  std::filesystem::path target_, temp_;
  int fd_ = -1;
  bool committed_ = false;
};

// Convenience: atomically replaces `target` with `size` bytes.
void write_file_atomic(const std::filesystem::path& target, const void* data, std::size_t size);
inline void write_file_atomic(const std::filesystem::path& target, std::string_view s) {
  write_file_atomic(target, s.data(), s.size());
}

// Reads a whole file; throws psa::Error naming the file on failure.
std::string read_file(const std::filesystem::path& path);

// True for names our atomic writer uses for its temporaries, so batch tools can clean leftovers of a kill.
bool is_atomic_temp_name(const std::filesystem::path& p);

}  // namespace psa
