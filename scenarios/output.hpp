// Output writers of the `triax run` pipeline (issue 5): VTK PolyData snapshots (.vtp) and their
// ParaView collection (.pvd), a small ordered JSON object writer for summary.json, atomic text
// writes, and the launcher of scenarios/plot_history.py.
#pragma once
#include <concepts>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>
#include "dem/core/bond_store.hpp"
#include "dem/core/particle_store.hpp"

namespace dem::scenarios {

/// A failed write, naming the path and the OS error (exit 2 in the CLI).
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Writes `text` to `path` atomically: a temporary file in the same directory, then rename().
/// Throws IoError (a std::runtime_error) naming the path (and the OS error) on failure; the temp file
/// is removed.
void write_text_atomic(const std::string& path, const std::string& text);

// ---------------------------------------------------------------------------------------------
// VTK snapshots
// ---------------------------------------------------------------------------------------------

/// Optional per-particle data of a snapshot, by store index (0 .. ps.size()-1).
struct SnapshotFields {
  /// Intact bonds per particle (see bonds_per_particle); empty = all zeros. Else size == ps.size().
  std::vector<std::int32_t> bonds_intact;
  /// Rotation accumulated since the start of shear [rad] (store order), written as
  /// rotation_shear when not empty (Fig. 10: the rotation of the shear itself). Else size == ps.size().
  std::vector<double> rotation_shear;
};

/// Writes all particles of `ps` (store order, ps.size() of them) as a VTK XML PolyData file
/// (ASCII, VTKFile version 1.0): Points = centres, one vertex cell per particle, and PointData
///   radius (Float64), velocity (Float64 x3), rotation (Float64 x3: rot_x, rot_y, rot_z),
///   rotation_magnitude (Float64, |rot|), id (Int64, stable id), kind (Int32, the particle's group:
///   0 sample, 1 membrane), bonds_intact (Int32), and rotation_shear (Float64) if given.
/// Doubles are printed in shortest round-trip form. Atomic (write_text_atomic). Throws
/// std::invalid_argument if f.bonds_intact is neither empty nor of size ps.size().
void write_vtp(const std::string& path, const core::ParticleStore& ps, const SnapshotFields& f = {});

/// The text write_vtp writes (for tests and in-memory use).
std::string vtp_text(const core::ParticleStore& ps, const SnapshotFields& f = {});

/// Intact bonds per particle, by store index (size ps.size()); each intact bond counts once for
/// each of its two particles.
std::vector<std::int32_t> bonds_per_particle(const core::ParticleStore& ps, const core::BondStore& bonds);

/// A ParaView .pvd collection: a list of (time, file) entries, file paths relative to the .pvd's
/// directory. The whole file is rewritten atomically on every add().
class PvdIndex {
 public:
  struct Entry {
    double time = 0;   ///< time value shown by ParaView (axial strain, or step)
    std::string file;  ///< path relative to the .pvd's directory
  };

  explicit PvdIndex(std::string path);

  /// Appends (time, relative_file) and rewrites the .pvd. An existing entry with the same file is
  /// replaced in place instead (a resumed run rewriting a snapshot does not duplicate it).
  void add(double time, const std::string& relative_file);
  /// Replaces the entries by those of the existing .pvd at path() (format written by this class),
  /// so that a resumed run appends. No file: no entries. Throws std::runtime_error naming the path
  /// if the file exists but cannot be read or parsed.
  void load_existing();

  const std::string& path() const noexcept { return path_; }
  const std::vector<Entry>& entries() const noexcept { return entries_; }
  /// The .pvd text for the current entries.
  std::string text() const;

 private:
  std::string path_;
  std::vector<Entry> entries_;
};

// ---------------------------------------------------------------------------------------------
// JSON
// ---------------------------------------------------------------------------------------------

/// A flat JSON object with keys in insertion order (adding an existing key replaces its value in
/// place). Doubles are printed with %.17g (round trip); NaN/inf become null. Strings are escaped
/// (", \, control characters); UTF-8 passes through. Nested objects via add(key, JsonObject).
class JsonObject {
 public:
  void add(std::string_view key, double v);
  void add(std::string_view key, std::int64_t v);
  void add(std::string_view key, std::uint64_t v);
  void add(std::string_view key, bool v);
  void add(std::string_view key, std::string_view v);
  void add(std::string_view key, const char* v) { add(key, std::string_view(v)); }
  void add(std::string_view key, const std::string& v) { add(key, std::string_view(v)); }
  void add(std::string_view key, const JsonObject& v);
  /// Any other integer type (int, unsigned, long, std::size_t, ...).
  template <std::integral T>
  requires(!std::same_as<T, bool> && !std::same_as<T, std::int64_t> &&
           !std::same_as<T, std::uint64_t>) void add(std::string_view key, T v) {
    if constexpr (std::is_signed_v<T>) add(key, static_cast<std::int64_t>(v));
    else add(key, static_cast<std::uint64_t>(v));
  }
  void add_null(std::string_view key);

  bool empty() const noexcept { return members_.empty(); }
  std::size_t size() const noexcept { return members_.size(); }
  /// Pretty-printed (two-space indent, one member per line), ending with a newline.
  std::string str() const;

  /// JSON string literal of s (with quotes).
  static std::string quote(std::string_view s);
  /// JSON number for v (%.17g), or null if not finite.
  static std::string number(double v);

 private:
  struct Member {
    std::string key;
    std::string value;               // JSON text of a scalar value
    std::vector<JsonObject> object;  // one element if the value is a nested object
  };
  Member& slot(std::string_view key);
  void str_indented(std::string& out, int indent) const;
  std::vector<Member> members_;
};

// ---------------------------------------------------------------------------------------------
// Plots
// ---------------------------------------------------------------------------------------------

/// Runs scenarios/plot_history.py on `outdir` (reads outdir/history.csv, writes outdir/plots/*.png).
/// Interpreter: /usr/bin/python3, then python3 on PATH, the first that imports matplotlib. Script:
/// TRIAX_SCRIPTS_DIR (the source tree's scenarios/, set at build time), then
/// <executable dir>/../../scenarios. The script's output goes to outdir/plots/plot_history.log.
/// Returns true on success; false (never throws) with `message` saying why otherwise, e.g.
/// "plots skipped: matplotlib not found". On success `message` names the plots directory.
bool run_plots(const std::string& outdir, std::string& message);

/// Shell single-quoting of s (for std::system command lines).
std::string shell_quote(std::string_view s);

}  // namespace dem::scenarios
