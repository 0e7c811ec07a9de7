#include "psa/common/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <algorithm>
#include <string>

#include "psa/common/error.hpp"

namespace psa {
namespace {
constexpr std::string_view kTempMarker = ".psa-tmp.";
std::atomic<unsigned> g_counter{0};

std::string errno_text() { return std::strerror(errno); }
}  // namespace

AtomicFile::AtomicFile(std::filesystem::path target) : target_(std::move(target)) {
  const auto parent = target_.parent_path();
  if (!parent.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(parent, ec);
    if (ec) throw Error("cannot create directory " + parent.string() + ": " + ec.message(), {target_.string(), ""});
  }
  // pid + counter keeps concurrent writers (several jobs, several processes) from sharing a temp file.
  temp_ = target_;
  temp_ += std::string(kTempMarker) + std::to_string(::getpid()) + "." + std::to_string(g_counter++);
  fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error("cannot create temporary file " + temp_.string() + ": " + errno_text(), {target_.string(), ""});
}

AtomicFile::~AtomicFile() {
  if (!committed_) discard();
}

void AtomicFile::discard() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!temp_.empty()) ::unlink(temp_.c_str());
}

void AtomicFile::write(const void* data, std::size_t size) {
  if (fd_ < 0) throw Error("write after commit or failure", {target_.string(), ""});
  const char* p = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t n = ::write(fd_, p, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = errno_text();
      discard();
      throw Error("write failed: " + why, {target_.string(), ""});
    }
    p += n;
    size -= static_cast<std::size_t>(n);
  }
}

void AtomicFile::commit() {
  if (fd_ < 0) throw Error("commit after failure", {target_.string(), ""});
  if (::fsync(fd_) != 0 || ::close(fd_) != 0) {
    const std::string why = errno_text();
    fd_ = -1;
    discard();
    throw Error("cannot flush to disk: " + why, {target_.string(), ""});
  }
  fd_ = -1;
  if (std::rename(temp_.c_str(), target_.c_str()) != 0) {
    const std::string why = errno_text();
    discard();
    throw Error("cannot rename temporary file into place: " + why, {target_.string(), ""});
  }
  committed_ = true;
}

void write_file_atomic(const std::filesystem::path& target, const void* data, std::size_t size) {
  AtomicFile f(target);
  f.write(data, size);
  f.commit();
}

std::string read_file(const std::filesystem::path& path) {
  // One read of the exact size: a stringstream copy doubles the cost for large frames, and ifstream happily
  // "opens" a directory and reads nothing from it.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(std::string("cannot open for reading: ") + errno_text(), {path.string(), ""});
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw Error(std::string("cannot stat: ") + errno_text(), {path.string(), ""});
  if (S_ISDIR(st.st_mode)) throw Error("is a directory, not a file", {path.string(), ""});
  std::string out;
  if (S_ISREG(st.st_mode)) out.resize(static_cast<std::size_t>(st.st_size));
  std::size_t got = 0;
  for (;;) {
    if (got == out.size()) out.resize(std::max<std::size_t>(4096, out.size() * 2));  // pipes, growing files
    const ssize_t n = ::read(fd, out.data() + got, out.size() - got);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw Error(std::string("read error: ") + errno_text(), {path.string(), ""});
    }
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  out.resize(got);
  return out;
}

bool is_atomic_temp_name(const std::filesystem::path& p) {
  return p.filename().string().find(kTempMarker) != std::string::npos;
}

}  // namespace psa
