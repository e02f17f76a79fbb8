// Scenario parsing, overrides, validation and TOML output (see config.hpp for the rules).
#include "config.hpp"
#include "dem/kernels/detmath.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <span>
#include <sstream>
#include <string_view>
#include <type_traits>
#include <toml++/toml.h>
#include <unistd.h>

namespace dem::scenarios {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::int64_t kIntMax = std::numeric_limits<std::int64_t>::max();

/// choice: an enumeration with std::uint8_t values 0, 1, ..., written as the strings Field::names.
enum class Kind : std::uint8_t { real, count, integer, boolean, text, choice, path };

/// One key of the scenario: where it lives in the struct, its type and its own range.
struct Field {
  const char* section;  ///< "" for the top level
  const char* key;
  Kind kind;
  void* (*ptr)(Scenario&);
  double lo = -kInf, hi = kInf;  ///< real range
  bool lo_incl = true, hi_incl = true;
  /// Real keys: limits against absurd magnitudes beyond the physical range [lo, hi] (inclusive),
  /// e.g. a 1e308 m sample or a 1e12 Pa pressure that would hang or crash the run.
  double sane_lo = -kInf, sane_hi = kInf;
  std::int64_t ilo = 0, ihi = kIntMax;      ///< integer range (inclusive)
  std::span<const char* const> names = {};  ///< choice: the spelling of each value, in value order

