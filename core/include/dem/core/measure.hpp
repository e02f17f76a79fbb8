// Measurement spheres (docs/model.md §4.10): stress tensor in the PFC 3.1 particle form and the
// Love-Weber contact form, porosity with exact lens volumes, coordination numbers.
//
// Conventions found in the engine (kernels/contact_forces.hpp, wall_forces.hpp, bond_forces.hpp):
//  * PairList: i < j, normal n from i to j, f_x.. is the force ON j (i receives -f); the contact
//    point is x_c = x_i + (R_i - U_n/2) n. Active iff overlap >= 0 (the kernel's own test).
//  * WallContactList: n points from the wall to the ball centre, f_x.. is the force ON the ball;
//    x_c = x_ball - (R - U_n/2) n.
//  * BondStore: A = id_a, B = id_b, n from A to B, f_x.. is the force ON B; same contact point.
// Geometry of each contact (normal, overlap) is taken from the last force evaluation, i.e. from the
// same configuration as the forces; positions are only used for the inside tests and porosity.
// Compression is positive everywhere.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>
#include "dem/core/bond_store.hpp"
#include "dem/core/simulation.hpp"

namespace dem::core {

struct MeasureSphere {
  std::array<Real, 3> centre;
  Real radius;
};

struct MeasureResult {
  /// PFC 3.1 particle form with the (1-n)/ΣV_p correction, compression positive, symmetrised, row-major.
  std::array<Real, 9> stress_pfc{};
  /// Love-Weber contact form over contacts whose contact point is inside, compression positive, symmetrised.
  std::array<Real, 9> stress_love{};
  /// Eigenvalues of stress_pfc, descending (sigma1 >= sigma2 >= sigma3), compression positive.
  std::array<Real, 3> principal{};
  /// n = 1 - V_mat / V_sphere: exact lens volumes for balls cut by the boundary, minus the overlap lens
  /// volumes of sample-sample contacts whose contact point is inside.
  Real porosity = 0;
  /// Mean active contacts per sample ball with centre inside (ball-ball, ball-wall, bonds; a touching
  /// parallel-bonded pair counts once).
  Real coordination = 0;
  /// As coordination, without contacts to balls of other groups and without rattlers (< 2 such contacts).
  Real coordination_mechanical = 0;
  /// Sample balls with centre inside; distinct contacts with contact point inside (the Love set).
  std::size_t n_balls = 0, n_contacts = 0;
};

/// Measures sphere `s` over particles of group `sample_group` whose centres are inside (PFC form,
/// porosity, coordination) and over contacts whose contact point is inside and that involve at least
/// one sample ball (Love form). Contact forces: sim.pairs() (touching pairs, overlap >= 0),
/// sim.wall_contacts() (touching), and, if `bonds` is non-null, intact bonds plus broken contact bonds
/// that still touch (the bond list owns those pairs). Balls of other groups (membrane, group 1) are
/// contact partners only. Valid after at least one Simulation::step(). Deterministic serial pass in
/// store order, O(N + contacts + bonds log(contacts per ball)).
MeasureResult measure(const Simulation& sim, const BondStore* bonds, const MeasureSphere& s,
                      std::uint8_t sample_group = 0);

/// One force-carrying contact as the stress averages see it (the conventions above): ball-ball (a
/// pair or a bond: `wall` false, n from a to b, f the force on b) or ball-wall (`wall` true, a = b =
/// the ball, n from the wall to the ball, f the force on the ball). u: overlap [m]. `counts`: false for a
/// parallel bond whose pair also touches (a touching pair counts once in coordination numbers).
/// `lens`: the overlap is material overlap (contacts, not a parallel bond's cement).
struct ContactForceView {
  bool wall;
  Index a, b;
  std::array<Real, 3> n, f;
  Real u;
  bool counts, lens;
};
/// Every force-carrying contact in store order: touching pairs (overlap >= 0, the kernel's activity
/// test), touching wall contacts, and, if `bonds` is non-null, intact bonds plus broken contact bonds
/// that still touch (the bond list owns those pairs). Deterministic, serial.
void for_each_contact_force(const Simulation& sim, const BondStore* bonds,
                            const std::function<void(const ContactForceView&)>& fn);

/// The mean stress of horizontal slabs of a sample: volumes.size() equal slabs between z_bot and
/// z_top, each sigma = -(1 / V_slab) sum over the balls of `group` whose centre lies in the slab of sum
/// over their contacts (x_c - x_p) (x) F^{c->p}, symmetrised, compression positive (the particle form
/// over the slab's volume; volumes[k]: slab k's volume, e.g. the membrane's inner volume between its
/// faces, Membrane::volume_between).
/// Its horizontal mean (sxx + syy) / 2 is the confining stress the slab carries: a slab's equilibrium
/// ties it to the membrane's pressure plus the first moment of the shear tractions on its faces.
struct SlabStress {
  Real z_lo = 0, z_hi = 0;          ///< [m]
  std::array<Real, 9> stress{};     ///< row-major, symmetrised [Pa]
  std::array<Real, 3> principal{};  ///< eigenvalues, descending [Pa]
  std::size_t n_balls = 0;          ///< ball centres in the slab
};
std::vector<SlabStress> slab_stress(const Simulation& sim, const BondStore* bonds, std::uint8_t group, Real z_bot,
                                    Real z_top, const std::vector<Real>& volumes);

/// Symmetric 3x3 eigenvalues (cyclic Jacobi, deterministic), descending. `m` is row-major; its
/// symmetric part (m + m^T)/2 is used.
std::array<Real, 3> symmetric_eigenvalues(const std::array<Real, 9>& m);

/// Volume of the intersection of spheres of radii r1, r2 whose centres are d apart (lens formula;
/// the smaller sphere if one contains the other, 0 if disjoint).
Real sphere_intersection_volume(Real r1, Real r2, Real d);

}  // namespace dem::core
