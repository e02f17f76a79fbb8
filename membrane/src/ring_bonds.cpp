// The ring-array contact-bond kernel of the membrane (see ring_bonds.hpp for the layout).
#include "dem/membrane/ring_bonds.hpp"
#include <cmath>
#include <cstring>
#include <string>
#include "dem/kernels/bond_forces.hpp"
#include "dem/kernels/contact_models.hpp"
#include "dem/kernels/exec.hpp"
#include "dem/kernels/simd.hpp"

namespace dem::membrane {

namespace k = dem::kernels;
using core::InvalidInput;
using k::BreakMode;
using k::RealBatch;
using k::Vec3;

namespace {

struct Body {
  const Real *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *r;
};
struct SlotView {
  Real *fs_x, *fs_y, *fs_z, *n_x, *n_y, *n_z, *f_x, *f_y, *f_z, *m_x, *m_y, *m_z, *un;
  const std::uint8_t* intact;
  std::uint8_t* mode;
};
struct Consts {
  Real k_n, k_s, mu, dt, strength_n, strength_s;
};

inline bool any_of(bool m) noexcept { return m; }
template <class A> inline bool any_of(const xsimd::batch_bool<Real, A>& m) noexcept { return xsimd::any(m); }

/// Marks the lanes of `fail` (a failing breakage test) in mode[k + lane]: tension where `ten`, else shear.
template <class T, class M>
inline void mark_failures(std::size_t k, const M& ten, const M& fail, std::uint8_t* mode) noexcept {
  if constexpr (k::is_batch<T>::value) {
    alignas(64) Real t[T::size], f[T::size];
    k::select(ten, T(1), T(0)).store_aligned(t);
    k::select(fail, T(1), T(0)).store_aligned(f);
    for (std::size_t l = 0; l < T::size; ++l)
      if (f[l] != 0) mode[k + l] = static_cast<std::uint8_t>(t[l] != 0 ? BreakMode::tension : BreakMode::shear);
  } else {
    mode[k] = static_cast<std::uint8_t>(ten ? BreakMode::tension : BreakMode::shear);
  }
}

/// Intact contact bonds, lanes [k, k + lanes) of the slot arrays: A at store indices [i, i + lanes),
/// B at [j, j + lanes) (contiguous for a batch; any j for a scalar). The arithmetic of
/// kernels::detail::intact_contact_bond_lanes (and of the scalar intact-contact branch), with the
/// breakage test of check_bond_breakage. Returns true if a lane failed (its mode is set).
template <bool Rotation, bool Energy, class T>
[[gnu::always_inline]] inline bool intact_lanes(std::size_t i, std::size_t j, std::size_t kk, const Body& b,
                                                const SlotView& s, const Consts& c, T& e_el) noexcept {
  using k::load;
  using k::store;
  const Vec3<T> dx{load<T>(b.x + j) - load<T>(b.x + i), load<T>(b.y + j) - load<T>(b.y + i),
                   load<T>(b.z + j) - load<T>(b.z + i)};
  const T ri = load<T>(b.r + i), rj = load<T>(b.r + j);
  const T d = k::vsqrt(k::dot(dx, dx));
  const auto has_d = d > T(0);
  const T inv_d = k::select(has_d, T(1) / k::select(has_d, d, T(1)), T(0));
  const Vec3<T> n{dx.x * inv_d, dx.y * inv_d, dx.z * inv_d};
  const T u_n = ri + rj - d;
  store<T>(s.un + kk, u_n);
  Vec3<T> v{load<T>(b.vx + j) - load<T>(b.vx + i), load<T>(b.vy + j) - load<T>(b.vy + i),
            load<T>(b.vz + j) - load<T>(b.vz + i)};
  T phi(0);
  if constexpr (Rotation) {
    const T l_i = ri - T(0.5) * u_n, l_j = rj - T(0.5) * u_n;
    const Vec3<T> wi{load<T>(b.wx + i), load<T>(b.wy + i), load<T>(b.wz + i)};
    const Vec3<T> wj{load<T>(b.wx + j), load<T>(b.wy + j), load<T>(b.wz + j)};
    const Vec3<T> w_sum{l_i * wi.x + l_j * wj.x, l_i * wi.y + l_j * wj.y, l_i * wi.z + l_j * wj.z};
    v = v - k::cross(w_sum, n);
    phi = T(0.5) * k::dot(wi + wj, n) * T(c.dt);
  }
  const T v_n = k::dot(v, n);
  const Vec3<T> v_s{v.x - v_n * n.x, v.y - v_n * n.y, v.z - v_n * n.z};
  Vec3<T> fs{load<T>(s.fs_x + kk), load<T>(s.fs_y + kk), load<T>(s.fs_z + kk)};
  k::rotate_shear(fs, Vec3<T>{load<T>(s.n_x + kk), load<T>(s.n_y + kk), load<T>(s.n_z + kk)}, n, phi);
  const T kdt = T(c.k_s) * T(c.dt);
  fs = Vec3<T>{fs.x - kdt * v_s.x, fs.y - kdt * v_s.y, fs.z - kdt * v_s.z};
  const T fn = T(c.k_n) * u_n;
  store<T>(s.fs_x + kk, fs.x), store<T>(s.fs_y + kk, fs.y), store<T>(s.fs_z + kk, fs.z);
  store<T>(s.n_x + kk, n.x), store<T>(s.n_y + kk, n.y), store<T>(s.n_z + kk, n.z);
  store<T>(s.f_x + kk, fn * n.x + fs.x), store<T>(s.f_y + kk, fn * n.y + fs.y), store<T>(s.f_z + kk, fn * n.z + fs.z);
  if constexpr (Rotation) {
    const Vec3<T> nxf = k::cross(n, fs);
    store<T>(s.m_x + kk, nxf.x), store<T>(s.m_y + kk, nxf.y), store<T>(s.m_z + kk, nxf.z);
  }
  const T f2 = k::dot(fs, fs);
  if constexpr (Energy) {
    T e(0);
    if (c.k_n > 0) e = T(0.5) * fn * fn / T(c.k_n);
    if (c.k_s > 0) e = e + T(0.5) * f2 / T(c.k_s);
    e_el += e;
  }
  // Breakage (check_bond_breakage): tension if -F_n >= F_n^c, else shear if |F_s| >= F_s^c.
  const auto ten = -fn >= T(c.strength_n);
  const auto fail = ten || k::vsqrt(f2) >= T(c.strength_s);
  if (!any_of(fail)) [[likely]]
    return false;
  mark_failures<T>(kk, ten, fail, s.mode);
  return true;
}

/// One broken contact bond (a frictional contact, compression only): the contact branch of
/// kernels::compute_bond_forces for is_intact == 0.
template <bool Rotation, bool Energy>
inline void broken_bond(std::size_t i, std::size_t j, std::size_t kk, const Body& b, const SlotView& s,
                        const Consts& c, Real& e_el, Real& e_slip) noexcept {
  using V3 = Vec3<Real>;
  const V3 dx{b.x[j] - b.x[i], b.y[j] - b.y[i], b.z[j] - b.z[i]};
  const Real d = std::sqrt(k::dot(dx, dx));
  const Real inv_d = d > 0 ? 1 / d : Real(0);
  const V3 n{dx.x * inv_d, dx.y * inv_d, dx.z * inv_d};
  const Real u_n = b.r[i] + b.r[j] - d;
  s.un[kk] = u_n;
  V3 v{b.vx[j] - b.vx[i], b.vy[j] - b.vy[i], b.vz[j] - b.vz[i]};
  Real phi = 0;
  if constexpr (Rotation) {
    const Real l_i = b.r[i] - 0.5 * u_n, l_j = b.r[j] - 0.5 * u_n;
    const V3 wi{b.wx[i], b.wy[i], b.wz[i]}, wj{b.wx[j], b.wy[j], b.wz[j]};
    const V3 w_sum{l_i * wi.x + l_j * wj.x, l_i * wi.y + l_j * wj.y, l_i * wi.z + l_j * wj.z};
    v = v - k::cross(w_sum, n);
    phi = 0.5 * k::dot(wi + wj, n) * c.dt;
  }
  const Real v_n = k::dot(v, n);
  const V3 v_s{v.x - v_n * n.x, v.y - v_n * n.y, v.z - v_n * n.z};
  V3 fs{s.fs_x[kk], s.fs_y[kk], s.fs_z[kk]};
  const bool active = u_n >= 0;
  k::rotate_shear(fs, V3{s.n_x[kk], s.n_y[kk], s.n_z[kk]}, n, phi);
  fs = V3{fs.x - c.k_s * c.dt * v_s.x, fs.y - c.k_s * c.dt * v_s.y, fs.z - c.k_s * c.dt * v_s.z};
  Real fn = c.k_n * u_n;
  Real slip = k::coulomb_limit(fs, c.mu * (fn > 0 ? fn : Real(0)), c.k_s);
  if (!active) fs = V3{0, 0, 0}, fn = 0, slip = 0;
  s.fs_x[kk] = fs.x, s.fs_y[kk] = fs.y, s.fs_z[kk] = fs.z;
  s.n_x[kk] = active ? n.x : 0, s.n_y[kk] = active ? n.y : 0, s.n_z[kk] = active ? n.z : 0;
  s.f_x[kk] = fn * n.x + fs.x, s.f_y[kk] = fn * n.y + fs.y, s.f_z[kk] = fn * n.z + fs.z;
  if constexpr (Rotation) {
    const V3 nxf = k::cross(n, fs);
    s.m_x[kk] = nxf.x, s.m_y[kk] = nxf.y, s.m_z[kk] = nxf.z;
  }
  if constexpr (Energy) {
    if (active)
      e_el += k::detail::safe_half_sq_over(fn * fn, c.k_n) + k::detail::safe_half_sq_over(k::dot(fs, fs), c.k_s);
    e_slip += slip;
  }
}

/// Per-ball resultant of lanes [b, b + lanes) (ball indices; store index i = begin + b): as B of the
/// down-neighbours' up_b slot (at ball db) and up_a slot (at ball da), as B of the west neighbour's
/// east slot (ball w), as A of the own east, up_a and up_b slots; summed in that order.
template <bool Rotation, class T> struct Resultant {
  Vec3<T> f{T(0), T(0), T(0)}, t{T(0), T(0), T(0)};
};
template <bool Rotation, class T>
[[gnu::always_inline]] inline Resultant<Rotation, T> gather_lanes(std::size_t i, std::size_t nb, std::size_t b,
                                                                  std::size_t db, std::size_t da, std::size_t w,
                                                                  bool has_down, bool has_up, const Real* radius,
                                                                  const SlotView& s) noexcept {
  using k::load;
  Resultant<Rotation, T> out;
  T r_b(0);
  if constexpr (Rotation) r_b = load<T>(radius + i);
  auto add = [&](std::size_t kk, bool as_b) {
    const Vec3<T> f{load<T>(s.f_x + kk), load<T>(s.f_y + kk), load<T>(s.f_z + kk)};
    out.f = as_b ? out.f + f : out.f - f;
    if constexpr (Rotation) {
      const T l = r_b - T(0.5) * load<T>(s.un + kk);
      out.t.x += -l * load<T>(s.m_x + kk);
      out.t.y += -l * load<T>(s.m_y + kk);
      out.t.z += -l * load<T>(s.m_z + kk);
    }
  };
  if (has_down) {
    add(RingBonds::up_b * nb + db, true);
    add(RingBonds::up_a * nb + da, true);
  }
  add(RingBonds::east * nb + w, true);
  add(RingBonds::east * nb + b, false);
  if (has_up) {
    add(RingBonds::up_a * nb + b, false);
    add(RingBonds::up_b * nb + b, false);
  }
  return out;
}

void require(bool ok, const std::string& msg) {
  if (!ok) throw InvalidInput("ring bonds: " + msg);
}

}  // namespace

std::size_t RingBonds::partner(std::size_t ball, std::size_t slot) const noexcept {
  const std::size_t row = ball / grid_.cols, col = ball % grid_.cols;
  if (slot == east) return grid_.index(row, static_cast<std::ptrdiff_t>(col) + 1);
  std::size_t a = 0, b = 0;
  grid_.up_neighbours(row, col, a, b);
  return slot == up_a ? a : b;
}

void RingBonds::init(const core::Simulation& sim, std::size_t begin, const RingGrid& grid, Real strength_n,
                     Real strength_s) {
  const auto& ps = sim.particles();
  require(grid.rows >= 1 && grid.cols >= 3, "the ring array needs >= 1 row of >= 3 balls");
  require(begin + grid.size() <= ps.size(), "block out of range");
  require(strength_n >= 0 && strength_s >= 0, "strengths must be >= 0");
  for (std::size_t q = begin; q < begin + grid.size(); ++q)
    require(ps.k_n[q] == ps.k_n[begin] && ps.k_s[q] == ps.k_s[begin] && ps.mu[q] == ps.mu[begin],
            "all membrane balls must share k_n, k_s and mu");
  grid_ = grid;
  begin_ = begin;
  nb_ = grid.size();
  k_n_ = k::series_stiffness(ps.k_n[begin], ps.k_n[begin]);
  k_s_ = k::series_stiffness(ps.k_s[begin], ps.k_s[begin]);
  mu_ = ps.mu[begin];
  strength_n_ = strength_n, strength_s_ = strength_s;
  const std::size_t m = kSlots * nb_;
  for (auto* v : {&fs_x, &fs_y, &fs_z, &n_x, &n_y, &n_z, &f_x, &f_y, &f_z, &m_x, &m_y, &m_z, &overlap})
    v->assign(m, Real(0));
  is_intact.assign(m, 0);
  for (std::size_t b = 0; b < nb_; ++b)
    for (std::size_t s = 0; s < kSlots; ++s) is_intact[slot_index(b, s)] = has_slot(b, s) ? 1 : 0;
  mode_.assign(m, 0);
  n_intact_ = size();
  log_.clear();
  elastic_ = released_ = slip_ = 0;
}

template <bool Rotation, bool Energy>
void RingBonds::gather_rows(core::Simulation& sim, std::size_t r0, std::size_t r1, Apply apply) {
  auto& ps = sim.particles();
  const SlotView sv{fs_x.data(), fs_y.data(), fs_z.data(), n_x.data(), n_y.data(), n_z.data(), f_x.data(),
                    f_y.data(),  f_z.data(),  m_x.data(),  m_y.data(),  m_z.data(), overlap.data(), is_intact.data(),
                    mode_.data()};
  const std::size_t cols = grid_.cols, rows = grid_.rows, nb = nb_;
  const Real* radius = ps.radius.data();
  Real *ax = ps.ax.data(), *ay = ps.ay.data(), *az = ps.az.data();
  Real *atx = ps.atx.data(), *aty = ps.aty.data(), *atz = ps.atz.data();
  const bool add_f = apply.add_forces, add_t = apply.add_moments;
  auto write = [&]<class T>(std::size_t b, const Resultant<Rotation, T>& res) {
    using k::load;
    using k::store;
    const std::size_t i = begin_ + b;
    store<T>(ax + i, add_f ? load<T>(ax + i) + res.f.x : res.f.x);
    store<T>(ay + i, add_f ? load<T>(ay + i) + res.f.y : res.f.y);
    store<T>(az + i, add_f ? load<T>(az + i) + res.f.z : res.f.z);
    if (Rotation || !add_t) {
      store<T>(atx + i, add_t ? load<T>(atx + i) + res.t.x : res.t.x);
      store<T>(aty + i, add_t ? load<T>(aty + i) + res.t.y : res.t.y);
      store<T>(atz + i, add_t ? load<T>(atz + i) + res.t.z : res.t.z);
    }
    if constexpr (Energy) {
      store<T>(res_.fx.data() + b, res.f.x), store<T>(res_.fy.data() + b, res.f.y), store<T>(res_.fz.data() + b, res.f.z);
      store<T>(res_.tx.data() + b, res.t.x), store<T>(res_.ty.data() + b, res.t.y), store<T>(res_.tz.data() + b, res.t.z);
    }
  };
  for (std::size_t row = r0; row < r1; ++row) {
    const bool has_down = row > 0, has_up = row + 1 < rows;
    const bool down_even = has_down && (row - 1) % 2 == 0;
    const std::size_t o = row * cols;
    // Scalar ball with wrapped neighbour indices.
    auto scalar = [&](std::size_t c) {
      const std::size_t b = o + c;
      const std::size_t w = o + (c == 0 ? cols - 1 : c - 1);
      std::size_t db = 0, da = 0;
      if (has_down) {
        const std::size_t od = o - cols;
        if (down_even) db = od + c, da = od + (c + 1 == cols ? 0 : c + 1);
        else da = od + c, db = od + (c == 0 ? cols - 1 : c - 1);
      }
      write(b, gather_lanes<Rotation, Real>(begin_ + b, nb, b, db, da, w, has_down, has_up, radius, sv));
    };
    // Contiguous neighbours for columns [1, hi): west b - 1; down (even row below) b - cols and
    // b - cols + 1, (odd row below) b - cols - 1 and b - cols.
    const std::size_t hi = down_even ? cols - 1 : cols;
    std::size_t c = 1;
    scalar(0);
    for (; c + k::kBatch <= hi; c += k::kBatch) {
      const std::size_t b = o + c;
      const std::size_t db = has_down ? (down_even ? b - cols : b - cols - 1) : 0;
      const std::size_t da = has_down ? (down_even ? b - cols + 1 : b - cols) : 0;
      write(b, gather_lanes<Rotation, RealBatch>(begin_ + b, nb, b, db, da, b - 1, has_down, has_up, radius, sv));
    }
    for (; c < cols; ++c) scalar(c);
  }
}

template <bool Rotation, bool Energy> void RingBonds::compute_impl(core::Simulation& sim, Apply apply) {
  auto& ps = sim.particles();
  const Body body{ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(), ps.vy.data(),
                  ps.vz.data(), ps.wx.data(), ps.wy.data(), ps.wz.data(), ps.radius.data()};
  const SlotView sv{fs_x.data(), fs_y.data(), fs_z.data(), n_x.data(), n_y.data(), n_z.data(), f_x.data(),
                    f_y.data(),  f_z.data(),  m_x.data(),  m_y.data(),  m_z.data(), overlap.data(), is_intact.data(),
                    mode_.data()};
  const Consts cst{k_n_, k_s_, mu_, sim.params().dt, strength_n_, strength_s_};
  const std::size_t cols = grid_.cols, rows = grid_.rows, nb = nb_, L = k::kBatch;
  const std::size_t nblk = n_blocks();
  block_broke_.assign(nblk, 0);
  if constexpr (Energy) {
    block_el_.assign(nblk, 0), block_slip_.assign(nblk, 0);
    for (auto* v : {&res_.fx, &res_.fy, &res_.fz, &res_.tx, &res_.ty, &res_.tz}) v->resize(nb_);
  }
  // 1. Slot forces and breakage tests, rows in fixed blocks.
  k::for_each_block(nblk, 1, [&](k::BlockRange br) {
    for (std::size_t blk = br.begin; blk < br.end; ++blk) {
      const std::size_t r0 = blk * grain_rows, r1 = std::min(rows, r0 + grain_rows);
      RealBatch e_vec(0);
      Real e_sc = 0, e_slip = 0;
      bool broke = false;
      auto scalar = [&](std::size_t bb, std::size_t s, std::size_t partner_ball) {
        const std::size_t kk = s * nb + bb;
        if (is_intact[kk]) broke |= intact_lanes<Rotation, Energy, Real>(begin_ + bb, begin_ + partner_ball, kk, body, sv, cst, e_sc);
        else broken_bond<Rotation, Energy>(begin_ + bb, begin_ + partner_ball, kk, body, sv, cst, e_sc, e_slip);
      };
      for (std::size_t row = r0; row < r1; ++row) {
        const std::size_t o = row * cols;
        const bool even = row % 2 == 0;
        const std::size_t n_slots = row + 1 < rows ? kSlots : 1;
        for (std::size_t s = 0; s < n_slots; ++s) {
          // Columns [lo, hi) have the partner at ball + off (no wrap).
          std::size_t off = 1, lo = 0, hi = cols - 1;
          if (s == up_a) off = even ? cols - 1 : cols, lo = even ? 1 : 0, hi = cols;
          if (s == up_b) off = even ? cols : cols + 1, lo = 0, hi = even ? cols : cols - 1;
          for (std::size_t c = 0; c < lo; ++c) scalar(o + c, s, partner(o + c, s));
          std::size_t c = lo;
          for (; c + L <= hi; c += L) {
            const std::size_t bb = o + c, kk = s * nb + bb;
            bool all = true;
            for (std::size_t l = 0; l < L; ++l) all = all && is_intact[kk + l] != 0;
            if (all) [[likely]]
              broke |= intact_lanes<Rotation, Energy, RealBatch>(begin_ + bb, begin_ + bb + off, kk, body, sv, cst, e_vec);
            else
              for (std::size_t l = 0; l < L; ++l) scalar(bb + l, s, bb + l + off);
          }
          for (; c < hi; ++c) scalar(o + c, s, o + c + off);
          for (c = hi; c < cols; ++c) scalar(o + c, s, partner(o + c, s));
        }
      }
      block_broke_[blk] = broke ? 1 : 0;
      if constexpr (Energy) block_el_[blk] = xsimd::hadd(e_vec) + e_sc, block_slip_[blk] = e_slip;
    }
  });
  // 2. Breakage bookkeeping, serial in (ball, slot) order (BondStore's semantics: a contact bond
  // becomes a frictional contact; if it is open its force and energy are dropped at once).
  Real released = 0;
  for (std::size_t blk = 0; blk < nblk; ++blk) {
    if (!block_broke_[blk]) continue;
    const std::size_t b0 = blk * grain_rows * cols, b1 = std::min(rows, (blk + 1) * grain_rows) * cols;
    for (std::size_t bb = b0; bb < b1; ++bb)
      for (std::size_t s = 0; s < kSlots; ++s) {
        const std::size_t kk = slot_index(bb, s);
        if (mode_[kk] == 0) continue;
        const std::size_t a = begin_ + bb, q = begin_ + partner(bb, s);
        core::BreakRecord rec;
        rec.step = sim.step_count();
        rec.mode = static_cast<BreakMode>(mode_[kk]);
        rec.bond = kk;
        rec.id_a = ps.id[a], rec.id_b = ps.id[q];
        const Real ex = ps.x[q] - ps.x[a], ey = ps.y[q] - ps.y[a], ez = ps.z[q] - ps.z[a];
        const Real d = std::sqrt(ex * ex + ey * ey + ez * ez);
        const Real sc = d > 0 ? (ps.radius[a] - 0.5 * overlap[kk]) / d : Real(0);
        rec.x = ps.x[a] + sc * ex, rec.y = ps.y[a] + sc * ey, rec.z = ps.z[a] + sc * ez;
        is_intact[kk] = 0;
        --n_intact_;
        mode_[kk] = 0;
        if (overlap[kk] < 0) {
          const Real fn = k_n_ * overlap[kk];
          const Real f2 = fs_x[kk] * fs_x[kk] + fs_y[kk] * fs_y[kk] + fs_z[kk] * fs_z[kk];
          rec.energy = k::detail::safe_half_sq_over(fn * fn, k_n_) + k::detail::safe_half_sq_over(f2, k_s_);
          released += rec.energy;
          for (auto* v : {&fs_x, &fs_y, &fs_z, &n_x, &n_y, &n_z, &f_x, &f_y, &f_z, &m_x, &m_y, &m_z}) (*v)[kk] = 0;
        }
        log_.push_back(rec);
      }
  }
  // 3. Per-ball resultants into the applied arrays.
  k::for_each_block(nblk, 1, [&](k::BlockRange br) {
    for (std::size_t blk = br.begin; blk < br.end; ++blk)
      gather_rows<Rotation, Energy>(sim, blk * grain_rows, std::min(rows, (blk + 1) * grain_rows), apply);
  });
  released_ = released;
  if constexpr (Energy) {
    Real el = 0, sl = 0;
    for (std::size_t blk = 0; blk < nblk; ++blk) el += block_el_[blk], sl += block_slip_[blk];
    elastic_ = el - released;
    slip_ = sl;
  } else {
    slip_ = 0;
  }
}

void RingBonds::compute(core::Simulation& sim, Apply apply) {
  if (nb_ == 0) return;
  const auto& ps = sim.particles();
  if (begin_ + nb_ > ps.size()) throw InvalidInput("ring bonds: the membrane block is out of range");
  const bool rot = sim.params().has_rotation, en = sim.params().track_energy;
  if (rot) en ? compute_impl<true, true>(sim, apply) : compute_impl<true, false>(sim, apply);
  else en ? compute_impl<false, true>(sim, apply) : compute_impl<false, false>(sim, apply);
}

void RingBonds::add_stiffness(const core::Simulation& sim, std::span<Real> k_tr, std::span<Real> k_rot) const {
  const auto& ps = sim.particles();
  for (std::size_t bb = 0; bb < nb_; ++bb)
    for (std::size_t s = 0; s < kSlots; ++s) {
      if (!has_slot(bb, s)) continue;
      const std::size_t kk = slot_index(bb, s);
      const std::size_t a = begin_ + bb, q = begin_ + partner(bb, s);
      const Real ex = ps.x[q] - ps.x[a], ey = ps.y[q] - ps.y[a], ez = ps.z[q] - ps.z[a];
      const Real u_n = ps.radius[a] + ps.radius[q] - std::sqrt(ex * ex + ey * ey + ez * ez);
      if (!is_intact[kk] && u_n < 0) continue;  // an open broken contact bond has no stiffness
      const Real la = ps.radius[a] - 0.5 * u_n, lb = ps.radius[q] - 0.5 * u_n;
      const Real kt = k_n_ + k_s_;
      k_tr[a] += kt, k_tr[q] += kt;
      k_rot[a] += k_s_ * la * la, k_rot[q] += k_s_ * lb * lb;
    }
}

void RingBonds::book_energy(core::Simulation& sim, const core::BondStore* store) {
  if (nb_ == 0 || !sim.params().track_energy) return;
  core::EnergyLedger& led = sim.energy_ledger();
  led.elastic_bonds = (store ? store->elastic_energy() : Real(0)) + elastic_;
  led.released_bonds += released_;
  led.dissipated_friction += slip_;
  const auto& ps = sim.particles();
  const std::size_t n = ps.size();
  const std::vector<Real>* ring[6] = {&res_.fx, &res_.fy, &res_.fz, &res_.tx, &res_.ty, &res_.tz};
  const std::vector<Real>* from_store[6] = {nullptr, nullptr, nullptr, nullptr, nullptr, nullptr};
  if (store && store->bfx.size() == n)
    from_store[0] = &store->bfx, from_store[1] = &store->bfy, from_store[2] = &store->bfz, from_store[3] = &store->btx,
    from_store[4] = &store->bty, from_store[5] = &store->btz;
  for (std::size_t a = 0; a < 6; ++a) {
    std::vector<Real>& out = internal_[a];
    if (from_store[a]) out.assign(from_store[a]->begin(), from_store[a]->end());
    else out.assign(n, Real(0));
    const std::vector<Real>& rb = *ring[a];
    for (std::size_t b = 0; b < nb_; ++b) out[begin_ + b] += rb[b];
  }
  sim.set_internal_applied(internal_[0].data(), internal_[1].data(), internal_[2].data(), internal_[3].data(),
                           internal_[4].data(), internal_[5].data());
}

void RingBonds::save_state(core::OutArchive& ar) const {
  ar.tag("ring_bonds");
  ar.io(static_cast<std::uint64_t>(grid_.rows)), ar.io(static_cast<std::uint64_t>(grid_.cols));
  ar.io(static_cast<std::uint64_t>(begin_));
  ar.io(k_n_), ar.io(k_s_), ar.io(mu_), ar.io(strength_n_), ar.io(strength_s_);
  ar.io(fs_x), ar.io(fs_y), ar.io(fs_z), ar.io(n_x), ar.io(n_y), ar.io(n_z);
  ar.io(is_intact);
  ar.io(static_cast<std::uint64_t>(n_intact_));
  ar.io(log_);
  ar.io(elastic_);
  ar.tag("ring_bonds_end");
}

void RingBonds::load_state(core::InArchive& ar) {
  ar.tag("ring_bonds");
  std::uint64_t rows = 0, cols = 0, begin = 0, n_intact = 0;
  ar.io(rows), ar.io(cols), ar.io(begin);
  if (nb_ == 0 && rows >= 1 && cols >= 3 && rows * cols < (std::uint64_t(1) << 40)) {  // a default-constructed object
    grid_ = RingGrid{static_cast<std::size_t>(rows), static_cast<std::size_t>(cols)};
    begin_ = static_cast<std::size_t>(begin);
    nb_ = grid_.size();
  }
  if (rows != grid_.rows || cols != grid_.cols || begin != begin_)
    throw core::ArchiveError(ar.origin() + ": ring bonds of a " + std::to_string(rows) + " x " + std::to_string(cols) +
                             " membrane at " + std::to_string(begin) + ", this one is " + std::to_string(grid_.rows) +
                             " x " + std::to_string(grid_.cols) + " at " + std::to_string(begin_));
  ar.io(k_n_), ar.io(k_s_), ar.io(mu_), ar.io(strength_n_), ar.io(strength_s_);
  ar.io(fs_x), ar.io(fs_y), ar.io(fs_z), ar.io(n_x), ar.io(n_y), ar.io(n_z);
  ar.io(is_intact);
  ar.io(n_intact);
  ar.io(log_);
  ar.io(elastic_);
  ar.tag("ring_bonds_end");
  const std::size_t m = kSlots * nb_;
  for (const auto* v : {&fs_x, &fs_y, &fs_z, &n_x, &n_y, &n_z})
    if (v->size() != m) throw core::ArchiveError(ar.origin() + ": ring bonds: slot arrays of the wrong size");
  if (is_intact.size() != m || n_intact > size())
    throw core::ArchiveError(ar.origin() + ": ring bonds: inconsistent intact flags");
  n_intact_ = static_cast<std::size_t>(n_intact);
  for (auto* v : {&f_x, &f_y, &f_z, &m_x, &m_y, &m_z, &overlap}) v->assign(m, Real(0));
  mode_.assign(m, 0);
  released_ = slip_ = 0;
}

}  // namespace dem::membrane