  std::string path() const { return *section ? std::string(section) + "." + key : std::string(key); }
  Field sane(double l, double h) const {
    Field f = *this;
    f.sane_lo = l, f.sane_hi = h;
    return f;
  }
};

#define DEM_PTR(member) [](Scenario& s) -> void* { return &s.member; }

Field real(const char* sec, const char* key, void* (*p)(Scenario&), double lo, bool lo_incl, double hi = kInf,
           bool hi_incl = true) {
  Field f{sec, key, Kind::real, p};
  f.lo = lo, f.lo_incl = lo_incl, f.hi = hi, f.hi_incl = hi_incl;
  return f;
}
Field integer(const char* sec, const char* key, Kind kind, void* (*p)(Scenario&), std::int64_t lo,
              std::int64_t hi = kIntMax) {
  Field f{sec, key, kind, p};
  f.ilo = lo, f.ihi = hi;
  return f;
}
Field other(const char* sec, const char* key, Kind kind, void* (*p)(Scenario&)) { return Field{sec, key, kind, p}; }
Field choice(const char* sec, const char* key, void* (*p)(Scenario&), std::span<const char* const> names) {
  Field f{sec, key, Kind::choice, p};
  f.names = names;
  return f;
}

// The enumerations' spellings, in value order (choice keys store the value as its std::uint8_t).
constexpr const char* kAreaNames[] = {"centre", "inner"};
static_assert(std::is_same_v<std::underlying_type_t<AreaConvention>, std::uint8_t> &&
              static_cast<int>(AreaConvention::centre) == 0 && static_cast<int>(AreaConvention::inner) == 1);
constexpr const char* kShearRotationNames[] = {"first_order", "exact"};
static_assert(std::is_same_v<std::underlying_type_t<ShearRotation>, std::uint8_t> &&
              static_cast<int>(ShearRotation::first_order) == 0 && static_cast<int>(ShearRotation::exact) == 1);
constexpr const char* kContactLawNames[] = {"linear", "hertz_mindlin"};
static_assert(std::is_same_v<std::underlying_type_t<ContactLawChoice>, std::uint8_t> &&
              static_cast<int>(ContactLawChoice::linear) == 0 &&
              static_cast<int>(ContactLawChoice::hertz_mindlin) == 1);

constexpr const char* kReliefModeNames[] = {"rest_length", "radius"};
static_assert(static_cast<int>(ReliefMode::rest_length) == 0 && static_cast<int>(ReliefMode::radius) == 1);
constexpr const char* kHoopTriggerNames[] = {"force", "gap"};
static_assert(static_cast<int>(HoopTrigger::force) == 0 && static_cast<int>(HoopTrigger::gap) == 1);
constexpr const char* kInterrowNames[] = {"latex", "linear"};
static_assert(static_cast<int>(InterrowBonds::latex) == 0 && static_cast<int>(InterrowBonds::linear) == 1);
constexpr const char* kDampingFrameNames[] = {"affine", "absolute"};
static_assert(static_cast<int>(DampingFrame::affine) == 0 && static_cast<int>(DampingFrame::absolute) == 1);
constexpr const char* kServoPlatensNames[] = {"both", "top"};
static_assert(static_cast<int>(ServoPlatens::both) == 0 && static_cast<int>(ServoPlatens::top) == 1);
constexpr const char* kSampleLayersNames[] = {"complete", "bottom_up"};
static_assert(static_cast<int>(SampleLayers::complete) == 0 && static_cast<int>(SampleLayers::bottom_up) == 1);

const std::vector<Field>& fields() {
  static const std::vector<Field> f = {
      other("", "name", Kind::text, DEM_PTR(name)),
      integer("", "seed", Kind::count, DEM_PTR(seed), 0),
      real("sample", "diameter", DEM_PTR(sample.diameter), 0, false).sane(-kInf, 10),
      real("sample", "height", DEM_PTR(sample.height), 0, false).sane(-kInf, 10),
      integer("sample", "n_particles", Kind::count, DEM_PTR(sample.n_particles), 0, 100000000),
      real("sample", "porosity", DEM_PTR(sample.porosity), 0, false, 1, false),
      real("sample", "d_min", DEM_PTR(sample.d_min), 1e-6, true).sane(-kInf, 1),
      real("sample", "d_max", DEM_PTR(sample.d_max), 1e-6, true).sane(-kInf, 1),
      real("sample", "density", DEM_PTR(sample.density), 1, true).sane(-kInf, 1e5),
      real("sample", "kn", DEM_PTR(sample.kn), 0, false).sane(-kInf, 1e12),
      real("sample", "ks", DEM_PTR(sample.ks), 0, true).sane(-kInf, 1e12),
      real("sample", "friction", DEM_PTR(sample.friction), 0, true).sane(-kInf, 100),
      real("sample", "damping", DEM_PTR(sample.damping), 0, true, 1, false),
      real("sample", "consolidation_stress", DEM_PTR(sample.consolidation_stress), 0, false).sane(-kInf, 1e9),
      integer("sample", "max_consolidation_steps", Kind::count, DEM_PTR(sample.max_consolidation_steps), 0),
      other("sample", "file", Kind::path, DEM_PTR(sample.file)),
      choice("sample", "contact_law", DEM_PTR(sample.contact_law), kContactLawNames),
      real("sample", "youngs_modulus", DEM_PTR(sample.youngs_modulus), 0, false).sane(1e3, 1e13),
      real("sample", "poisson_ratio", DEM_PTR(sample.poisson_ratio), 0, true, 0.5, false),
      real("sample", "restitution", DEM_PTR(sample.restitution), 0, false, 1, true).sane(1e-3, kInf),
      real("sample", "rolling_friction", DEM_PTR(sample.rolling_friction), 0, true).sane(-kInf, 10),
      real("sample", "rolling_damping", DEM_PTR(sample.rolling_damping), 0, true, 1, true),
      choice("sample", "layers", DEM_PTR(sample.layers), kSampleLayersNames),
      other("bonds", "enabled", Kind::boolean, DEM_PTR(bonds.enabled)),
      real("bonds", "radius", DEM_PTR(bonds.radius), 1e-7, true).sane(-kInf, 1),
      real("bonds", "kn", DEM_PTR(bonds.kn), 0, false).sane(-kInf, 1e18),
      real("bonds", "ks", DEM_PTR(bonds.ks), 0, true).sane(-kInf, 1e18),
      real("bonds", "normal_strength", DEM_PTR(bonds.normal_strength), 0, false).sane(-kInf, 1e12),
      real("bonds", "shear_strength", DEM_PTR(bonds.shear_strength), 0, false).sane(-kInf, 1e12),
      other("membrane", "enabled", Kind::boolean, DEM_PTR(membrane.enabled)),
      real("membrane", "diameter_ratio", DEM_PTR(membrane.diameter_ratio), 0, false, 1, true),
      real("membrane", "kn", DEM_PTR(membrane.kn), 0, true).sane(-kInf, 1e12),
      real("membrane", "ks", DEM_PTR(membrane.ks), 0, true).sane(-kInf, 1e12),
      real("membrane", "tension_ratio", DEM_PTR(membrane.tension_ratio), 0, false, 1, true),
      real("membrane", "density", DEM_PTR(membrane.density), 1, true).sane(-kInf, 1e5),
      real("membrane", "friction", DEM_PTR(membrane.friction), 0, true).sane(-kInf, 100),
      real("membrane", "extension", DEM_PTR(membrane.extension), 0, true, 1, true),
      other("membrane", "hoop_relief", Kind::boolean, DEM_PTR(membrane.hoop_relief)),
      real("membrane", "hoop_threshold", DEM_PTR(membrane.hoop_threshold), 0, false, 1, false),
      real("membrane", "hoop_growth", DEM_PTR(membrane.hoop_growth), 0, false, 1, false),
      other("membrane", "hoop_shrink", Kind::boolean, DEM_PTR(membrane.hoop_shrink)),
      real("membrane", "hoop_shrink_threshold", DEM_PTR(membrane.hoop_shrink_threshold), 0, false, 1, false),
      real("membrane", "hoop_shrink_step", DEM_PTR(membrane.hoop_shrink_step), 0, false, 1, false),
      choice("membrane", "hoop_relief_mode", DEM_PTR(membrane.hoop_relief_mode), kReliefModeNames),
      choice("membrane", "hoop_trigger", DEM_PTR(membrane.hoop_trigger), kHoopTriggerNames),
      real("membrane", "hoop_force_fraction", DEM_PTR(membrane.hoop_force_fraction), 0, false, 1, false),
      choice("membrane", "interrow_bonds", DEM_PTR(membrane.interrow_bonds), kInterrowNames),
      real("membrane", "interrow_compression_ratio", DEM_PTR(membrane.interrow_compression_ratio), 0, true, 1, true),
      other("membrane", "interrow_shear_elastic", Kind::boolean, DEM_PTR(membrane.interrow_shear_elastic)),
      other("membrane", "meridional_relief", Kind::boolean, DEM_PTR(membrane.meridional_relief)),
      other("membrane", "vertical_pressure", Kind::boolean, DEM_PTR(membrane.vertical_pressure)),
      choice("membrane", "area_convention", DEM_PTR(membrane.area_convention), kAreaNames),
      choice("membrane", "shear_rotation", DEM_PTR(membrane.shear_rotation), kShearRotationNames),
      other("membrane", "load_overhang", Kind::boolean, DEM_PTR(membrane.load_overhang)),
      other("membrane", "top_ring_follows_platen", Kind::boolean, DEM_PTR(membrane.top_ring_follows_platen)),
      real("platens", "kn", DEM_PTR(platens.kn), 0, false).sane(-kInf, 1e13),
      real("platens", "ks", DEM_PTR(platens.ks), 0, true).sane(-kInf, 1e13),
      real("platens", "friction", DEM_PTR(platens.friction), 0, true).sane(-kInf, 100),
      other("platens", "seal", Kind::boolean, DEM_PTR(platens.seal)),
      real("loading", "confining_pressure", DEM_PTR(loading.confining_pressure), 0, false).sane(-kInf, 1e9),
      integer("loading", "ramp_steps", Kind::count, DEM_PTR(loading.ramp_steps), 1),
      real("loading", "platen_velocity", DEM_PTR(loading.platen_velocity), 1e-6, true).sane(-kInf, 10),
      real("loading", "target_axial_strain", DEM_PTR(loading.target_axial_strain), 0, false, 0.5, true),
      integer("loading", "confine_ramp_steps", Kind::count, DEM_PTR(loading.confine_ramp_steps), 1),
      integer("loading", "max_hold_steps", Kind::count, DEM_PTR(loading.max_hold_steps), 0),
      real("loading", "equilibrium_ratio", DEM_PTR(loading.equilibrium_ratio), 0, false, 1, true),
      choice("loading", "servo_platens", DEM_PTR(loading.servo_platens), kServoPlatensNames),
      real("numerics", "timestep_safety", DEM_PTR(numerics.timestep_safety), 0, false, 1, true).sane(1e-3, kInf),
      real("numerics", "density_scaling", DEM_PTR(numerics.density_scaling), 1, true).sane(-kInf, 1e6),
      choice("numerics", "damping_frame", DEM_PTR(numerics.damping_frame), kDampingFrameNames),
      integer("numerics", "check_every", Kind::count, DEM_PTR(numerics.check_every), 1, 100000000),
      integer("numerics", "threads", Kind::integer, DEM_PTR(numerics.threads), 0, 1024),
      integer("output", "history_every", Kind::count, DEM_PTR(output.history_every), 1),
      real("output", "snapshot_every_strain", DEM_PTR(output.snapshot_every_strain), 0, true).sane(-kInf, 0.5),
      real("output", "checkpoint_every_seconds", DEM_PTR(output.checkpoint_every_seconds), 0, true).sane(-kInf, 1e7),
      integer("output", "measurement_spheres", Kind::count, DEM_PTR(output.measurement_spheres), 0, 9),
      real("output", "measurement_radius_ratio", DEM_PTR(output.measurement_radius_ratio), 0, false, 1, false),
  };
  return f;
}
#undef DEM_PTR

const std::vector<std::string>& sections() {
  static const std::vector<std::string> s = {"sample", "bonds", "membrane", "platens", "loading", "numerics", "output"};
  return s;
}

const Field* find_field(std::string_view section, std::string_view key) {
  for (const Field& f : fields())
    if (section == f.section && key == f.key) return &f;
  return nullptr;
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0u : 1u)});
      diag = up;
    }
  }
  return row[b.size()];
}

