// Measures of a triaxial sample's state for the outputs (issue 15): the profile of the sample over its
// height, the shear-band detector and the bulge profile. Pure functions of the current state; they
// never change it.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>
#include "dem/core/bond_store.hpp"
#include "dem/core/simulation.hpp"
#include "dem/membrane/membrane.hpp"

namespace dem::scenarios {

/// One slice (a tenth of the height by default) of the sample between the platens.
struct SliceStats {
  double z_lo = 0, z_hi = 0;    ///< [m]
  double solid_fraction = 0;    ///< sphere volume inside the slice / (slice height x cross-section)
  double coordination = 0;      ///< sample-sample contacts per sphere (centre in the slice)
  double bonds_per_sphere = 0;  ///< intact parallel bonds per sphere (centre in the slice)
  std::size_t n_spheres = 0;    ///< sphere centres in the slice
};

/// The sample's profile over its height in `n_slices` equal slices between the platen faces z_bot,
/// z_top: solid fraction (the exact volume of each sphere between the slice's planes over
/// `area` x the slice height; area: the mean cross-section, e.g. the membrane's inner V / H),
/// coordination and bonds per sphere. Spheres: particles of `group`.
std::vector<SliceStats> sample_profile(const core::Simulation& sim, const core::BondStore* bonds, std::uint8_t group,
                                       double z_bot, double z_top, double area, std::size_t n_slices = 10);

/// The ends against the interior (the homogeneity target): largest |solid fraction - interior
/// mean| and |bonds per sphere / interior mean - 1| over all slices; interior = slices 2 .. n - 3.
struct ProfileSpread {
  double max_solid_fraction_dev = 0, max_bonds_rel_dev = 0, max_coordination_rel_dev = 0;
  double interior_solid_fraction = 0, interior_bonds_per_sphere = 0, interior_coordination = 0;
};
ProfileSpread profile_spread(const std::vector<SliceStats>& p);

/// A shear band found in a per-sphere scalar field w (the rotation accumulated since the start of
/// shear): among planes of every dip (0 .. 85 deg, 5 deg steps; optionally refined) and dip direction (0 .. 355 deg),
/// the slab of thickness `thickness` whose spheres have the highest mean weight, against the mean over all spheres (the
/// contrast). A dominant band has a contrast well above 1 and a steep dip; a barrel's highest slab is near horizontal
/// or its contrast near 1.
///
/// Options (BandOptions): the weight is w itself (top_share = 0) or the sphere's rank (top_share > 0: 1
/// for the top_share most rotated interior spheres, 0 for the others). Rank weights find where the many
/// rotating spheres are; w itself lets a few fast rollers win (measured on the full-size 1 MPa run: a
/// thin vertical slab at the sleeve, 5 % of the spheres, contrast 5, beside an inclined zone holding 77 %
/// of the top fifth). Only whole windows of the slab's thickness count: a part-window at the end of the
/// projections is a thinner slab, and ranked, one holding 5 % of the spheres at a platen reached the
/// ceiling contrast 1 / top_share = 5 (measured at CI size). With through_axis only slabs whose
/// mid-plane crosses the axis between 0.1 and 0.9 H count: whole cross-sections of the sample, not a
/// sliver along the sleeve; an end failure still crosses the axis near 0.1-0.2 H and is found there.
struct BandResult {
  bool found = false;
  double dip_deg = 0;  ///< angle of the band's plane from the horizontal
  double dip_direction_deg = 0;
  double z_axis = 0;           ///< where the band's mid-plane crosses the axis, (z - z_bot) / H
  double contrast = 0;         ///< mean weight inside / mean weight overall
  double share = 0;            ///< sum of the weights inside / their sum overall
  double rotation_share = 0;   ///< sum of w inside / sum of w overall (w itself, whatever the weights)
  double fraction_inside = 0;  ///< share of the spheres inside
  double thickness = 0;        ///< [m], the best slab's
  double significance = 0;     ///< its excess weight in standard errors (any score)
};
/// How a slab is scored. `contrast`: its mean weight against the mean overall, at one thickness.
/// `significance`: its excess weight over what its spheres would hold at the overall mean, in standard
/// errors, (sum_in - n_in mean) / sqrt(n_in var), the matched filter, tried at every thickness of the
/// scan. A slab thicker than the band scores best by contrast where it leans flatter than the band (it
/// keeps most of the band and holds fewer spheres of the background): measured on constructed bands
/// 6-15 mm thick in the reference cylinder, a 15 mm slab finds a 6 mm band at 30/45/60 deg at
/// 15/35/50 deg. The matched filter's best slab matches the band's thickness and finds its dip on the
/// 5 deg grid (test_analysis).
enum class BandScore { contrast, significance };
struct BandOptions {
  double top_share = 0;       ///< 0: weights w; > 0: rank weights, 1 for this share of the highest w
  bool through_axis = false;  ///< only slabs whose mid-plane crosses the axis within 0.1 .. 0.9 H
  BandScore score = BandScore::contrast;
  std::vector<double> thickness_factors;  ///< slab thicknesses tried, as multiples of `thickness` (empty: 1)
  bool refine = false;  ///< then 1 deg in dip and 2 deg in direction within 4 / 8 deg of the 5 deg grid's best
};
/// Spheres within `exclude` of a platen or beyond `r_max` from the axis are left out (the boundary layers).
BandResult detect_band(const core::Simulation& sim, std::uint8_t group, const std::vector<double>& w, double z_bot,
                       double z_top, double thickness, double exclude, double r_max, BandOptions opt = {});

/// The membrane's rows between the platens: row-centre z (relative, (z - z_bot) / H) and row radius
/// (mean distance of the ball centres from the row's centroid) [m].
struct BulgeProfile {
  std::vector<double> z_rel, radius;
  double index = 0;  ///< max radius in the middle third / mean radius of the rows 5-20 % of H from either platen
  /// max radius in the middle third / the wider end's mean radius (rows 5-20 % of H from the one platen,
  /// or from the other): above 1 only when the middle is wider than both ends. `index` also passes 1 when
  /// one half bulges and the other end narrows (a cone), which is not a barrel.
  double barrel_index = 0;
  std::array<double, 10> tenths{};  ///< mean row radius per tenth of the height / the end mean (0 if empty)
};
BulgeProfile bulge_profile(const membrane::Membrane& mem, const core::Simulation& sim, double z_bot, double z_top);
/// The measures of BulgeProfile from the rows' relative heights and radii (bulge_profile's arithmetic).
void bulge_measures(BulgeProfile& b);

/// The accumulated rotation vectors by stable id (3 per particle), the reference for rotation_since.
std::vector<double> rotation_by_id(const core::ParticleStore& ps);
/// Per-particle rotation since a reference, |rot - rot0| (store order; rot0 from rotation_by_id).
std::vector<double> rotation_since(const core::ParticleStore& ps, const std::vector<double>& rot0);

}  // namespace dem::scenarios
