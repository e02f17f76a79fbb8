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

/// choice: an enumeration with std::uint8_t values 0, 1, ..., written as the strings Field::names;
/// flag: a bool written as one of two strings, names[0] for false and names[1] for true.
enum class Kind : std::uint8_t { real, count, integer, boolean, text, choice, flag, path };

/// One key of the scenario: where it lives in the struct, its type, its own range and its documentation
/// (reference_toml() writes the doc, then the range generated from lo, hi, sane_lo, sane_hi, ilo, ihi).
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
  std::span<const char* const> names = {};  ///< choice, flag: the spelling of each value, in value order
  /// Meaning, unit, notes and the constraints against other keys (not the key's own range).
  const char* help = "";

  std::string path() const { return *section ? std::string(section) + "." + key : std::string(key); }
  Field sane(double l, double h) const {
    Field f = *this;
    f.sane_lo = l, f.sane_hi = h;
    return f;
  }
  Field doc(const char* text) const {
    Field f = *this;
    f.help = text;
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
Field choice(const char* sec, const char* key, void* (*p)(Scenario&), std::span<const char* const> names,
             Kind kind = Kind::choice) {
  Field f{sec, key, kind, p};
  f.names = names;
  return f;
}

// The enumerations' spellings, in value order (choice keys store the value as its std::uint8_t; the
// membrane's are the engine's own enumerations, membrane/params.hpp).
template <class E> constexpr bool is_u8_enum = std::is_same_v<std::underlying_type_t<E>, std::uint8_t>;
using MP = membrane::MembraneParams;
constexpr const char* kAreaNames[] = {"centre", "inner"};
static_assert(is_u8_enum<membrane::AreaConvention> && static_cast<int>(membrane::AreaConvention::centre) == 0 &&
              static_cast<int>(membrane::AreaConvention::inner) == 1);
constexpr const char* kShearRotationNames[] = {"exact", "first_order"};
static_assert(is_u8_enum<membrane::ShearRotation> && static_cast<int>(membrane::ShearRotation::exact) == 0 &&
              static_cast<int>(membrane::ShearRotation::first_order) == 1);
constexpr const char* kContactLawNames[] = {"linear", "hertz_mindlin"};
static_assert(is_u8_enum<ContactLawChoice> && static_cast<int>(ContactLawChoice::linear) == 0 &&
              static_cast<int>(ContactLawChoice::hertz_mindlin) == 1);
constexpr const char* kReliefModeNames[] = {"radius", "rest_length"};
static_assert(is_u8_enum<MP::ReliefMode> && static_cast<int>(MP::ReliefMode::radius) == 0 &&
              static_cast<int>(MP::ReliefMode::rest_length) == 1);
constexpr const char* kHoopTriggerNames[] = {"gap", "force"};
static_assert(is_u8_enum<MP::HoopTrigger> && static_cast<int>(MP::HoopTrigger::gap) == 0 &&
              static_cast<int>(MP::HoopTrigger::force) == 1);
constexpr const char* kInterrowNames[] = {"linear", "latex"};  // MembraneParams::latex_interrow false, true
constexpr const char* kDampingFrameNames[] = {"affine", "absolute", "affine_radial"};
static_assert(static_cast<int>(DampingFrame::affine) == 0 && static_cast<int>(DampingFrame::absolute) == 1 &&
              static_cast<int>(DampingFrame::affine_radial) == 2);
constexpr const char* kServoPlatensNames[] = {"both", "top"};
static_assert(static_cast<int>(ServoPlatens::both) == 0 && static_cast<int>(ServoPlatens::top) == 1);
constexpr const char* kShearPlatensNames[] = {"top", "both"};
static_assert(static_cast<int>(ShearPlatens::top) == 0 && static_cast<int>(ShearPlatens::both) == 1);
constexpr const char* kSampleLayersNames[] = {"complete", "bottom_up"};
constexpr const char* kSampleJitterNames[] = {"xy", "xyz"};
static_assert(is_u8_enum<SampleJitter> && static_cast<int>(SampleJitter::xyz) == 1);
static_assert(static_cast<int>(SampleLayers::complete) == 0 && static_cast<int>(SampleLayers::bottom_up) == 1);

/// The key table: every scenario key, once, in file order.
const std::vector<Field>& fields() {
  static const std::vector<Field> f = {
      other("", "name", Kind::text, DEM_PTR(name))
          .doc("run name, used for the default output folder out/<name>; 1-128 chars of [A-Za-z0-9_.-], not only dots"),
      integer("", "seed", Kind::count, DEM_PTR(seed), 0).doc("random seed of the sample generation"),
      // [sample]
      real("sample", "diameter", DEM_PTR(sample.diameter), 0, false)
          .sane(-kInf, 10)
          .doc("D0 [m], sample (cylinder) diameter"),
      real("sample", "height", DEM_PTR(sample.height), 0, false).sane(-kInf, 10).doc("H0 [m], sample height"),
      integer("sample", "n_particles", Kind::count, DEM_PTR(sample.n_particles), 0, 100000000)
          .doc("number of spheres; 0 = derived from porosity and the geometry; the spheres must fill sample.height at "
               "sample.porosity within 10 % (and so must the generated sample)"),
      real("sample", "porosity", DEM_PTR(sample.porosity), 0, false, 1, false)
          .doc("target porosity after generation (sizes the packing; used for N when n_particles = 0)"),
      real("sample", "d_min", DEM_PTR(sample.d_min), 1e-6, true)
          .sane(-kInf, 1)
          .doc("smallest diameter [m] (uniform by number in [d_min, d_max]); <= d_max"),
      real("sample", "d_max", DEM_PTR(sample.d_max), 1e-6, true)
          .sane(-kInf, 1)
          .doc("largest diameter [m]; >= d_min, < diameter/4 and < height/4"),
      real("sample", "density", DEM_PTR(sample.density), 1, true).sane(-kInf, 1e5).doc("particle density [kg/m^3]"),
      real("sample", "kn", DEM_PTR(sample.kn), 0, false)
          .sane(-kInf, 1e12)
          .doc("ball normal stiffness [N/m] (series rule per contact)"),
      real("sample", "ks", DEM_PTR(sample.ks), 0, true).sane(-kInf, 1e12).doc("ball shear stiffness [N/m]"),
      real("sample", "friction", DEM_PTR(sample.friction), 0, true)
          .sane(-kInf, 100)
          .doc("sample friction coefficient mu"),
      real("sample", "damping", DEM_PTR(sample.damping), 0, true, 1, false).doc("local damping coefficient alpha"),
      real("sample", "consolidation_stress", DEM_PTR(sample.consolidation_stress), 0, false)
          .sane(-kInf, 1e9)
          .doc("isotropic servo stress at the end of generation [Pa] (docs/model.md §4.13: ~50 kPa)"),
      integer("sample", "max_consolidation_steps", Kind::count, DEM_PTR(sample.max_consolidation_steps), 0)
          .doc("cap on the generation's servo stage (done earlier when both platens hold the stress within 5 % for "
               "200 steps; a low-friction pack creeps, and the confinement re-equilibrates it anyway)"),
      other("sample", "file", Kind::path, DEM_PTR(sample.file))
          .doc("saved sample: \"\" = generate one (also saved as <out>/sample.bin); a path = load it if it exists "
               "(refused if its sample settings differ), else generate it and save it there (pressure sweeps)"),
      choice("sample", "contact_law", DEM_PTR(sample.contact_law), kContactLawNames)
          .doc("contact law of every ball-ball and ball-wall contact (docs/model.md §4.1, §4.14): \"linear\" (kn, ks "
               "above, the membrane's and the platens') or \"hertz_mindlin\" (Hertz normal, Mindlin no-slip shear, "
               "Tsuji damping; one material, the three keys below, for every ball and wall of the scene; kn and ks "
               "then only set the membrane's bonds)"),
      real("sample", "youngs_modulus", DEM_PTR(sample.youngs_modulus), 0, false)
          .sane(1e3, 1e13)
          .doc("E [Pa] of the hertz_mindlin material"),
      real("sample", "poisson_ratio", DEM_PTR(sample.poisson_ratio), 0, true, 0.5, false)
          .doc("nu of the hertz_mindlin material"),
      real("sample", "restitution", DEM_PTR(sample.restitution), 0, false, 1, true)
          .sane(1e-3, kInf)
          .doc("coefficient of restitution e of hertz_mindlin contacts (< 1: Tsuji dashpots; 1: none, local damping "
               "only)"),
      real("sample", "rolling_friction", DEM_PTR(sample.rolling_friction), 0, true)
          .sane(-kInf, 10)
          .doc("rolling friction mu_r of the type C rolling resistance (Ai et al. 2011, docs/model.md §4.15; torque "
               "limit mu_r R* F_n, stiffness k_t R*^2); 0 = off (a compiled variant: no cost)"),
      real("sample", "rolling_damping", DEM_PTR(sample.rolling_damping), 0, true, 1, true)
          .doc("rolling dashpot, fraction of its critical damping (off while the torque is at its limit)"),
      real("sample", "start_size", DEM_PTR(sample.start_size), 0.2, true, 0.9, true)
          .doc("generation (docs/model.md §4.13): the spheres' size on the lattice as a fraction of their final size, "
               "grown to 1 by radius expansion; 0.7 (the default before D16) keeps the packing close to the lattice "
               "(a near-cubic fabric), smaller starts rearrange it more"),
      choice("sample", "jitter", DEM_PTR(sample.jitter), kSampleJitterNames)
          .doc("generation: \"xy\" moves each lattice point by +-2.5 % of the spacing in x and y (the lattice's "
               "horizontal planes of centres survive); \"xyz\" by up to the most that keeps neighbours apart, in "
               "x, y and z"),
      integer("sample", "mixing_steps", Kind::count, DEM_PTR(sample.mixing_steps), 0)
          .doc("generation: steps of free flight before the radius growth, each sphere with a seeded random velocity "
               "that could take it ~3 d_max, so that the packing forgets its lattice (0 = none; docs/model.md D16)"),
      real("sample", "generation_friction", DEM_PTR(sample.generation_friction), 0, true)
          .sane(-kInf, 2)
          .doc(
              "generation (docs/model.md §4.13): the spheres' friction while they grow and consolidate (sample.friction "
              "from the relaxation after it on)"),
      choice("sample", "layers", DEM_PTR(sample.layers), kSampleLayersNames)
          .doc("docs/model.md D15: the generation lattice in complete layers (the surplus removed at random from the "
               "whole column) and the top platen as far above the top layer as the bottom one below the bottom "
               "layer, so neither end is weaker; \"bottom_up\": filled from the bottom until N (a partial top layer, "
               "the top platen at the highest sphere)"),
      // [bonds]
      other("bonds", "enabled", Kind::boolean, DEM_PTR(bonds.enabled))
          .doc("install parallel bonds (false = unbonded sample)"),
      real("bonds", "radius", DEM_PTR(bonds.radius), 1e-7, true)
          .sane(-kInf, 1)
          .doc("bond radius [m] (the same for every bond)"),
      real("bonds", "kn", DEM_PTR(bonds.kn), 0, false)
          .sane(-kInf, 1e18)
          .doc("normal stiffness per area [Pa/m] (= ball kn / (pi radius^2))"),
      real("bonds", "ks", DEM_PTR(bonds.ks), 0, true).sane(-kInf, 1e18).doc("shear stiffness per area [Pa/m]"),
      real("bonds", "normal_strength", DEM_PTR(bonds.normal_strength), 0, false)
          .sane(-kInf, 1e12)
          .doc("tensile strength [Pa] (= 50 N / (pi radius^2))"),
      real("bonds", "shear_strength", DEM_PTR(bonds.shear_strength), 0, false)
          .sane(-kInf, 1e12)
          .doc("shear strength [Pa]"),
      real("bonds", "strength_scatter", DEM_PTR(bonds.strength_scatter), 0, true, 1, true)
          .doc("coefficient of variation of the bond strengths (docs/model.md §4.5): each bond's normal and shear "
               "strength times one factor max(0.1, 1 + scatter z), z ~ N(0, 1) from its pair's ids and scatter_seed, "
               "the same on every machine; 0 = every bond alike (the paper)"),
      integer("bonds", "scatter_seed", Kind::count, DEM_PTR(bonds.scatter_seed), 0)
          .doc("seed of the bond strength factors (another seed, another arrangement of weak and strong bonds "
               "on the same sample)"),
      real("bonds", "end_strength_factor", DEM_PTR(bonds.end_strength_factor), 0, false, 1e6, true)
          .doc("capped ends: the normal and shear strengths of the bonds whose centre (the midpoint of its two "
               "spheres) lies within bonds.end_zone of a platen face when the bonds are installed, times this "
               "factor, like the capping compound of a laboratory specimen (docs/model.md D16); 1 = every bond alike "
               "(the paper)"),
      real("bonds", "end_zone", DEM_PTR(bonds.end_zone), 0, true, 1, true)
          .doc("the distance from each platen face [m] within which end_strength_factor applies; 0 = none"),
      // [membrane]: enabled, kn, ks are the scenario's; the others are membrane::MembraneParams members.
      other("membrane", "enabled", Kind::boolean, DEM_PTR(membrane.enabled))
          .doc("use the membrane (false = rigid confinement; reserved for the pipeline)"),
      real("membrane", "diameter_ratio", DEM_PTR(membrane.params.diameter_ratio), 0, false, 1, true)
          .doc("membrane ball diameter / sample d_min (2/3); at most 1e6 balls per ring, 1e8 particles in all"),
      real("membrane", "kn", DEM_PTR(membrane.kn), 0, true)
          .sane(-kInf, 1e12)
          .doc("membrane ball normal stiffness [N/m]; 0 = the stiffness rule kn = 400 p d_m (p the confining "
               "pressure, d_m the membrane ball diameter: 0.53 MN/m for the paper's 1 MPa test, 6.4 MN/m at 12 MPa). "
               "The rule keeps a ball's overlap with the sample and its sinking into surface voids the same fraction "
               "of d_m at any pressure and size (README \"Membrane stiffness rule\"); the paper's minimum is 37.5 p "
               "d_m (0.6 MN/m at 12 MPa)"),
      real("membrane", "ks", DEM_PTR(membrane.ks), 0, true)
          .sane(-kInf, 1e12)
          .doc("membrane ball shear stiffness [N/m]; 0 = the same as kn"),
      real("membrane", "tension_ratio", DEM_PTR(membrane.params.tension_ratio), 0, false, 1, true)
          .doc("normal stiffness of a stretched membrane bond / kn (1: linear bond; < 1: the paper's Fig. 4b \"high "
               "compressive, low tensile stiffness\" model, whose balls slide apart under high pressure)"),
      real("membrane", "density", DEM_PTR(membrane.params.density), 1, true)
          .sane(-kInf, 1e5)
          .doc("membrane ball density [kg/m^3]"),
      real("membrane", "friction", DEM_PTR(membrane.params.friction), 0, true)
          .sane(-kInf, 100)
          .doc("membrane-sample and membrane-platen friction"),
      real("membrane", "extension", DEM_PTR(membrane.params.extension), 0, true, 1, true)
          .doc("membrane length beyond the platens, as a fraction of H0, in total (10 % each end)"),
      other("membrane", "hoop_relief", Kind::boolean, DEM_PTR(membrane.params.hoop_relief))
          .doc("grow a row's radii when its mean gap exceeds hoop_threshold"),
      real("membrane", "hoop_threshold", DEM_PTR(membrane.params.hoop_threshold), 0, false, 1, false)
          .doc("hoop-relief trigger, fraction of the row's mean ball radius"),
      real("membrane", "hoop_growth", DEM_PTR(membrane.params.hoop_growth), 0, false, 1, false)
          .doc("relative radius increment per hoop-relief event"),
      other("membrane", "hoop_shrink", Kind::boolean, DEM_PTR(membrane.params.hoop_shrink))
          .doc("docs/model.md D7: also shrink a row whose mean gap is below -hoop_shrink_threshold (needs "
               "hoop_relief). On by default: the membrane settles into the sample's surface voids and its rings, "
               "compressed, would carry part of p (35 % measured on a 20 mm sample at 1 MPa). A real latex sleeve "
               "wrinkles instead (README \"Membrane hoop stress\")"),
      real("membrane", "hoop_shrink_threshold", DEM_PTR(membrane.params.hoop_shrink_threshold), 0, false, 1, false)
          .doc("hoop-shrink trigger, fraction of the row's mean ball radius (hoop force <= k_m/2 x this x r_m)"),
      real("membrane", "hoop_shrink_step", DEM_PTR(membrane.params.hoop_shrink_step), 0, false, 1, false)
          .doc("relative radius decrement per shrink event (keep 2 x step < hoop_threshold + hoop_shrink_threshold)"),
      choice("membrane", "hoop_relief_mode", DEM_PTR(membrane.params.hoop_relief_mode), kReliefModeNames)
          .doc("docs/model.md D14: what hoop relief changes: \"rest_length\" (the row's bond radii take up its mean "
               "gap: in-row bonds stress-free again; the balls' contact radius and mass stay) or \"radius\" (the "
               "paper's: every radius of the row grows by hoop_growth, the contact radius too, and the bonds between "
               "rows with it)"),
      choice("membrane", "hoop_trigger", DEM_PTR(membrane.params.hoop_trigger), kHoopTriggerNames)
          .doc("when a row is relieved: \"force\" (its hoop tension pulls a ball inward by more than "
               "hoop_force_fraction of the ball's pressure force, at most once per row per 100 steps; symmetric "
               "shrink if hoop_shrink) or \"gap\" (the paper's: mean gap > hoop_threshold x the mean radius)"),
      real("membrane", "hoop_force_fraction", DEM_PTR(membrane.params.hoop_force_fraction), 0, false, 1, false)
          .doc("force trigger: the hoop tension's share of sigma_3 it allows"),
      choice("membrane", "interrow_bonds", DEM_PTR(membrane.params.latex_interrow), kInterrowNames, Kind::flag)
          .doc("docs/model.md D14: the bonds between rows. \"latex\": at rest when two rows are their initial pitch "
               "apart, whatever the ring's radius (rest length sqrt(h^2 + dz0^2), h the balls' horizontal "
               "separation), so a bulge or a contraction does not load them and hoop relief acts on the in-row bonds "
               "alone; slack in compression (interrow_compression_ratio), so the sleeve takes up the sample's "
               "shortening as a latex sleeve does by wrinkling, instead of standing as a column and carrying axial "
               "load. \"linear\": the paper's contact bonds (rest length r_A + r_B, as stiff in compression as in "
               "tension)"),
      real("membrane", "interrow_compression_ratio", DEM_PTR(membrane.params.interrow_compression_ratio), 0, true, 1,
           true)
          .doc("latex bonds between rows while compressed: stiffness as a fraction of kn (their shear force scaled "
               "by the same factor each step); 0 = slack"),
      other("membrane", "interrow_shear_elastic", Kind::boolean, DEM_PTR(membrane.params.interrow_shear_elastic))
          .doc("latex bonds between rows while compressed: keep their shear spring elastic (the stored shear force "
               "kept, the full increment -ks v_s dt) instead of scaling the stored force by "
               "interrow_compression_ratio each step, which leaves no shear spring below a ratio of 1 (measured: "
               "penetration at 2.6-2.8 % strain at 1 MPa for ratios 0.1-0.6)"),
      real("membrane", "interrow_shear_ratio", DEM_PTR(membrane.params.interrow_shear_ratio), 0, false, 1, true)
          .doc("with interrow_shear_elastic: the compressed bonds' shear stiffness as a fraction of ks (a softer "
               "spring still holds a ball against the pressure pushing it into a surface void, with a "
               "displacement p A / (ratio ks))"),
      other("membrane", "interrow_shear_hoop_relief", Kind::boolean,
            DEM_PTR(membrane.params.interrow_shear_hoop_relief))
          .doc("latex bonds between rows: before every step take each row gap's mean hoop tension off their shear "
               "springs (which a widening ring loads and hoop relief, acting on the in-row bonds, leaves: it "
               "presses the sleeve on the sample); their local shear stiffness stays"),
      other("membrane", "self_contact", Kind::boolean, DEM_PTR(membrane.params.self_contact))
          .doc("contacts between the sleeve's own balls beyond their lattice neighbours (a fold lies on itself "
               "instead of passing through itself); false: no membrane-membrane contact (the paper's scheme)"),
      other("membrane", "meridional_relief", Kind::boolean, DEM_PTR(membrane.params.meridional_relief))
          .doc("latex bonds between rows: a gap whose mean axial tension exceeds hoop_force_fraction x p x its "
               "cross-section takes up its mean stretch in its rest spacing (at most 30 % above the initial pitch), "
               "as hoop relief does for the rings: the bulging sleeve's lengthened meridian would otherwise add its "
               "tension x curvature to sigma_3"),
      other("membrane", "vertical_pressure", Kind::boolean, DEM_PTR(membrane.params.vertical_pressure))
          .doc("apply the vertical pressure component F_z = p [A(z+) - A(z-)] (docs/model.md D8)"),
      choice("membrane", "area_convention", DEM_PTR(membrane.params.area_convention), kAreaNames)
          .doc("area for the pressure forces: \"inner\" (the sample surface: exactly p on the sample) or \"centre\" "
               "(through the ball centres, the paper's: p R_c / R0 on the sample, +2.7 % for the reference geometry; "
               "docs/model.md D2)"),
      choice("membrane", "shear_rotation", DEM_PTR(membrane.params.shear_rotation), kShearRotationNames)
          .doc("how a membrane bond's shear force follows the pair's turn each step: \"first_order\" (projection "
               "onto the new tangent plane plus the twist to first order; ~10 % less membrane work) or \"exact\" "
               "(the sample bonds' rotation). Error against exact: README \"Membrane bonds: first-order shear "
               "rotation\""),
      other("membrane", "load_overhang", Kind::boolean, DEM_PTR(membrane.params.load_overhang))
          .doc("docs/model.md D3 alternative: also press the rows wholly beyond the platens onto the platen skirts, "
               "as the cell pressure presses a sleeve onto the loading caps (false: unloaded, the reference; then the "
               "sleeve above the moving top platen can balloon and sample spheres squeeze out past the platen rim). "
               "Measured on the fig7 runs: 52-68 % fewer escape (docs/results.md)"),
      real("membrane", "penetration_depth_limit", DEM_PTR(membrane.params.penetration_depth_limit), 0, false, 2, true)
          .doc("the penetration monitor stops the run when a sample sphere's centre lies beyond a touching membrane "
               "ball's local sheet plane (on the sample side) by more than this fraction of the ball radius (a ball "
               "sunk past the spheres' centres into the sample; a sphere is judged by the ball over whose patch its "
               "centre lies; history.csv membrane_penetration_depth)"),
      other("membrane", "top_ring_follows_platen", Kind::boolean, DEM_PTR(membrane.params.top_ring_follows_platen))
          .doc("docs/model.md D10: the top O-ring moves with the top platen (false: fixed in space, the sleeve "
               "slides on the skirt)"),
      // [platens]
      real("platens", "kn", DEM_PTR(platens.kn), 0, false).sane(-kInf, 1e13).doc("platen normal stiffness [N/m]"),
      real("platens", "ks", DEM_PTR(platens.ks), 0, true).sane(-kInf, 1e13).doc("platen shear stiffness [N/m]"),
      real("platens", "friction", DEM_PTR(platens.friction), 0, true)
          .sane(-kInf, 100)
          .doc("platen friction coefficient (docs/model.md D16: 0.01, lubricated ends; 0 = the paper's smooth walls)"),
      other("platens", "seal", Kind::boolean, DEM_PTR(platens.seal))
          .doc("sample spheres cannot pass a platen face plane (cap sealed to the membrane; membrane balls still "
               "see the disc and its skirt; false: the bare disc, past whose rim sample spheres squeeze out when the "
               "unloaded sleeve balloons, docs/results.md)"),
      // [loading]
      real("loading", "confining_pressure", DEM_PTR(loading.confining_pressure), 0, false)
          .sane(-kInf, 1e9)
          .doc("p [Pa], membrane pressure and consolidation target"),
      integer("loading", "ramp_steps", Kind::count, DEM_PTR(loading.ramp_steps), 1)
          .doc("steps over which the top platen velocity ramps linearly to platen_velocity"),
      real("loading", "platen_velocity", DEM_PTR(loading.platen_velocity), 1e-6, true)
          .sane(-kInf, 10)
          .doc("the platens' closing speed during shear [m/s] (the top one's, downwards; shear_platens = \"both\": "
               "half of it each)"),
      real("loading", "target_axial_strain", DEM_PTR(loading.target_axial_strain), 0, false, 0.5, true)
          .doc("stop the shear at this axial strain"),
      integer("loading", "confine_ramp_steps", Kind::count, DEM_PTR(loading.confine_ramp_steps), 1)
          .doc("steps of the linear membrane-pressure ramp from consolidation_stress to confining_pressure"),
      integer("loading", "max_hold_steps", Kind::count, DEM_PTR(loading.max_hold_steps), 0)
          .doc("cap on the equilibrium hold after the ramp (0 = no hold)"),
      real("loading", "equilibrium_ratio", DEM_PTR(loading.equilibrium_ratio), 0, false, 1, true)
          .doc("the hold ends when mean unbalanced / mean contact force < this and |sigma_zz - p| < 1 % p"),
      choice("loading", "servo_platens", DEM_PTR(loading.servo_platens), kServoPlatensNames)
          .doc("docs/model.md D15: confinement servoes \"both\" platens, each on its own stress (symmetric), or "
               "\"top\" only"),
      choice("loading", "shear_platens", DEM_PTR(loading.shear_platens), kShearPlatensNames)
          .doc("the shear moves the \"top\" platen down at platen_velocity, the bottom one fixed (the paper), or "
               "\"both\" toward the middle at platen_velocity / 2 each (the same strain rate; the sample's "
               "mid-height stays put)"),
      // [numerics]
      real("numerics", "timestep_safety", DEM_PTR(numerics.timestep_safety), 0, false, 1, true)
          .sane(1e-3, kInf)
          .doc("dt = timestep_safety x the critical timestep estimate"),
      real("numerics", "density_scaling", DEM_PTR(numerics.density_scaling), 1, true)
          .sane(-kInf, 1e6)
          .doc("mass (density) scaling factor; 1 = none"),
      choice("numerics", "damping_frame", DEM_PTR(numerics.damping_frame), kDampingFrameNames)
          .doc("docs/model.md D13: local damping acts against the velocity relative to the axial field the platens "
               "impose (v_z - v_bot - (z - z_bot) (v_top - v_bot) / H), so it does not drag the spheres moving with "
               "the platen; \"affine_radial\": also against the radial field e_r (x, y) of the sleeve's mean radial "
               "strain rate e_r (Membrane::radial_strain_rate), so it does not drag a dilating sample inwards either; "
               "\"absolute\": PFC's"),
      integer("numerics", "check_every", Kind::count, DEM_PTR(numerics.check_every), 1, 100000000)
          .doc("steps between the health checks (engine and membrane monitors), the timestep control and the "
               "hold's equilibrium test; on their own interval, so that no output interval (history_every, "
               "snapshots) changes the trajectory"),
      integer("numerics", "threads", Kind::integer, DEM_PTR(numerics.threads), 0, 1024)
          .doc("worker threads, 0 = all cores (--threads overrides)"),
      // [output]
      integer("output", "history_every", Kind::count, DEM_PTR(output.history_every), 1)
          .doc("steps between history.csv rows"),
      real("output", "snapshot_every_strain", DEM_PTR(output.snapshot_every_strain), 0, true)
          .sane(-kInf, 0.5)
          .doc("axial strain between VTK snapshots; 0 = no snapshots"),
      real("output", "checkpoint_every_seconds", DEM_PTR(output.checkpoint_every_seconds), 0, true)
          .sane(-kInf, 1e7)
          .doc("wall-clock seconds between checkpoints (generation included); 0 = only at the end of each stage"),
      integer("output", "measurement_spheres", Kind::count, DEM_PTR(output.measurement_spheres), 0, 9)
          .doc("measurement spheres (docs/model.md §4.10) on the axis at mid-height and +-H/4 (1: mid only)"),
      real("output", "measurement_radius_ratio", DEM_PTR(output.measurement_radius_ratio), 0, false, 1, false)
          .doc("measurement sphere radius / sample radius (capped so a sphere stays between the platens)"),
  };
  return f;
}
#undef DEM_PTR

/// The sections in file order, with their one-line description.
struct Section {
  const char* name;
  const char* doc;
};
constexpr Section kSections[] = {
    {"sample", "the sphere sample (docs/model.md §2.2)"},
    {"bonds", "parallel bonds at every sample-sample contact after generation (docs/model.md §4.5)"},
    {"membrane", "the flexible bonded-particle membrane (docs/model.md §2.1, §4.11)"},
    {"platens", "the top and bottom platens (rigid walls with skirts)"},
    {"loading", "confinement and shear (docs/model.md §2.3)"},
    {"numerics", "time step, damping, health checks and threads"},
    {"output", "files in the output folder (--out DIR)"},
};

const std::vector<std::string>& sections() {
  static const std::vector<std::string> s = [] {
    std::vector<std::string> v;
    for (const Section& x : kSections) v.emplace_back(x.name);
    return v;
  }();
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
    case Kind::choice:
    case Kind::flag: {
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
    case Kind::choice:
    case Kind::flag: {
      const auto* t = n.as_string();
      if (!t) wrong_type();
      const auto it = std::find(f.names.begin(), f.names.end(), std::string_view(t->get()));
      if (it == f.names.end()) wrong_type();
      if (f.kind == Kind::flag) *static_cast<bool*>(p) = it != f.names.begin();
      else *static_cast<std::uint8_t*>(p) = static_cast<std::uint8_t>(it - f.names.begin());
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
    case Kind::flag: return "\"" + std::string(f.names[*static_cast<const bool*>(p) ? 1 : 0]) + "\"";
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
      case Kind::boolean:
      case Kind::flag: break;
    }
  }
  const auto& sm = s.sample;
  if (sm.d_min > sm.d_max) invalid("sample.d_min", fmt_real(sm.d_min), "<= sample.d_max (" + fmt_real(sm.d_max) + ")");
  if (!(sm.d_max < sm.diameter / 4))
    invalid("sample.d_max", fmt_real(sm.d_max), "< sample.diameter / 4 (" + fmt_real(sm.diameter / 4) + ")");
  if (!(sm.d_max < sm.height / 4))
    invalid("sample.d_max", fmt_real(sm.d_max), "< sample.height / 4 (" + fmt_real(sm.height / 4) + ")");
}

std::vector<std::string> inert_settings(const Scenario& s) {
  std::vector<std::string> out;
  if (!s.membrane.enabled) return out;
  const membrane::MembraneParams& m = s.membrane.params;
  const membrane::MembraneParams d;  // the defaults (the key table's)
  auto note = [&](bool set, const char* key, const std::string& value, const char* needs) {
    if (set) out.push_back("membrane." + std::string(key) + " = " + value + " has no effect unless " + needs);
  };
  auto yes = [](bool b) { return std::string(b ? "true" : "false"); };
  const char* latex = "membrane.interrow_bonds = \"latex\"";
  if (!m.latex_interrow) {
    note(m.interrow_compression_ratio != d.interrow_compression_ratio, "interrow_compression_ratio",
         fmt_real(m.interrow_compression_ratio), latex);
    note(m.interrow_shear_elastic != d.interrow_shear_elastic, "interrow_shear_elastic", yes(m.interrow_shear_elastic),
         latex);
    note(m.interrow_shear_hoop_relief != d.interrow_shear_hoop_relief, "interrow_shear_hoop_relief",
         yes(m.interrow_shear_hoop_relief), latex);
    note(m.meridional_relief != d.meridional_relief, "meridional_relief", yes(m.meridional_relief), latex);
  }
  if (!m.latex_interrow || !m.interrow_shear_elastic)
    note(m.interrow_shear_ratio != d.interrow_shear_ratio, "interrow_shear_ratio", fmt_real(m.interrow_shear_ratio),
         m.latex_interrow ? "membrane.interrow_shear_elastic = true"
                          : "membrane.interrow_bonds = \"latex\" and membrane.interrow_shear_elastic = true");
  if (m.hoop_trigger != membrane::MembraneParams::HoopTrigger::force)
    note(m.hoop_force_fraction != d.hoop_force_fraction, "hoop_force_fraction", fmt_real(m.hoop_force_fraction),
         "membrane.hoop_trigger = \"force\"");
  return out;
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
  const double r = 0.5 * m.diameter, d_nom = s.membrane.params.diameter_ratio * m.d_min;
  const double cols = std::ceil(2 * std::numbers::pi * (r + 0.5 * d_nom) / d_nom);
  if (!(cols <= 1e6))
    throw ConfigError("membrane.diameter_ratio = " + fmt_g(s.membrane.params.diameter_ratio) + " with sample.d_min = " +
                          fmt_g(m.d_min) + " and sample.diameter = " + fmt_g(m.diameter) + " gives " + fmt_g(cols) +
                          " membrane balls per ring; allowed: at most 1e6 (a larger membrane.diameter_ratio)",
                      "membrane.diameter_ratio");
  const double sn = dem::det::sin(std::numbers::pi / cols), d_m = 2 * r * sn / (1 - sn), r_c = r + 0.5 * d_m;
  const double chord = 2 * r_c * dem::det::sin(std::numbers::pi / (2.0 * cols));
  const double dz = std::sqrt(d_m * d_m - chord * chord);
  const double rows = std::ceil((1 + s.membrane.params.extension) * m.height / dz - 1e-9) + 1;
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
  d.cells = std::min(std::ceil(width / edge) * std::ceil(width / edge) *
                         std::ceil((1 + s.membrane.params.extension) * m.height / edge + 1),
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
  const bool stringy =
      f->kind == Kind::text || f->kind == Kind::choice || f->kind == Kind::flag || f->kind == Kind::path;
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

namespace dem::scenarios {
namespace {

/// A bound as the reference file writes it: the shorter of the fixed and the exponent form (1e-6,
/// 0.5, 1e3, 1024, 1e12), the fixed one on a tie.
std::string doc_number(double v) {
  char fixed[64], sci[64];
  const auto rf = std::to_chars(fixed, fixed + sizeof fixed, v, std::chars_format::fixed);
  const auto rs = std::to_chars(sci, sci + sizeof sci, v, std::chars_format::scientific);
  const std::string f(fixed, rf.ptr);
  std::string e(sci, rs.ptr);  // "1e+03" -> "1e3", "1e-06" -> "1e-6"
  const auto at = e.find('e');
  std::string exp = e.substr(at + 1);
  const bool neg = exp[0] == '-';
  exp = exp.substr(exp[0] == '-' || exp[0] == '+' ? 1 : 0);
  exp = exp.substr(std::min(exp.find_first_not_of('0'), exp.size() - 1));
  e = e.substr(0, at) + "e" + (neg ? "-" : "") + exp;
  return e.size() < f.size() ? e : f;
}

/// The key's own range for the reference file, from the table: the physical range, then the sanity
/// limits ("> 0, <= 10"); a closed physical lower bound and a sanity upper one make one interval
/// ("in [1e-6, 1]"). Empty for the keys without a numeric range.
std::string doc_range(const Field& f) {
  if (f.kind == Kind::count || f.kind == Kind::integer)
    return f.ihi == kIntMax ? "integer >= " + doc_number(static_cast<double>(f.ilo))
                            : "integer in [" + doc_number(static_cast<double>(f.ilo)) + ", " +
                                  doc_number(static_cast<double>(f.ihi)) + "]";
  if (f.kind != Kind::real) return {};
  const bool sane_lo = f.sane_lo > f.lo, sane_hi = f.sane_hi < f.hi;
  if (f.hi == kInf && f.lo_incl && sane_hi && !sane_lo)
    return "in [" + doc_number(f.lo) + ", " + doc_number(f.sane_hi) + "]";
  std::string t = f.hi == kInf ? std::string(f.lo_incl ? ">= " : "> ") + doc_number(f.lo)
                               : std::string("in ") + (f.lo_incl ? "[" : "(") + doc_number(f.lo) + ", " +
                                     doc_number(f.hi) + (f.hi_incl ? "]" : ")");
  if (sane_lo && sane_hi) t += ", in [" + doc_number(f.sane_lo) + ", " + doc_number(f.sane_hi) + "]";
  else if (sane_lo) t += ", >= " + doc_number(f.sane_lo);
  else if (sane_hi) t += ", <= " + doc_number(f.sane_hi);
  return t;
}

constexpr std::size_t kCommentColumn = 32;  ///< where a key's comment starts
constexpr std::size_t kLineWidth = 130;     ///< the wrap width (characters)

std::size_t utf8_width(std::string_view s) {  // UTF-8 characters
  return static_cast<std::size_t>(std::count_if(s.begin(), s.end(), [](char c) { return (c & 0xC0) != 0x80; }));
}

/// `head` (a key = value or a [section]) padded to kCommentColumn, then "# " and `comment`, wrapped at
/// kLineWidth onto lines that start "#   "; `range` ends the comment ("; " + range), not broken.
std::string commented_line(const std::string& head, std::string comment, const std::string& range = {}) {
  constexpr char kKeep = '\x01';  // a space the wrap does not break at
  if (!range.empty()) {
    std::string r = (comment.empty() ? "" : "; ") + range;
    std::replace(r.begin(), r.end(), ' ', kKeep);
    comment += r;
  }
  std::string out = head;
  if (comment.empty()) return out + "\n";
  out += std::string(utf8_width(head) + 2 <= kCommentColumn ? kCommentColumn - utf8_width(head) : 2, ' ') + "#";
  std::size_t col = utf8_width(out);
  bool first = true;
  for (std::size_t i = 0; i < comment.size();) {
    const std::size_t j = std::min(comment.find(' ', i), comment.size());
    const std::string_view word = std::string_view(comment).substr(i, j - i);
    if (!first && col + 1 + utf8_width(word) > kLineWidth) {
      out += "\n#  ";
      col = 3;
    }
    out += " ";
    for (const char c : word) out += c == kKeep ? ' ' : c;
    col += 1 + utf8_width(word);
    first = false;
    i = j + 1;
  }
  return out + "\n";
}

constexpr const char* kReferenceHeader =
    "# TriaxDEM reference scenario: every key, with its default, unit, meaning and allowed range.\n"
    "# Generated from the key table (scenarios/config.cpp) by `triax keys`; its values are exactly the built-in\n"
    "# defaults, i.e. the paper's bonded 1 MPa test (docs/model.md §2 and §5.1). A unit test checks that this\n"
    "# file is the generated text.\n"
    "#\n"
    "# Rules: TOML, SI units, compression positive. Every key is optional: a missing key keeps the value\n"
    "# below, so an empty file is this scenario. Unknown sections or keys are errors (the nearest valid key\n"
    "# is suggested). A real-valued key also accepts an integer (kn = 10000000); an integer-valued key does\n"
    "# not accept a float; NaN, inf and denormal numbers are rejected, and every size, stiffness, pressure and\n"
    "# speed has a sanity limit against absurd magnitudes (below). triax check also checks what the keys imply\n"
    "# (the number of spheres, the membrane's ball count, the memory) and prints it. Any key can be overridden\n"
    "# on the command line:\n"
    "#   triax run scenario.toml --set loading.confining_pressure=4e6 --set bonds.enabled=false\n";

}  // namespace

std::string reference_toml() {
  const Scenario defaults;
  std::string out = std::string(kReferenceHeader) + "\n";
  std::string section;
  for (const Field& f : fields()) {
    if (section != f.section) {
      section = f.section;
      const auto* sec =
          std::find_if(std::begin(kSections), std::end(kSections), [&](const Section& x) { return section == x.name; });
      std::string header("[");
      header.append(section).append("]");
      out += '\n';
      out += commented_line(header, sec != std::end(kSections) ? sec->doc : "");
    }
    // (appended, not "[" + section + "]" or key + " = " + ...: GCC 12's -Wrestrict false positive at -O3,
    // PR 105329)
    std::string assignment(f.key);
    assignment.append(" = ").append(value_text(defaults, f));
    out += commented_line(assignment, f.help, doc_range(f));
  }
  return out;
}

}  // namespace dem::scenarios