/// The valid key nearest to section.key: the key name counts twice, the section once, so a key
/// put in the wrong section is found in the right one.
std::string suggest_key(std::string_view section, std::string_view key) {
  std::size_t best = std::numeric_limits<std::size_t>::max();
  std::string out;
  for (const Field& f : fields()) {
    const std::size_t d = 2 * edit_distance(key, f.key) + (section == f.section ? 0 : 1);
    if (d < best) best = d, out = f.path();
  }
  return out;
}

std::string suggest_section(std::string_view name) {
  std::size_t best = std::numeric_limits<std::size_t>::max();
  std::string out;
  for (const std::string& s : sections()) {
    const std::size_t d = edit_distance(name, s);
    if (d < best) best = d, out = s;
  }
  return out;
}

std::string fmt_real(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string range_text(const Field& f) {
  if (f.kind == Kind::real) {
    std::string t = f.hi == kInf ? std::string(f.lo_incl ? ">= " : "> ") + fmt_real(f.lo)
                                 : std::string("in ") + (f.lo_incl ? "[" : "(") + fmt_real(f.lo) + ", " +
                                       fmt_real(f.hi) + (f.hi_incl ? "]" : ")");
    if (f.sane_lo > f.lo) t += " and >= " + fmt_real(f.sane_lo);
    if (f.sane_hi < f.hi) t += " and <= " + fmt_real(f.sane_hi);
    return t;
  }
  if (f.ihi == kIntMax) return "an integer >= " + std::to_string(f.ilo);
  return "an integer in [" + std::to_string(f.ilo) + ", " + std::to_string(f.ihi) + "]";
}

[[noreturn]] void invalid(const std::string& path, const std::string& value, const std::string& rule) {
  throw ConfigError(path + " = " + value + " is invalid: must be " + rule, path);
}

void check_real(const Field& f, double v) {
  if (!std::isfinite(v)) invalid(f.path(), fmt_real(v), "a finite number");
  if (v != 0 && std::fabs(v) < std::numeric_limits<double>::min())
    invalid(f.path(), fmt_real(v),
            "a normal number, not a denormal (|value| >= 2.2250738585072014e-308), and " + range_text(f));
  const bool lo_ok = (f.lo_incl ? v >= f.lo : v > f.lo) && v >= f.sane_lo;
  const bool hi_ok = (f.hi_incl ? v <= f.hi : v < f.hi) && v <= f.sane_hi;
  if (!lo_ok || !hi_ok) invalid(f.path(), fmt_real(v), range_text(f));
}

void check_int(const Field& f, std::int64_t v) {
  if (v < f.ilo || v > f.ihi) invalid(f.path(), std::to_string(v), range_text(f));
}

bool valid_name(std::string_view n) {
  // Not only dots: the name is a folder name (out/<name>), and "." or ".." would leave out/.
  if (n.empty() || n.size() > 128 || n.find_first_not_of('.') == std::string_view::npos) return false;
  return std::all_of(n.begin(), n.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
           c == '.';
  });
}

