// Per-particle sum of per-pair and per-wall-contact forces in a fixed order (no atomics).
#pragma once
#include "dem/kernels/exec.hpp"
#include "dem/kernels/simd.hpp"

namespace dem::kernels {

/// CSR adjacency of the half pair list: pairs [row[i], row[i+1]) have i as first body; the
/// transposed index tr_idx[tr_row[j] .. tr_row[j+1]) lists (ascending) the pairs with j second.
struct PairAdjacency {
  const Index *row, *tr_row, *tr_idx;
};
struct PairForces {
  const Real *f_x, *f_y, *f_z, *ti_x, *ti_y, *ti_z, *tj_x, *tj_y, *tj_z;
};
struct WallAdjacency {
  const Index* row;  // wall-contact entries [row[i], row[i+1]) belong to particle i
  const Real *f_x, *f_y, *f_z, *t_x, *t_y, *t_z;
};
/// Resultant outputs and the constant per-particle additions (gravity force m g, applied force).
struct ResultantView {
  Real *fx, *fy, *fz, *tx, *ty, *tz;
  const Real* mass;          // for gravity
  const Real *ax, *ay, *az;  // applied external force [N] (nullptr if the scene has none)
  const Real *atx = nullptr, *aty = nullptr, *atz = nullptr;  // applied moment [N m] (may be null)
  Real gx = 0, gy = 0, gz = 0;
};

/// Sums, for particles [r.begin, r.end): m g + applied + sum over pairs (as i: -F, as j: +F) +
/// wall contacts. Order per particle is fixed: own CSR row, transposed row, walls. Thread-safe
/// for disjoint ranges.
template <bool Rotation> inline void gather_forces(BlockRange r, const PairAdjacency& a, const PairForces& pf,
                                                   const WallAdjacency& wa, const ResultantView& out) noexcept {
  for (std::size_t i = r.begin; i < r.end; ++i) {
    Real fx = out.mass[i] * out.gx, fy = out.mass[i] * out.gy, fz = out.mass[i] * out.gz;
    if (out.ax) fx += out.ax[i], fy += out.ay[i], fz += out.az[i];
    Real tx = 0, ty = 0, tz = 0;
    if constexpr (Rotation)
      if (out.atx) tx = out.atx[i], ty = out.aty[i], tz = out.atz[i];
    for (Index c = a.row[i]; c < a.row[i + 1]; ++c) {
      fx -= pf.f_x[c], fy -= pf.f_y[c], fz -= pf.f_z[c];
      if constexpr (Rotation) tx += pf.ti_x[c], ty += pf.ti_y[c], tz += pf.ti_z[c];
    }
    for (Index k = a.tr_row[i]; k < a.tr_row[i + 1]; ++k) {
      const Index c = a.tr_idx[k];
      fx += pf.f_x[c], fy += pf.f_y[c], fz += pf.f_z[c];
      if constexpr (Rotation) tx += pf.tj_x[c], ty += pf.tj_y[c], tz += pf.tj_z[c];
    }
    for (Index c = wa.row[i]; c < wa.row[i + 1]; ++c) {
      fx += wa.f_x[c], fy += wa.f_y[c], fz += wa.f_z[c];
      if constexpr (Rotation) tx += wa.t_x[c], ty += wa.t_y[c], tz += wa.t_z[c];
    }
    out.fx[i] = fx, out.fy[i] = fy, out.fz[i] = fz;
    if constexpr (Rotation) out.tx[i] = tx, out.ty[i] = ty, out.tz[i] = tz;
  }
}

}  // namespace dem::kernels
