// The membrane's parameters (docs/model.md §2.1, §4.11), apart from the engine so that the scenario
// files (scenarios/config.hpp) can hold them: the scenario's [membrane] keys point into a
// MembraneParams, so its defaults are the product's reference values, declared here only.
#pragma once
#include <cstdint>
#include "dem/kernels/simd.hpp"

namespace dem::membrane {

enum class AreaConvention : std::uint8_t {
  centre,  ///< polygon through the ball centres (the paper's)
  inner,   ///< polygon offset inward by the ball radius (the sample surface): exact p on the sample
};

/// The membrane bonds' shear-force rotation (RingBonds::ShearRotation, documented there).
enum class ShearRotation : std::uint8_t { exact, first_order };

/// Membrane settings, SI (docs/model.md §2.1; the defaults are the project's reference values, those
/// of scenarios/reference.toml, but k_n, k_s: the scenario's stiffness rule sets them).
struct MembraneParams {
  Real diameter_ratio = 2.0 / 3.0;  ///< d_m / d_min of the sample
  Real extension = 0.2;             ///< membrane length beyond the platens, fraction of H, in total (D4)
  Real k_n = 1e6, k_s = 1e6;        ///< ball stiffness [N/m] (series rule per contact)
  Real density = 1000;              ///< [kg/m^3]
  Real friction = 0;                ///< membrane-sample and membrane-platen friction
  Real bond_strength = 1e100;       ///< contact-bond normal and shear strength [N]
  /// Normal stiffness of a stretched membrane bond / k_n, in (0, 1]: 1 = linear contact bond; < 1 =
  /// the paper's Fig. 4b model ("high compressive stiffness and low tensile stiffness").
  Real tension_ratio = 1;
  /// The membrane bonds' shear-force rotation (RingBonds::ShearRotation): first_order (default,
  /// ~10 % less membrane work per step; README "Membrane bonds: first-order shear rotation" has the
  /// speed against the error) or exact (BondStore's rotate_shear).
  ShearRotation shear_rotation = ShearRotation::first_order;
  bool vertical_pressure = true;                           ///< D8: apply F_z = p [A(z+) - A(z-)]
  AreaConvention area_convention = AreaConvention::inner;  ///< D2 (both are always reported)
  bool tributary_split = false;        ///< D11: split a row's force by tributary length, not equally
  bool hoop_relief = true;             ///< grow a row's radii when its mean extension exceeds the threshold
  Real hoop_threshold = 0.01;          ///< fraction of the row's mean radius
  Real hoop_growth = 0.005;            ///< relative radius increment per event
  int hoop_interval = 100;             ///< at most one event per row per this many steps
  bool hoop_shrink = true;             ///< D7: shrink a row when its mean gap is below -hoop_shrink_threshold
  Real hoop_shrink_threshold = 0.001;  ///< D7 shrink trigger, fraction of the row's mean radius
  Real hoop_shrink_step = 0.001;       ///< D7 relative radius decrement per shrink event
  /// What hoop relief changes (docs/model.md D14). radius: the paper's scheme, every radius of the row
  /// grows by hoop_growth (the balls' contact radius with the sample too, and with it the bonds
  /// between rows: the sleeve lengthens where it bulges). rest_length: only the row's bond radii
  /// (RingBonds::bond_r), by half the row's mean gap, so the in-row bonds become stress-free; the
  /// balls' contact radius and mass stay.
  enum class ReliefMode : std::uint8_t { radius, rest_length };
  ReliefMode hoop_relief_mode = ReliefMode::rest_length;
  /// When a row is relieved. gap: the paper's trigger, mean gap > hoop_threshold x the mean radius
  /// (shrink: < -hoop_shrink_threshold x it). force: the row's hoop force K_n |gap| exceeds
  /// hoop_force_fraction x f_h / (2 pi), f_h the row's pressure force, i.e. the inward pull of the
  /// hoop tension on a ball exceeds hoop_force_fraction of its pressure force: the hoop tension's
  /// share of sigma_3 stays below hoop_force_fraction at any pressure, stiffness and size.
  enum class HoopTrigger : std::uint8_t { gap, force };
  HoopTrigger hoop_trigger = HoopTrigger::force;
  Real hoop_force_fraction = 0.005;
  /// D14: latex bonds between rows (RingBonds::latex_interrow: at rest at the initial row pitch
  /// whatever the ring radius, interrow_compression_ratio of their stiffness in compression, 0 =
  /// slack); false: the paper's linear contact bonds. The default sleeve (issue 15, measured at 1-12
  /// MPa in docs/membrane_fidelity.md): latex, 0.1 k_n in compression with an elastic shear spring
  /// of 0.1 k_s, and the shear springs' hoop tension relieved.
  bool latex_interrow = true;
  Real interrow_compression_ratio = 0.1;
  bool interrow_shear_elastic = true;  ///< RingBonds::interrow_shear_elastic
  Real interrow_shear_ratio = 0.1;     ///< RingBonds::interrow_shear_ratio
  /// Latex bonds between rows: before every force evaluation each row gap's mean hoop tension in
  /// their shear springs is taken off (Membrane::relieve_interrow_shear_hoop), as hoop relief takes
  /// the in-row bonds' off; the local shear stiffness stays. false: the shear springs keep it.
  bool interrow_shear_hoop_relief = true;
  bool meridional_relief = true;        ///< latex bonds: a gap's rest spacing takes up its mean axial stretch
  bool top_ring_follows_platen = true;  ///< D10: top O-ring moves with the top platen
  /// Contacts between the sleeve's own balls beyond their lattice neighbours (the ring kernel's bonded
  /// pairs stay excluded from the pair list): a wrinkle or fold then lies on itself, frictionless at
  /// the membrane's friction, instead of passing through itself. false (the paper's scheme and the
  /// default): no membrane-membrane pair at all.
  bool self_contact = false;
  bool has_skirts = true;  ///< platen skirts (outer cylinders moving with the platens)
  /// D3 alternative: also press the rows wholly beyond the platen faces (but the end rings, over
  /// their whole band 0.5 (|z_{k+1} - z_k| + |z_k - z_{k-1}|)) onto the skirts, as the cell pressure
  /// presses a sleeve onto the loading caps. Off (the reference): those rows are unloaded, and the
  /// sleeve above the moving top platen can balloon, letting sample spheres squeeze out past the
  /// platen rim (docs/results.md). Needs has_skirts.
  bool load_overhang = false;
  Real skirt_length = 0;  ///< [m]; 0 = membrane overhang + 20 % of H (travel)
  /// The penetration monitor's depth limit (a sample sphere centre beyond a membrane ball's local
  /// sheet plane, on the sample side of the sleeve), as a fraction of the ball radius.
  Real penetration_depth_limit = 0.1;
  bool operator==(const MembraneParams&) const = default;
  /// Checkpoint fields (core/archive.hpp): a new member needs its line here.
  template <class V> void fields(V& v) {
    v("diameter_ratio", diameter_ratio), v("extension", extension), v("k_n", k_n), v("k_s", k_s);
    v("density", density), v("friction", friction), v("bond_strength", bond_strength);
    v("tension_ratio", tension_ratio), v("shear_rotation:ShearRotation", shear_rotation);
    v("vertical_pressure", vertical_pressure), v("area_convention:AreaConvention", area_convention);
    v("tributary_split", tributary_split), v("hoop_relief", hoop_relief), v("hoop_threshold", hoop_threshold);
    v("hoop_growth", hoop_growth), v("hoop_interval", hoop_interval), v("hoop_shrink", hoop_shrink);
    v("hoop_shrink_threshold", hoop_shrink_threshold), v("hoop_shrink_step", hoop_shrink_step);
    v("hoop_relief_mode:ReliefMode", hoop_relief_mode), v("hoop_trigger:HoopTrigger", hoop_trigger);
    v("hoop_force_fraction", hoop_force_fraction), v("latex_interrow", latex_interrow);
    v("interrow_compression_ratio", interrow_compression_ratio), v("meridional_relief", meridional_relief);
    v("interrow_shear_elastic", interrow_shear_elastic), v("interrow_shear_ratio", interrow_shear_ratio);
    v("interrow_shear_hoop_relief", interrow_shear_hoop_relief);
    v("top_ring_follows_platen", top_ring_follows_platen), v("has_skirts", has_skirts);
    v("load_overhang", load_overhang), v("skirt_length", skirt_length);
    v("penetration_depth_limit", penetration_depth_limit), v("self_contact", self_contact);
  }
};

/// The engine's defaults before issue 17 (when the reference values were the scenario's only) for the
/// members whose default changed: centre areas, the gap-triggered radius relief, no shrink (and its
/// thresholds then), no meridional relief, and the paper's linear bonds between rows (the latex sleeve
/// became the default in issue 15: docs/membrane_fidelity.md). Tests and benchmarks built on them start from these, and
/// a checkpoint written before one of these members existed restores it as this (how it ran).
inline MembraneParams legacy_defaults() {
  MembraneParams p;
  p.area_convention = AreaConvention::centre;
  p.hoop_shrink = false, p.hoop_shrink_threshold = 0.01, p.hoop_shrink_step = 0.005;
  p.hoop_relief_mode = MembraneParams::ReliefMode::radius;
  p.hoop_trigger = MembraneParams::HoopTrigger::gap;
  p.meridional_relief = false;
  p.latex_interrow = false, p.interrow_compression_ratio = 0, p.interrow_shear_elastic = false;
  p.interrow_shear_ratio = 1, p.interrow_shear_hoop_relief = false;
  return p;
}

}  // namespace dem::membrane
