// Scenario files for `triax run` / `triax check` (issue 5): TOML, SI units, compression positive.
//
// The defaults below are the project's reference scenario (docs/model.md §2 and §5.1: the paper's bonded
// 1 MPa test); the [membrane] keys' defaults are membrane::MembraneParams' own. Every key is declared
// once, as a row of the key table in config.cpp (section, key, member, range, doc): parsing, --set,
// validation, to_toml and reference_toml() (`triax keys`, committed as scenarios/reference.toml, which
// a test compares byte for byte) follow from it.
//
// Rules:
//   * every key is optional; a missing key keeps its default, so an empty file means "all defaults";
//   * unknown sections and keys are errors (the nearest valid key is suggested);
//   * wrong types are errors; a real-valued key also accepts a TOML integer (`kn = 10000000`), an
//     integer-valued key does not accept a float; NaN and +-inf are rejected;
//   * every error is a ConfigError whose message names the key, the value and the allowed range.
#pragma once
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>
#include "dem/membrane/params.hpp"

namespace dem::scenarios {

/// Thrown for every unreadable, malformed or invalid scenario or override. `key()` is the offending
/// key ("sample.d_min"), or empty when the error is not about one key (missing file, TOML syntax).
class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& message, std::string key = {}) : std::runtime_error(message), key_(std::move(key)) {}
  const std::string& key() const noexcept { return key_; }

 private:
  std::string key_;
};

/// The contact law of the sample's contacts (core::ContactLawKind; docs/model.md §4.1, §4.14).
enum class ContactLawChoice : std::uint8_t { linear, hertz_mindlin };
/// The velocity local damping acts against (docs/model.md D13): the platens' axial affine field, that
/// and the sleeve's uniform radial expansion, or absolute.
enum class DampingFrame : std::uint8_t { affine, absolute, affine_radial };
/// Which platens the confinement servo moves (docs/model.md D15).
enum class ServoPlatens : std::uint8_t { both, top };
/// Which platens move in shear: the top one at loading.platen_velocity (the paper), or both toward the
/// middle at half of it each (the same strain rate).
enum class ShearPlatens : std::uint8_t { top, both };
/// How the generation lattice is filled (docs/model.md D15).
enum class SampleLayers : std::uint8_t { complete, bottom_up };
enum class SampleJitter : std::uint8_t { xy, xyz };

struct Scenario {
  std::string name = "paper2012_bonded_p1";  ///< [A-Za-z0-9_.-]+ (used in output names)
  std::uint64_t seed = 1;

  struct Sample {
    double diameter = 0.05;               ///< D0 [m]
    double height = 0.1;                  ///< H0 [m]
    std::uint64_t n_particles = 7250;     ///< 0 = derived from `porosity` and the geometry
    double porosity = 0.42;               ///< target porosity after generation (sizes the packing)
    double d_min = 0.002, d_max = 0.004;  ///< diameters uniform by number [m]
    double density = 2650;                ///< [kg/m^3]
    double kn = 1e7, ks = 1e7;            ///< ball stiffness [N/m]
    double friction = 0.5;
    double damping = 0.7;                            ///< local damping coefficient
    double consolidation_stress = 5e4;               ///< isotropic servo stress at the end of generation [Pa]
    std::uint64_t max_consolidation_steps = 300000;  ///< cap on the generation's servo stage (D16)
    double start_size = 0.4;  ///< generation: the lattice spheres' size / their final size (core/scenes.hpp; D16)
    SampleJitter jitter = SampleJitter::xyz;  ///< generation: the lattice points' jitter (core/scenes.hpp; D16)
    std::uint64_t mixing_steps = 5000;  ///< generation: free-flight steps before the growth (core/scenes.hpp; D16)
    double generation_friction = 0.1;   ///< generation: the friction while the spheres grow and consolidate
    SampleLayers layers = SampleLayers::complete;  ///< D15: complete lattice layers, equal platen clearance
    std::string file;  ///< saved sample: "" = generate; else load it, or generate and save it there
    /// The contact law of every ball-ball and ball-wall contact (linear: kn, ks above and the platens';
    /// hertz_mindlin: one material for the whole scene, balls and walls).
    ContactLawChoice contact_law = ContactLawChoice::linear;
    double youngs_modulus = 70e9;  ///< E [Pa] (hertz_mindlin)
    double poisson_ratio = 0.3;    ///< nu (hertz_mindlin)
    double restitution = 1;        ///< e; < 1: Tsuji dashpots (hertz_mindlin)
    double rolling_friction = 0;   ///< mu_r of the type C rolling resistance (docs/model.md §4.15); 0 = off
    double rolling_damping = 0.3;  ///< eta_r, the rolling dashpot's fraction of critical damping
    bool operator==(const Sample&) const = default;
  } sample;

