// The output directory of a run as a unit: see run_dir.hpp.
#include "run_dir.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <system_error>

#include "config.hpp"

namespace dem::scenarios {

namespace fs = std::filesystem;

namespace {

std::string mb(double bytes) {
  char b[48];
  std::snprintf(b, sizeof b, "%.1f MB", bytes * 1e-6);
  return b;
}

/// The PID written in a lock file (0 if none can be read).
long read_pid(int fd) {
  char buf[32] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  if (n <= 0) return 0;
  long pid = 0;
  const char* end = buf + n;
  const auto r = std::from_chars(buf, end, pid);
  return r.ec == std::errc() && pid > 0 ? pid : 0;
}

bool alive(long pid) { return pid > 0 && (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM); }

/// Takes DIR/.triax.lock: an flock(2) lock (released by the kernel when the process ends, however it
/// ends) on a file holding the PID. A lock file left by a killed process is stale: no process holds
/// its lock, and its PID is reported as no longer running. Returns the file descriptor.
int take_lock(const fs::path& dir, const std::string& option, std::string& notes) {
  const fs::path lp = dir / kLockFile;
  for (int attempt = 0; attempt < 8; ++attempt) {
    const int fd = ::open(lp.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0)
      throw ConfigError(
          option + " " + dir.string() + ": cannot create the lock file " + lp.string() + ": " + std::strerror(errno),
          option);
    bool locked = ::flock(fd, LOCK_EX | LOCK_NB) == 0;
    const int err = errno;
    const long holder = read_pid(fd);
    if (!locked && (err == ENOLCK || err == EINVAL || err == EOPNOTSUPP))
      locked = !alive(holder) || holder == ::getpid();
    else if (!locked && err != EWOULDBLOCK) {
      ::close(fd);
      throw ConfigError(option + " " + dir.string() + ": cannot lock " + lp.string() + ": " + std::strerror(err),
                        option);
    }
    if (!locked) {
      ::close(fd);
      throw ConfigError(option + " " + dir.string() + ": in use by triax process " +
                            (holder > 0 ? std::to_string(holder) : std::string("(unknown PID)")) + " (lock file " +
                            lp.string() + "); wait for it to end or stop it, then try again",
                        option);
    }
    // The path must still name the file we locked: a process ending in between removes it.
    struct stat a {
    }, b{};
    if (::fstat(fd, &a) != 0 || ::stat(lp.c_str(), &b) != 0 || a.st_ino != b.st_ino || a.st_dev != b.st_dev) {
      ::close(fd);
      continue;
    }
    if (holder > 0 && holder != ::getpid())
      notes += "replaced the stale lock of process " + std::to_string(holder) +
               (alive(holder) ? " (it does not hold the lock)" : " (no longer running)") + " in " + lp.string() + "\n";
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
      const int e = errno;
      ::unlink(lp.c_str());
      ::close(fd);
      throw ConfigError(
          option + " " + dir.string() + ": cannot write the lock file " + lp.string() + ": " + std::strerror(e),
          option);
    }
    return fd;
  }
  throw ConfigError(option + " " + dir.string() + ": cannot take the lock " + lp.string() + " (contended)", option);
}

fs::path nearest_existing(fs::path p) {
  std::error_code ec;
  p = fs::absolute(p, ec);
  while (!p.empty() && !fs::exists(p, ec) && p != p.parent_path()) p = p.parent_path();
  return p;
}

bool same_file(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  return !a.empty() && fs::equivalent(a, b, ec);
}

}  // namespace

const std::vector<RunEntry>& run_entries() {
  static const std::vector<RunEntry> e = {
      {"config.toml", false},  {"history.csv", false}, {"history.json", false},
      {"summary.json", false}, {"sample.bin", false},  {"profile_start_of_shear.csv", false},
      {"checkpoint", true},    {"snapshots", true},    {"plots", true}};
  return e;
}

std::vector<std::string> previous_run(const fs::path& dir, const fs::path& keep) {
  std::vector<std::string> out;
  for (const RunEntry& e : run_entries()) {
    const fs::path p = dir / e.name;
    std::error_code ec;
    const fs::file_status ls = fs::symlink_status(p, ec);
    if (!fs::exists(ls)) continue;
    if (same_file(keep, p)) continue;
    const bool is_dir = fs::is_directory(p, ec);
    if (is_dir != e.directory)
      throw ConfigError("--out " + dir.string() + ": " + p.string() +
                            " is in the way: " + (e.directory ? "it is not a directory" : "it is a directory") +
                            ", where a run writes its " + e.name + (e.directory ? "/ folder" : " file") +
                            "; move it away or choose another --out",
                        "--out");
    out.push_back(std::string(e.name) + (e.directory ? "/" : ""));
  }
  return out;
}

double free_bytes(const fs::path& p) {
  struct statvfs v {};
  const fs::path q = nearest_existing(p);
  if (q.empty() || ::statvfs(q.c_str(), &v) != 0 || v.f_blocks == 0) return -1;  // f_blocks 0: /proc and the like
  return static_cast<double>(v.f_bavail) * static_cast<double>(v.f_frsize);
}

