#include "reliability_env.hpp"

#include "test_support.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <chrono>
#include <random>
#include <thread>

#include "psa/common/atomic_file.hpp"
#include "psa/data/kitti.hpp"

namespace fs = std::filesystem;

namespace psa::reliability {

PointCloud small_scene(unsigned seed, int objects) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  PointCloud c;
  for (float r = 3.f; r < 20.f; r *= 1.12f)
    for (int a = 0; a < 360; a += 4) {
      const float t = static_cast<float>(a) * 3.14159265f / 180.f;
      c.push_back(r * std::cos(t), r * std::sin(t), -1.73f + 0.01f * u(rng), 0.3f);
    }
  for (int k = 0; k < objects; ++k) {
    const float cx = 5.f + 3.f * static_cast<float>(k), cy = (k % 2 ? 4.f : -4.f) + u(rng);
    const float length = 1.2f + 0.3f * u(rng), width = 0.6f + 0.1f * u(rng);
    for (int i = 0; i < 120; ++i)
      c.push_back(cx + length * u(rng), cy + width * u(rng), -1.0f + 0.5f * u(rng), 0.5f);
  }
  return c;
}

void make_dataset(const fs::path& root, int sequences, int frames) {
  for (int s = 0; s < sequences; ++s)
    for (int f = 0; f < frames; ++f) {
      char rel[64];
      std::snprintf(rel, sizeof rel, "sequences/%02d/velodyne/%06d.bin", s, f);
      data::write_kitti_bin(root / rel, small_scene(static_cast<unsigned>(1000 * s + f)));
    }
}

std::vector<std::string> temp_files(const fs::path& dir) {
  std::vector<std::string> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (is_atomic_temp_name(e.path())) out.push_back(fs::relative(e.path(), dir).string());
  return out;
}

std::map<std::string, std::string> complete_files(const fs::path& dir) {
  auto all = psa::test::read_tree(dir);
  for (auto it = all.begin(); it != all.end();) it = is_atomic_temp_name(it->first) ? all.erase(it) : std::next(it);
  return all;
}

std::size_t count_complete(const fs::path& dir) {
  std::size_t n = 0;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_regular_file(ec) && !is_atomic_temp_name(it->path())) ++n;
  return n;
}

bool wait_for_outputs(pid_t pid, const fs::path& dir, std::size_t count, int max_ms) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(max_ms);
  while (std::chrono::steady_clock::now() < deadline) {
    siginfo_t info{};
    // WNOWAIT leaves an exited child waitable, so kill_and_reap still sees how it ended.
    if (waitid(P_PID, static_cast<id_t>(pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == pid)
      return false;
    if (count_complete(dir) >= count) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

pid_t spawn(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    const int null_fd = open("/dev/null", O_RDWR);
    if (null_fd >= 0) {
      dup2(null_fd, 0);
      dup2(null_fd, 1);
      dup2(null_fd, 2);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

bool kill_and_reap(pid_t pid) {
  kill(pid, SIGKILL);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
}

TmpfsMount::TmpfsMount(const fs::path& dir, const std::string& options) : dir_(dir) {
  if (geteuid() != 0) {
    why_not_ = "not root";
    return;
  }
  fs::create_directories(dir);
  if (mount("tmpfs", dir.c_str(), "tmpfs", 0, options.c_str()) != 0) {
    why_not_ = std::string("mount -t tmpfs failed: ") + std::strerror(errno);
    return;
  }
  mounted_ = true;
}

TmpfsMount::~TmpfsMount() {
  if (mounted_ && umount2(dir_.c_str(), MNT_DETACH) != 0)
    std::fprintf(stderr, "warning: could not unmount test tmpfs %s: %s\n", dir_.c_str(), std::strerror(errno));
}

}  // namespace psa::reliability