  struct Bonds {
    bool enabled = true;
    double radius = 1e-3;                 ///< parallel-bond radius [m]
    double kn = 3.183e12, ks = 3.183e12;  ///< stiffness per area [Pa/m]
    double normal_strength = 15.915e6;    ///< [Pa]
    double shear_strength = 15.915e6;     ///< [Pa]
    double strength_scatter = 0;          ///< coefficient of variation of both strengths; 0 = uniform
    std::uint64_t scatter_seed = 1;       ///< seed of the strength factors
    /// Capped ends (docs/model.md §4.5): the strengths of the bonds whose centre lies within end_zone of
    /// a platen face at installation times end_strength_factor. 1 (or end_zone 0) = every bond alike.
    double end_strength_factor = 2;  ///< D16 (1 = the paper)
    double end_zone = 0.005;         ///< [m] (D16; 0 = the paper)
    bool operator==(const Bonds&) const = default;
  } bonds;

  struct Membrane {
    bool enabled = true;
    double kn = 0, ks = 0;  ///< [N/m]; 0 = the stiffness rule kn = 400 p d_m (ks = 0: = kn), onto params.k_n, k_s
    /// The engine's parameters: the other [membrane] keys point into it, so their defaults are its own
    /// (interrow_bonds is latex_interrow); k_n, k_s are set from the keys above when the membrane is built,
    /// and its members without a key (bond_strength, has_skirts, ...) keep their defaults.
    membrane::MembraneParams params;
    bool operator==(const Membrane&) const = default;
  } membrane;

  struct Platens {
    double kn = 1e8, ks = 1e8;  ///< [N/m]
    double friction = 0.01;     ///< lubricated platens (D16; 0 = the paper's smooth walls)
    /// Sample spheres cannot pass a platen's face plane outside its rim (the cap sealed to the
    /// membrane; see sample spheres squeezed out past the top platen in docs/results.md). Membrane
    /// balls still see the disc and its skirt.
    bool seal = true;
    bool operator==(const Platens&) const = default;
  } platens;

  struct Loading {
    double confining_pressure = 1e6;           ///< p [Pa]
    std::uint64_t ramp_steps = 100000;         ///< steps of the linear platen-velocity ramp
    double platen_velocity = 0.05;             ///< top platen speed after the ramp [m/s]
    double target_axial_strain = 0.15;         ///< stop the shear here
    std::uint64_t confine_ramp_steps = 50000;  ///< steps of the linear membrane-pressure ramp
    std::uint64_t max_hold_steps = 200000;     ///< cap on the equilibrium hold after the ramp
    double equilibrium_ratio = 1e-3;  ///< hold ends when unbalanced/contact force < this (and sigma_zz within 1 %)
    ServoPlatens servo_platens = ServoPlatens::both;  ///< D15: both platens servoed in confinement
    ShearPlatens shear_platens = ShearPlatens::top;   ///< which platens move in shear
    bool operator==(const Loading&) const = default;
  } loading;

  struct Numerics {
    double timestep_safety = 0.8;                       ///< dt = this x the critical estimate
    double density_scaling = 1.0;                       ///< mass scaling factor (1 = none)
    DampingFrame damping_frame = DampingFrame::affine;  ///< D13
    std::uint64_t check_every = 1000;  ///< steps between health checks, timestep control and the hold's end test
    int threads = 0;                   ///< 0 = all cores
    bool operator==(const Numerics&) const = default;
  } numerics;

  struct Output {
    std::uint64_t history_every = 1000;     ///< steps between history.csv rows
    double snapshot_every_strain = 0.005;   ///< axial strain between snapshots (0 = none)
    double checkpoint_every_seconds = 600;  ///< wall seconds between checkpoints (0 = stage ends only)
    std::uint64_t measurement_spheres = 3;  ///< number of measurement spheres (docs/model.md §4.10)
    double measurement_radius_ratio = 0.8;  ///< sphere radius / sample radius
    bool operator==(const Output&) const = default;
  } output;

