// The output directory of `triax run` as a unit (issue 16): a new run never mixes into an old one, a
// lock keeps a second process off a directory in use, and --overwrite moves the previous run aside
// until the new one has written its first checkpoint (then deletes it; on failure before that, puts
// it back). README "The CLI" documents the rules.
#pragma once
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace dem::scenarios {

/// An entry a run writes in its directory: together they make "a previous run".
struct RunEntry {
  const char* name;
  bool directory;
};
/// config.toml, history.csv, history.json, summary.json, sample.bin, profile_start_of_shear.csv (files),
/// checkpoint/, snapshots/, plots/.
const std::vector<RunEntry>& run_entries();
inline constexpr const char* kLockFile = ".triax.lock";   ///< holds the PID of the process using the run
inline constexpr const char* kPreviousDir = ".previous";  ///< the run moved aside by --overwrite

/// The run entries present in `dir` ("checkpoint/" with a slash for directories), except `keep` (a
/// saved sample inside the directory that the new run reads). Throws ConfigError (key "--out") when
/// one has the wrong type (a file named checkpoint, a directory named config.toml).
std::vector<std::string> previous_run(const std::filesystem::path& dir, const std::filesystem::path& keep = {});

/// Free bytes (for an unprivileged writer) on the file system of `p`, or of its nearest existing
/// ancestor; -1 if unknown.
double free_bytes(const std::filesystem::path& p);

/// Checks, without creating or writing anything, that `dir` can take a run: not an existing
/// non-directory, its nearest existing ancestor a directory, at least `need_bytes` free there.
/// Throws ConfigError naming `option` ("--out" or "--resume") and the path.
void check_out_path(const std::filesystem::path& dir, double need_bytes, const std::string& option);

/// A run directory held by this process (the lock is released by the destructor).
class RunDir {
 public:
  /// For a new run: creates `dir` if missing, takes its lock (exit 2 if a live process holds it),
  /// refuses a directory with a previous run (or with a leftover DIR/.previous) unless `overwrite`,
  /// which moves the previous run's entries (all but `keep`) into DIR/.previous. Throws ConfigError;
  /// `notes` gets one line per thing done (a stale lock replaced, a run moved aside).
  static std::unique_ptr<RunDir> for_new_run(const std::filesystem::path& dir, bool overwrite,
                                             const std::filesystem::path& keep, std::string& notes);
  /// For --resume: takes the lock of the existing run directory `dir`.
  static std::unique_ptr<RunDir> for_resume(const std::filesystem::path& dir, std::string& notes);
  RunDir(const RunDir&) = delete;
  RunDir& operator=(const RunDir&) = delete;
  ~RunDir();

  /// The run has a checkpoint: the previous run moved aside (also one left by an interrupted
  /// --overwrite) is deleted. Never throws; a failure to delete is reported in `notes`.
  void commit(std::string& notes) noexcept;
  /// The new run failed before its first checkpoint: the entries it wrote are removed, the previous
  /// run is moved back, a directory created for it is removed, the lock released. Never throws.
  void rollback() noexcept;
  const std::filesystem::path& path() const noexcept { return dir_; }

 private:
  RunDir(std::filesystem::path dir, int fd) : dir_(std::move(dir)), lock_fd_(fd) {}
  void release() noexcept;
  void undo_move() noexcept;
  std::filesystem::path dir_;
  int lock_fd_ = -1;
  bool created_ = false;            // this process created dir_
  bool owns_entries_ = false;       // the run entries in dir_ are this run's (rollback removes them)
  std::vector<std::string> moved_;  // entries moved into .previous
  std::filesystem::path keep_;
};

}  // namespace dem::scenarios