void check_out_path(const fs::path& dir, double need_bytes, const std::string& option) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw ConfigError(option + " " + dir.string() + ": exists and is not a directory", option);
  const fs::path base = nearest_existing(dir);
  if (base.empty() || !fs::is_directory(base, ec))
    throw ConfigError(
        option + " " + dir.string() + ": cannot create the output directory: " + base.string() + " is not a directory",
        option);
  const double free = free_bytes(dir);
  if (free >= 0 && free < need_bytes)
    throw ConfigError(option + " " + dir.string() + ": " + mb(free) + " free on its file system (" + base.string() +
                          "), the run's checkpoint needs about " + mb(need_bytes) +
                          "; free some space or choose another " + option,
                      option);
}

std::unique_ptr<RunDir> RunDir::for_new_run(const fs::path& dir, bool overwrite, const fs::path& keep,
                                            std::string& notes) {
  std::error_code ec;
  bool created = false;
  if (!fs::exists(dir, ec)) {
    created = fs::create_directories(dir, ec);
    if (ec)
      throw ConfigError("--out " + dir.string() + ": cannot create the output directory: " + ec.message(), "--out");
  }
  auto remove_created = [&] {
    if (created) fs::remove(dir, ec);
  };
  int fd = -1;
  try {
    fd = take_lock(dir, "--out", notes);
  } catch (...) {
    remove_created();
    throw;
  }
  std::unique_ptr<RunDir> d(new RunDir(dir, fd));
  d->created_ = created;
  d->keep_ = keep;
  try {
    const fs::path prev = dir / kPreviousDir;
    if (fs::exists(fs::symlink_status(prev, ec)))
      throw ConfigError("--out " + dir.string() + ": " + prev.string() +
                            " holds a run that an interrupted --overwrite "
                            "moved aside: move it back (or delete it) first",
                        "--out");
    const std::vector<std::string> old = previous_run(dir, keep);
    if (!old.empty() && !overwrite) {
      std::string list;
      for (const auto& e : old) list += (list.empty() ? "" : ", ") + e;
      throw ConfigError("--out " + dir.string() + " holds a previous run (" + list +
                            "); nothing was changed. Use "
                            "triax run --resume " +
                            dir.string() +
                            " to continue it, --overwrite to replace it, or "
                            "another --out",
                        "--out");
    }
    if (!old.empty()) {
      fs::create_directory(prev, ec);
      if (ec) throw ConfigError("--overwrite: cannot create " + prev.string() + ": " + ec.message(), "--overwrite");
      for (const RunEntry& e : run_entries()) {
        const fs::path p = dir / e.name;
        if (!fs::exists(fs::symlink_status(p, ec)) || same_file(keep, p)) continue;
        fs::rename(p, prev / e.name, ec);
        if (ec) {
          const std::string why = ec.message();
          d->undo_move();
          throw ConfigError("--overwrite: cannot move " + p.string() + " aside into " + prev.string() + ": " + why +
                                "; nothing was changed",
                            "--overwrite");
        }
        d->moved_.push_back(e.name);
      }
      notes += "the previous run in " + dir.string() + " was moved aside into " + prev.string() +
               " (deleted once this run has written its first checkpoint)\n";
    }
  } catch (...) {  // refused: nothing of the directory was changed (but the lock, released now)
    d->release();
    if (created) fs::remove(dir, ec);
    throw;
  }
  d->owns_entries_ = true;
  return d;
}

std::unique_ptr<RunDir> RunDir::for_resume(const fs::path& dir, std::string& notes) {
  const int fd = take_lock(dir, "--resume", notes);
  return std::unique_ptr<RunDir>(new RunDir(dir, fd));
}

void RunDir::commit(std::string& notes) noexcept {
  std::error_code ec;
  const fs::path prev = dir_ / kPreviousDir;
  if (!fs::exists(fs::symlink_status(prev, ec))) return;
  fs::remove_all(prev, ec);
  if (ec) notes += "could not delete " + prev.string() + " (the replaced run): " + ec.message() + "\n";
  else notes += "deleted the replaced run (" + prev.string() + ")\n";
  moved_.clear();
}

void RunDir::undo_move() noexcept {
  std::error_code ec;
  const fs::path prev = dir_ / kPreviousDir;
  for (const std::string& e : moved_) fs::rename(prev / e, dir_ / e, ec);
  fs::remove(prev, ec);  // only if empty
  moved_.clear();
}

void RunDir::rollback() noexcept {
  std::error_code ec;
  if (owns_entries_)
    for (const RunEntry& e : run_entries()) {  // what this run wrote (the previous run's are in .previous)
      const fs::path p = dir_ / e.name;
      if (same_file(keep_, p)) continue;
      fs::remove_all(p, ec);
    }
  owns_entries_ = false;
  undo_move();
  release();
  if (created_) fs::remove(dir_, ec);  // only if empty
}

void RunDir::release() noexcept {
  if (lock_fd_ < 0) return;
  ::unlink((dir_ / kLockFile).c_str());  // while still holding the lock
  ::close(lock_fd_);
  lock_fd_ = -1;
}

RunDir::~RunDir() { release(); }

}  // namespace dem::scenarios
