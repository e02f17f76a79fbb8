// SoA contact storage: the half pair list (CSR by particle) and the ball-wall contact list, each with
// the contact law's per-contact constants and its history (shear force; rolling torque with rolling
// resistance). History is carried across rebuilds by a merge keyed on stable particle ids.
#pragma once
#include <array>
#include <cstdint>
#include <vector>
#include "dem/core/particle_store.hpp"
#include "dem/kernels/contact_forces.hpp"
#include "dem/kernels/gather.hpp"
#include "dem/kernels/wall_forces.hpp"

namespace dem::core {

// clang-format off
/// The per-entry Real arrays of the pair list, declared once: X(name, meaning). The members, resize,
/// the kernel view (PairView has members of the same names) and the checkpoint come from it.
#define DEM_PAIR_REAL_FIELDS(X) \
  X(fs_x, "history: elastic shear force on j [N]") \
  X(fs_y, "") \
  X(fs_z, "") \
  X(n_x, "history: contact normal of the previous step") \
  X(n_y, "") \
  X(n_z, "") \
  X(f_x, "total force on j [N]") \
  X(f_y, "") \
  X(f_z, "") \
  X(ti_x, "moment on i [N m]") \
  X(ti_y, "") \
  X(ti_z, "") \
  X(tj_x, "moment on j [N m]") \
  X(tj_y, "") \
  X(tj_z, "") \
  X(overlap, "U_n [m] (< 0: not touching)") \
  X(e_elastic, "spring energy [J]") \
  X(e_slip, "friction dissipation of the step [J]") \
  X(e_visc, "dashpot dissipation of the step [J]")
/// The same for the wall contact list (WallContactView has members of the same names).
#define DEM_WALL_CONTACT_REAL_FIELDS(X) \
  X(fs_x, "history: elastic shear force on the ball [N]") \
  X(fs_y, "") \
  X(fs_z, "") \
  X(n_x, "history: contact normal of the previous step") \
  X(n_y, "") \
  X(n_z, "") \
  X(f_x, "force on the ball [N]") \
  X(f_y, "") \
  X(f_z, "") \
  X(t_x, "moment on the ball [N m]") \
  X(t_y, "") \
  X(t_z, "") \
  X(overlap, "U_n [m] (< 0: not touching)") \
  X(e_elastic, "spring energy [J]") \
  X(e_slip, "friction dissipation of the step [J]") \
  X(e_visc, "dashpot dissipation of the step [J]")
// clang-format on

/// Half pair list: pairs (i, j), i < j (store indices), sorted by (i, j), within skin distance.
struct PairList {
  std::vector<Index> i, j;
  std::vector<Index> row, tr_row, tr_idx;  // CSR by first body; transposed CSR by second body
  /// The contact law's per-pair constants, column q = constant q of ContactLaw::Constants (the
  /// law's columns sized, the others empty); set at rebuild (Simulation::set_pair_constants).
  std::array<std::vector<Real>, kernels::kMaxContactConstants> constants;
#define DEM_X(name, doc) std::vector<Real> name;
  DEM_PAIR_REAL_FIELDS(DEM_X)
#undef DEM_X
  std::vector<Real> mr_x, mr_y, mr_z;  // history: rolling spring torque on the second body (rolling only)
  /// Calls f(name, array) for every DEM_PAIR_REAL_FIELDS array, in declaration order.
  template <class Self, class F> static void for_each_real_field(Self& s, F&& f) {
#define DEM_X(name, doc) f(#name, s.name);
    DEM_PAIR_REAL_FIELDS(DEM_X)
#undef DEM_X
  }

  std::size_t size() const noexcept { return i.size(); }
  /// n_pairs zeroed entries with `n_constants` constant columns and, if has_rolling, rolling history.
  void resize(std::size_t n_pairs, std::size_t n_constants, bool has_rolling);
  kernels::PairView view();
  kernels::ConstantColumns constant_columns() const;
  kernels::MutableConstantColumns constant_columns();
  kernels::PairAdjacency adjacency() const { return {row.data(), tr_row.data(), tr_idx.data()}; }
  kernels::PairForces forces() const {
    return {f_x.data(),  f_y.data(),  f_z.data(),  ti_x.data(), ti_y.data(),
            ti_z.data(), tj_x.data(), tj_y.data(), tj_z.data()};
  }
};

/// Ball-wall candidate contacts, sorted by (particle, wall), CSR by particle.
struct WallContactList {
  std::vector<Index> p, w, row;
  std::array<std::vector<Real>, kernels::kMaxContactConstants> constants;  // as PairList::constants
#define DEM_X(name, doc) std::vector<Real> name;
  DEM_WALL_CONTACT_REAL_FIELDS(DEM_X)
#undef DEM_X
  std::vector<Real> mr_x, mr_y, mr_z;  // history: rolling spring torque on the ball (rolling only)
  /// Calls f(name, array) for every DEM_WALL_CONTACT_REAL_FIELDS array, in declaration order.
  template <class Self, class F> static void for_each_real_field(Self& s, F&& f) {
#define DEM_X(name, doc) f(#name, s.name);
    DEM_WALL_CONTACT_REAL_FIELDS(DEM_X)
#undef DEM_X
  }

  std::size_t size() const noexcept { return p.size(); }
  void resize(std::size_t n, std::size_t n_constants, bool has_rolling);
  kernels::WallContactView view();
  kernels::ConstantColumns constant_columns() const;
  kernels::MutableConstantColumns constant_columns();
  kernels::WallAdjacency adjacency() const {
    return {row.data(), f_x.data(), f_y.data(), f_z.data(), t_x.data(), t_y.data(), t_z.data()};
  }
};

/// History of one contact, keyed by stable ids (for the merge across rebuilds).
struct HistoryRecord {
  std::uint64_t key;  // (id_a << 32) | id_b with id_a < id_b (pairs) or (id << 32) | wall (walls)
  bool b_is_second;   // pairs: true if id_b was the pair's second body (force orientation)
  Real fs_x, fs_y, fs_z, n_x, n_y, n_z;
  Real mr_x, mr_y, mr_z;  // rolling torque (0 without rolling resistance)
  /// Checkpoint fields (archive.hpp).
  template <class V> void fields(V& v) {
    v("key", key), v("b_is_second", b_is_second), v("fs_x", fs_x), v("fs_y", fs_y), v("fs_z", fs_z);
    v("n_x", n_x), v("n_y", n_y), v("n_z", n_z), v("mr_x", mr_x), v("mr_y", mr_y), v("mr_z", mr_z);
  }
};

}  // namespace dem::core