constexpr const char* kNameRule = "1 to 128 characters from [A-Za-z0-9_.-], not only dots";

bool valid_path(std::string_view n) {
  if (n.size() > 4096) return false;
  return std::all_of(n.begin(), n.end(), [](char c) { return static_cast<unsigned char>(c) >= 0x20 && c != 0x7f; });
}

/// `s` with control characters (NUL included) written as TOML escapes (\u0000): a message keeps
/// everything after them, and a terminal shows them.
std::string printable(std::string_view s) {
  std::string o;
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", static_cast<unsigned>(u));
      o += b;
    } else {
      o += c;
    }
  }
  return o;
}

std::string describe(const toml::node& n) {
  if (n.is_table()) return "a table";
  if (n.is_array()) return "an array";
  if (const auto* t = n.as_string()) {
    std::string v = "\"" + printable(t->get()) + "\"";
    return v.size() > 60 ? v.substr(0, 57) + "..." : v;
  }
  std::ostringstream os;
  n.visit([&](auto&& x) { os << x; });
  std::string s = os.str();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

std::string kind_text(const Field& f) {
  switch (f.kind) {
    case Kind::real: return "a number";
    case Kind::count:
    case Kind::integer: return "an integer";
    case Kind::boolean: return "true or false";
    case Kind::text: return "a string";
    case Kind::path: return "a string (file path)";
    case Kind::choice: {
      std::string out = "one of ";
      for (std::size_t q = 0; q < f.names.size(); ++q) out += (q ? ", \"" : "\"") + std::string(f.names[q]) + "\"";
      return out;
    }
  }
  return "?";
}

/// Stores one TOML value into the scenario after checking its type and the key's own range.
void read_value(Scenario& s, const Field& f, const toml::node& n) {
  void* p = f.ptr(s);
  const auto wrong_type = [&] { invalid(f.path(), describe(n), kind_text(f)); };
  switch (f.kind) {
    case Kind::real: {
      double v = 0;
      if (const auto* d = n.as_floating_point()) v = d->get();
      else if (const auto* i = n.as_integer()) v = static_cast<double>(i->get());
      else wrong_type();
      check_real(f, v);
      *static_cast<double*>(p) = v;
      break;
    }
    case Kind::count:
    case Kind::integer: {
      const auto* i = n.as_integer();
      if (!i) wrong_type();
      check_int(f, i->get());
      if (f.kind == Kind::count) *static_cast<std::uint64_t*>(p) = static_cast<std::uint64_t>(i->get());
      else *static_cast<int*>(p) = static_cast<int>(i->get());
      break;
    }
    case Kind::boolean: {
      const auto* b = n.as_boolean();
      if (!b) wrong_type();
      *static_cast<bool*>(p) = b->get();
      break;
    }
    case Kind::path: {
      const auto* t = n.as_string();
      if (!t) wrong_type();
      if (!valid_path(t->get()))
        invalid(f.path(), describe(n), "a file path of at most 4096 printable characters, or \"\"");
      *static_cast<std::string*>(p) = t->get();
      break;
    }
    case Kind::text: {
      const auto* t = n.as_string();
      if (!t) wrong_type();
      if (!valid_name(t->get())) invalid(f.path(), describe(n), kNameRule);
      *static_cast<std::string*>(p) = t->get();
      break;
    }
    case Kind::choice: {
      const auto* t = n.as_string();
      if (!t) wrong_type();
      const auto it = std::find(f.names.begin(), f.names.end(), std::string_view(t->get()));
      if (it == f.names.end()) wrong_type();
      *static_cast<std::uint8_t*>(p) = static_cast<std::uint8_t>(it - f.names.begin());
      break;
    }
  }
}

std::string where(std::string_view origin, const toml::source_region& r) {
  std::string s(origin);
  if (r.begin.line > 0) s += ":" + std::to_string(r.begin.line) + ":" + std::to_string(r.begin.column);
  return s + ": ";
}

/// Reads `n` into field `f`, prefixing any error with the file position.
void read_at(Scenario& s, const Field& f, const toml::node& n, std::string_view origin) {
  try {
    read_value(s, f, n);
  } catch (const ConfigError& e) {
    throw ConfigError(where(origin, n.source()) + e.what(), e.key());
  }
}

[[noreturn]] void unknown_key(std::string_view origin, const toml::node& n, std::string_view section,
                              std::string_view key) {
  const std::string path = section.empty() ? std::string(key) : std::string(section) + "." + std::string(key);
  throw ConfigError(
      where(origin, n.source()) + "unknown key " + path + " (did you mean " + suggest_key(section, key) + "?)", path);
}

std::string toml_real(double v) {
  std::string s = fmt_real(v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string value_text(const Scenario& s, const Field& f) {
  void* p = f.ptr(const_cast<Scenario&>(s));
  switch (f.kind) {
    case Kind::real: return toml_real(*static_cast<const double*>(p));
    case Kind::count: return std::to_string(*static_cast<const std::uint64_t*>(p));
    case Kind::integer: return std::to_string(*static_cast<const int*>(p));
    case Kind::boolean: return *static_cast<const bool*>(p) ? "true" : "false";
    case Kind::text: return "\"" + *static_cast<const std::string*>(p) + "\"";
    case Kind::path: {
      std::string out = "\"";
      for (char ch : *static_cast<const std::string*>(p)) {
        if (ch == '"' || ch == '\\') out += '\\';
        out += ch;
      }
      return out + "\"";
    }
    case Kind::choice: {
      const std::uint8_t v = *static_cast<const std::uint8_t*>(p);
      return v < f.names.size() ? "\"" + std::string(f.names[v]) + "\"" : std::to_string(v);
    }
  }
  return {};
}

std::string_view trim(std::string_view v) {
  const auto b = v.find_first_not_of(" \t");
  if (b == std::string_view::npos) return {};
  const auto e = v.find_last_not_of(" \t");
  return v.substr(b, e - b + 1);
}

}  // namespace

std::vector<std::string> scenario_keys() {
  std::vector<std::string> out;
  for (const Field& f : fields()) out.push_back(f.path());
  return out;
}

void validate(const Scenario& s) {
  for (const Field& f : fields()) {
    void* p = f.ptr(const_cast<Scenario&>(s));
    switch (f.kind) {
      case Kind::real: check_real(f, *static_cast<const double*>(p)); break;
      case Kind::count: {
        const std::uint64_t v = *static_cast<const std::uint64_t*>(p);
        if (v > static_cast<std::uint64_t>(kIntMax)) invalid(f.path(), std::to_string(v), range_text(f));
        check_int(f, static_cast<std::int64_t>(v));
        break;
      }
      case Kind::integer: check_int(f, *static_cast<const int*>(p)); break;
      case Kind::text:
        if (!valid_name(*static_cast<const std::string*>(p)))
          invalid(f.path(), "\"" + *static_cast<const std::string*>(p) + "\"", kNameRule);
        break;
      case Kind::choice: {
        const std::uint8_t v = *static_cast<const std::uint8_t*>(p);
        if (v >= f.names.size()) invalid(f.path(), std::to_string(static_cast<int>(v)), kind_text(f));
        break;
      }
      case Kind::path:
        if (!valid_path(*static_cast<const std::string*>(p)))
          invalid(f.path(), "\"" + *static_cast<const std::string*>(p) + "\"",
                  "a file path of at most 4096 printable characters, or \"\"");
        break;
      case Kind::boolean: break;
    }
  }
  const auto& sm = s.sample;
  if (sm.d_min > sm.d_max) invalid("sample.d_min", fmt_real(sm.d_min), "<= sample.d_max (" + fmt_real(sm.d_max) + ")");
  if (!(sm.d_max < sm.diameter / 4))
    invalid("sample.d_max", fmt_real(sm.d_max), "< sample.diameter / 4 (" + fmt_real(sm.diameter / 4) + ")");
  if (!(sm.d_max < sm.height / 4))
    invalid("sample.d_max", fmt_real(sm.d_max), "< sample.height / 4 (" + fmt_real(sm.height / 4) + ")");
}

std::size_t particle_count(const Scenario::Sample& m) {
  if (m.n_particles > 0) return static_cast<std::size_t>(m.n_particles);
  const double d3 = m.d_max > m.d_min
                        ? (dem::det::pow_int(m.d_max, 4) - dem::det::pow_int(m.d_min, 4)) / (4 * (m.d_max - m.d_min))
                        : m.d_min * m.d_min * m.d_min;
  const double v = std::numbers::pi * 0.25 * m.diameter * m.diameter * m.height;
  return static_cast<std::size_t>(std::llround((1 - m.porosity) * v / (std::numbers::pi / 6 * d3)));
}

namespace {

std::string fmt_g(double v, int digits = 3) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

std::string fmt_bytes(double b) {
  const char* unit[] = {"B", "kB", "MB", "GB", "TB", "PB"};
  int k = 0;
  while (b >= 1000 && k < 5) b /= 1000, ++k;
  return fmt_g(b, 3) + " " + unit[k];
}

double machine_memory() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  return pages > 0 && page > 0 ? static_cast<double>(pages) * static_cast<double>(page) : 0.0;
}

}  // namespace

Derived check_feasible(const Scenario& s, double physical_memory) {
  const auto& m = s.sample;
  Derived d;
  d.physical_memory = physical_memory > 0 ? physical_memory : machine_memory();
  // Sample spheres: as particle_count, in floating point first (a huge N must not overflow).
  const double d3 = m.d_max > m.d_min
                        ? (dem::det::pow_int(m.d_max, 4) - dem::det::pow_int(m.d_min, 4)) / (4 * (m.d_max - m.d_min))
                        : m.d_min * m.d_min * m.d_min;
  const double v_sphere = std::numbers::pi / 6 * d3;
  const double area = std::numbers::pi * 0.25 * m.diameter * m.diameter;
  d.n_from_porosity = m.n_particles == 0;
  const double n_real = (1 - m.porosity) * area * m.height / v_sphere;
  if (d.n_from_porosity) {
    if (!(n_real <= kMaxParticles) || !(n_real >= 0.5))
      throw ConfigError("sample.n_particles = 0 derives N = " + fmt_g(n_real) + " spheres from sample.porosity (" +
                            fmt_g(m.porosity) +
                            "), sample.diameter, sample.height, sample.d_min and sample.d_max; "
                            "allowed: N in [1, 1e8] (set sample.n_particles, or change the sizes)",
                        "sample.n_particles");
    d.n_sample = static_cast<double>(particle_count(m));
  } else {
    d.n_sample = static_cast<double>(m.n_particles);
  }
  // The height the spheres fill at the target porosity: the generation packs them to it.
  d.height_at_porosity = d.n_sample * v_sphere / ((1 - m.porosity) * area);
  if (!(std::fabs(d.height_at_porosity - m.height) <= kHeightTolerance * m.height)) {
    const double n_fit = std::round(n_real);
    const std::string n_text = d.n_from_porosity ? "sample.n_particles = 0 (N = " + fmt_g(d.n_sample, 10) + ")"
                                                 : "sample.n_particles = " + std::to_string(m.n_particles);
    throw ConfigError(n_text + ": the spheres fill " + fmt_g(d.height_at_porosity * 1e3) + " mm of the " +
                          fmt_g(m.diameter * 1e3) + " mm cylinder at sample.porosity = " + fmt_g(m.porosity) +
                          ", but sample.height = " + fmt_g(m.height * 1e3) + " mm; allowed: within " +
                          fmt_g(100 * kHeightTolerance) + " % of sample.height (sample.n_particles about " +
                          fmt_g(n_fit, 10) + ", or 0 to derive it, or change sample.height)",
                      "sample.n_particles");
  }
  // The membrane's ring array, as the Membrane constructor sizes it (membrane.cpp), on sample.height.
  const double r = 0.5 * m.diameter, d_nom = s.membrane.diameter_ratio * m.d_min;
  const double cols = std::ceil(2 * std::numbers::pi * (r + 0.5 * d_nom) / d_nom);
  if (!(cols <= 1e6))
    throw ConfigError("membrane.diameter_ratio = " + fmt_g(s.membrane.diameter_ratio) + " with sample.d_min = " +
                          fmt_g(m.d_min) + " and sample.diameter = " + fmt_g(m.diameter) + " gives " + fmt_g(cols) +
                          " membrane balls per ring; allowed: at most 1e6 (a larger membrane.diameter_ratio)",
                      "membrane.diameter_ratio");
  const double sn = dem::det::sin(std::numbers::pi / cols), d_m = 2 * r * sn / (1 - sn), r_c = r + 0.5 * d_m;
  const double chord = 2 * r_c * dem::det::sin(std::numbers::pi / (2.0 * cols));
  const double dz = std::sqrt(d_m * d_m - chord * chord);
  const double rows = std::ceil((1 + s.membrane.extension) * m.height / dz - 1e-9) + 1;
  d.membrane_cols = cols, d.membrane_rows = rows, d.n_membrane = rows * cols;
  if (!(d.n_membrane <= kMaxParticles) || !(d.n_membrane + d.n_sample <= kMaxParticles))
    throw ConfigError("the membrane has " + fmt_g(rows) + " rows x " + fmt_g(cols) + " balls = " + fmt_g(d.n_membrane) +
                          " balls (membrane.diameter_ratio x sample.d_min against "
                          "sample.diameter, sample.height and membrane.extension), with " +
                          fmt_g(d.n_sample) +
                          " sample spheres; allowed: at most 1e8 particles in all (a larger "
                          "membrane.diameter_ratio, or a smaller sample)",
                      "membrane.diameter_ratio");
  const double n_all = d.n_sample + d.n_membrane;
  // Neighbour-search cells: edge d_max + skin (1e-4 m) over the membrane's extent.
  const double edge = m.d_max + 1e-4, width = 2 * (r_c + d_m);
  d.cells = std::min(
      std::ceil(width / edge) * std::ceil(width / edge) * std::ceil((1 + s.membrane.extension) * m.height / edge + 1),
      8 * n_all + 1000);
  // Memory and checkpoint size, measured on the reference and CI scenes (scenarios/triaxial.cpp
  // state: ~1.3 kB per particle resident, ~1 kB per particle in a checkpoint, which is also built in
  // memory), plus the program itself.
  d.memory_bytes = 2500 * n_all + 3e7;
  d.checkpoint_bytes = 1000 * n_all + 1e5;
  d.step_seconds = n_all / 5e6;
  d.generation_steps = 50 * 400 + static_cast<double>(m.max_consolidation_steps) + 200;
  if (d.physical_memory > 0 && !(d.memory_bytes <= d.physical_memory))
    throw ConfigError("the scene (" + fmt_g(d.n_sample) +
                          " sample spheres from sample.n_particles / "
                          "sample.porosity and the sizes, " +
                          fmt_g(d.n_membrane) +
                          " membrane balls from "
                          "membrane.diameter_ratio) needs an estimated " +
                          fmt_bytes(d.memory_bytes) + " of memory; this machine has " + fmt_bytes(d.physical_memory) +
                          " (fewer or larger spheres, a smaller sample, or a larger membrane.diameter_ratio)",
                      "sample.n_particles");
  return d;
}

std::string describe_derived(const Derived& d, int threads) {
  const int t = std::max(threads, 1);
  const double step = d.step_seconds / t;
  std::string o =
      fmt_g(d.n_sample, 10) + " sample spheres" + (d.n_from_porosity ? " (from the porosity)" : "") + ", membrane " +
      fmt_g(d.membrane_rows, 10) + " x " + fmt_g(d.membrane_cols, 10) + " = " + fmt_g(d.n_membrane, 10) + " balls, ~" +
      fmt_g(d.cells, 2) + " search cells; memory ~" + fmt_bytes(d.memory_bytes) +
      " (this machine: " + fmt_bytes(d.physical_memory) + "), checkpoints ~" + fmt_bytes(d.checkpoint_bytes) + "; ~" +
      fmt_g(step * 1e3, 2) + " ms per step on " + std::to_string(t) + " thread" + (t > 1 ? "s" : "") +
      " (at ~5e6 particle-steps/s per thread); generation <= " + fmt_g(d.generation_steps, 10) + " steps (~" +
      fmt_g(d.generation_steps * step * d.n_sample / std::max(d.n_sample + d.n_membrane, 1.0) / 60, 2) + " min)";
  return o;
}

Scenario parse_scenario(std::string_view toml_text, std::string_view origin) {
  toml::table root;
  try {
    root = toml::parse(toml_text, origin);
  } catch (const toml::parse_error& e) {
    throw ConfigError(where(origin, e.source()) + "TOML syntax error: " + std::string(e.description()));
  }
  Scenario s;
  for (auto&& [k, node] : root) {
    const std::string_view key = k.str();
    if (std::find(sections().begin(), sections().end(), key) != sections().end()) {
      const toml::table* t = node.as_table();
      if (!t)
        throw ConfigError(where(origin, node.source()) + std::string(key) + " = " + describe(node) +
                              " is invalid: must be a table ([" + std::string(key) + "])",
                          std::string(key));
      for (auto&& [k2, n2] : *t) {
        const Field* f = find_field(key, k2.str());
        if (!f) unknown_key(origin, n2, key, k2.str());
        read_at(s, *f, n2, origin);
      }
    } else if (const Field* f = find_field("", key)) {
      read_at(s, *f, node, origin);
    } else if (node.is_table()) {
      throw ConfigError(where(origin, node.source()) + "unknown section [" + std::string(key) + "] (did you mean [" +
                            suggest_section(key) + "]?)",
                        std::string(key));
    } else {
      unknown_key(origin, node, "", key);
    }
  }
  try {
    validate(s);
  } catch (const ConfigError& e) {
    throw ConfigError(std::string(origin) + ": " + e.what(), e.key());
  }
  return s;
}

Scenario load_scenario(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);  // follows symbolic links
  if (!fs::exists(st)) throw ConfigError("cannot open scenario file " + path + ": no such file");
  if (fs::is_directory(st)) throw ConfigError("cannot open scenario file " + path + ": is a directory");
  // A FIFO would block the open (and /dev/zero never end): only regular files are read.
  if (!fs::is_regular_file(st))
    throw ConfigError("cannot open scenario file " + path + ": not a regular file (a FIFO, device or socket)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError("cannot open scenario file " + path + ": permission denied or unreadable");
  constexpr std::size_t kMaxBytes = 1 << 20;
  std::string text;
  char buf[4096];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    text.append(buf, static_cast<std::size_t>(in.gcount()));
    if (text.size() > kMaxBytes) throw ConfigError("scenario file " + path + " is larger than 1 MiB");
  }
  if (in.bad()) throw ConfigError("cannot read scenario file " + path);
  return parse_scenario(text, path);
}