  bool operator==(const Scenario&) const = default;
};

/// Reads and parses a scenario file ("cannot open" if it does not exist); validates it.
Scenario load_scenario(const std::string& path);
/// Parses TOML text; `origin` (a file name) prefixes error messages. Validates the result.
Scenario parse_scenario(std::string_view toml_text, std::string_view origin = "<string>");
/// Applies one "section.key=value" override (top-level keys: "name=...", "seed=..."). Checks the
/// syntax, the key, the type and the key's own range; call validate() after all overrides.
void apply_override(Scenario& s, std::string_view assignment);
/// The fully resolved scenario as TOML (every key); parse_scenario(to_toml(s)) == s.
std::string to_toml(const Scenario& s);
/// The keys whose values differ, as "section.key: <a> vs <b>" in file order (empty: the same
/// configuration). Semantic: a key missing from a file has its default, so a scenario written before
/// a key existed equals one that has the key at its default.
std::vector<std::string> scenario_differences(const Scenario& a, const Scenario& b);
/// Checks every key's range and the cross-key constraints; throws ConfigError on the first failure.
void validate(const Scenario& s);
/// Keys set away from their defaults that the rest of the scenario makes inert (e.g. a latex-only
/// key with interrow_bonds = "linear"): one sentence each, naming the key and the key it needs. Valid
/// input (a run may carry them, say from a sweep); triax run and triax check print them as notes.
std::vector<std::string> inert_settings(const Scenario& s);
/// Every valid key, "name", "seed", "sample.diameter", ... in file order.
std::vector<std::string> scenario_keys();
/// The reference scenario file: every section and key with its default, meaning, unit and range, from
/// the key table (`triax keys` prints it; scenarios/reference.toml is this text).
std::string reference_toml();

/// The generated sample's height may differ from sample.height by at most this fraction: checked up
/// front on the height that N spheres fill at sample.porosity (a sample.n_particles at odds with the
/// geometry), on a saved sample when it is loaded, and on the generated sample.
constexpr double kHeightTolerance = 0.10;
/// Limits of the derived scene sizes.
constexpr double kMaxParticles = 1e8;  ///< sample spheres, membrane balls, and both together

/// The number of sample spheres: sample.n_particles, or when it is 0, N from the porosity:
/// (1 - n) V / (pi/6 E[d^3]), d uniform by number (call check_feasible first: it bounds the result).
std::size_t particle_count(const Scenario::Sample& m);

/// Quantities derived from a scenario before anything is allocated: `triax check` prints them and
/// `triax run` refuses an infeasible scene (exit 2) before it touches its output directory.
struct Derived {
  double n_sample = 0;            ///< sample spheres (sample.n_particles, or from the porosity)
  bool n_from_porosity = false;   ///< sample.n_particles = 0
  double height_at_porosity = 0;  ///< height that n_sample spheres fill at sample.porosity [m]
  double membrane_rows = 0, membrane_cols = 0, n_membrane = 0;  ///< the membrane's ring array
  double cells = 0;             ///< neighbour-search cells (the engine coarsens them to <= 8 N + 1000)
  double memory_bytes = 0;      ///< peak resident memory, checkpoint buffer included (+-50 %)
  double checkpoint_bytes = 0;  ///< the largest checkpoint file (after the membrane is installed)
  double step_seconds = 0;      ///< wall time of one step on one thread (at ~5e6 particle-steps/s)
  double generation_steps = 0;  ///< at most: 50 x 400 growth + max_consolidation_steps + 200
  double physical_memory = 0;   ///< this machine's [bytes]
};
/// Computes the derived quantities and checks each against its limit: N in [1, 1e8]; the height N
/// spheres fill at the porosity within kHeightTolerance of sample.height; at most 1e6 membrane balls
/// per ring and 1e8 in all (with the sample spheres); the memory estimate within `physical_memory`
/// (0: this machine's). Throws ConfigError naming the keys, the value and the allowed range.
Derived check_feasible(const Scenario& s, double physical_memory = 0);
/// A one-paragraph report of `d` (sizes, memory, time per step with `threads` threads).
std::string describe_derived(const Derived& d, int threads);

}  // namespace dem::scenarios