void apply_override(Scenario& s, std::string_view assignment) {
  const std::string ctx = "--set " + printable(assignment) + ": ";
  const auto eq = assignment.find('=');
  if (eq == std::string_view::npos)
    throw ConfigError(ctx + "expected section.key=value (for example loading.confining_pressure=4e6)");
  const std::string_view path = trim(assignment.substr(0, eq));
  const std::string_view value = trim(assignment.substr(eq + 1));
  if (path.empty()) throw ConfigError(ctx + "missing key before '=' (expected section.key=value)");
  const auto dot = path.find('.');
  const std::string_view section = dot == std::string_view::npos ? std::string_view{} : path.substr(0, dot);
  const std::string_view key = dot == std::string_view::npos ? path : path.substr(dot + 1);
  const Field* f = find_field(section, key);
  if (!f && section.empty() && std::find(sections().begin(), sections().end(), key) != sections().end()) {
    std::string keys;  // a section given as a key (--set loading=4e6): name its keys, not a far-off key
    for (const Field& g : fields())
      if (key == g.section) keys += (keys.empty() ? "" : ", ") + g.path();
    throw ConfigError(ctx + "unknown key " + std::string(key) + ": " + std::string(key) +
                          " is a section; set one of its keys: " + keys,
                      std::string(path));
  }
  if (!f) {
    if (!section.empty() && std::find(sections().begin(), sections().end(), section) == sections().end() &&
        key.find('.') == std::string_view::npos && !find_field("", section))
      throw ConfigError(
          ctx + "unknown section " + std::string(section) + " (did you mean " + suggest_key(section, key) + "?)",
          std::string(path));
    throw ConfigError(ctx + "unknown key " + std::string(path) + " (did you mean " + suggest_key(section, key) + "?)",
                      std::string(path));
  }
  if (value.empty())
    throw ConfigError(
        ctx + "missing value for " + f->path() + " (must be " + kind_text(*f) +
            (f->kind == Kind::real || f->kind == Kind::count || f->kind == Kind::integer ? ", " + range_text(*f)
                                                                                         : std::string()) +
            ")",
        f->path());
  // The value is read as a TOML value, so the types are the file's; a bare word is a string for the
  // string-valued keys (name=foo, membrane.area_convention=inner).
  toml::table t;
  bool parsed = false;
  if (value.find_first_of("\n\r") == std::string_view::npos) {
    try {
      t = toml::parse("v = " + std::string(value));
      parsed = t.size() == 1 && t.contains("v");
    } catch (const toml::parse_error&) {
    }
  }
  const bool stringy = f->kind == Kind::text || f->kind == Kind::choice || f->kind == Kind::path;
  if (!parsed || (stringy && !t["v"].is_string())) {
    if (!stringy)
      throw ConfigError(ctx + f->path() + " = " + printable(value) + " is invalid: must be " + kind_text(*f),
                        f->path());
    t.insert_or_assign("v", std::string(value));
  }
  try {
    read_value(s, *f, *t.get("v"));
  } catch (const ConfigError& e) {
    throw ConfigError(ctx + e.what(), e.key());
  }
}

std::vector<std::string> scenario_differences(const Scenario& a, const Scenario& b) {
  std::vector<std::string> out;
  for (const Field& f : fields()) {
    const std::string va = value_text(a, f), vb = value_text(b, f);
    if (va != vb) out.push_back(std::string(f.section) + (f.section[0] ? "." : "") + f.key + ": " + va + " vs " + vb);
  }
  return out;
}

std::string to_toml(const Scenario& s) {
  std::string out =
      "# TriaxDEM scenario, fully resolved (every key; units, meaning and ranges: scenarios/reference.toml)\n";
  std::string section = "";
  for (const Field& f : fields()) {
    if (section != f.section) {
      section = f.section;
      out += "\n[" + section + "]\n";
    }
    out += std::string(f.key) + " = " + value_text(s, f) + "\n";
  }
  return out;
}

}  // namespace dem::scenarios
