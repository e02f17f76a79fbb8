// Membrane generation, per-row reductions, confining pressure, hoop relief and health monitors.
#include "dem/membrane/membrane.hpp"
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <sstream>
#include "dem/kernels/detmath.hpp"
#include "dem/kernels/exec.hpp"

namespace dem::membrane {

namespace k = dem::kernels;
using core::InvalidInput;

std::vector<std::size_t> azimuth_order(const Real* x, const Real* y, std::size_t n, Real cx, Real cy) {
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::vector<Real> ang(n);
  for (std::size_t j = 0; j < n; ++j) ang[j] = det::pseudo_angle(y[j] - cy, x[j] - cx);  // same order as atan2
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return ang[a] < ang[b]; });
  return order;
}

std::string MonitorEvent::describe() const {
  static const char* names[] = {
      "membrane penetration (membrane ball inside the sample or pressed into a sphere by half a radius, or sample sphere outside the membrane)",
      "row radial scatter above the membrane ball radius",
      "in-row gap above a membrane ball diameter (balls sliding apart)", "self-intersecting row polygon"};
  std::ostringstream os;
  os << "step " << step << ": " << names[kind] << " at row " << row << ", particle id " << particle_id << ": " << value
     << " m (limit " << limit << " m)";
  return os.str();
}

void Membrane::compute(Simulation& sim) {
  // The simulation zeroed every other particle's applied arrays; the ring kernel assigns the
  // membrane balls' pressure + bond resultant row by row (fused), and their moments.
  const auto t0 = std::chrono::steady_clock::now();
  update(/*ball_forces=*/false);
  ring_.compute(sim, fused_ring_apply());
  add_own_seconds(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}

void Membrane::book_energy(Simulation& sim, const core::InternalForces& internal) { ring_.book_energy(sim, internal); }

void Membrane::add_stiffness(const Simulation& sim, std::span<Real> k_tr, std::span<Real> k_rot) const {
  ring_.add_stiffness(sim, k_tr, k_rot);
}

void Membrane::attach() { sim_->add_force_module(*this); }

Membrane::~Membrane() { sim_->remove_force_module(*this); }

Membrane::Membrane(Simulation& sim, core::BondStore& /*bonds*/, const MembraneGeometry& geom, const MembraneParams& prm,
                   std::uint8_t group)
    : sim_(&sim), geom_(geom), prm_(prm) {
  auto need = [](bool ok, const std::string& what) {
    if (!ok) throw InvalidInput("membrane: " + what);
  };
  need(geom.r_sample > 0, "r_sample must be > 0");
  need(geom.d_min > 0, "d_min must be > 0");
  need(prm.diameter_ratio > 0 && prm.diameter_ratio <= 4, "diameter_ratio must be in (0, 4]");
  need(prm.extension >= 0 && prm.extension <= 2, "extension must be in [0, 2]");
  need(prm.k_n > 0 && prm.k_s >= 0, "k_n must be > 0 and k_s >= 0");
  need(prm.density > 0, "density must be > 0");
  need(prm.tension_ratio > 0 && prm.tension_ratio <= 1, "tension_ratio must be in (0, 1]");
  need(!prm.load_overhang || prm.has_skirts, "load_overhang needs the platen skirts (has_skirts)");
  need(prm.hoop_threshold > 0 && prm.hoop_growth > 0 && prm.hoop_interval > 0 && prm.hoop_shrink_threshold > 0 &&
           prm.hoop_shrink_step > 0,
       "hoop settings must be > 0");
  need(prm.hoop_force_fraction > 0 && std::isfinite(prm.hoop_force_fraction),
       "hoop_force_fraction must be finite, > 0");
  need(prm.interrow_compression_ratio >= 0 && prm.interrow_compression_ratio <= 1,
       "interrow_compression_ratio must be in [0, 1]");
  need(prm.interrow_shear_ratio > 0 && prm.interrow_shear_ratio <= 1, "interrow_shear_ratio must be in (0, 1]");
  need(geom.bottom_wall < sim.n_walls() && geom.top_wall < sim.n_walls(), "platen wall index out of range");
  const Real z_bot = sim.wall(geom.bottom_wall).pz, z_top = sim.wall(geom.top_wall).pz;
  need(z_top > z_bot, "top platen must be above the bottom platen");
  const Real h = z_top - z_bot;
  // N from the nominal diameter, then the diameter trimmed (by 0.05 % for the reference) so that a
  // ring of N touching balls is exactly tangent to the sample: d = 2 R0 s / (1 - s), s = sin(pi/N).
  // The ring then starts stress-free; rounding N up with the nominal diameter would instead leave a
  // hoop pre-compression (0.04 % overlap) that carries ~1 % of the confining load.
  const Real d_nom = prm.diameter_ratio * geom.d_min;
  need(2 * std::numbers::pi * (geom.r_sample + 0.5 * d_nom) <= 1e6 * d_nom,
       "more than 1e6 balls per ring (r_sample / (diameter_ratio d_min) too large)");
  const auto cols = static_cast<std::size_t>(std::ceil(2 * std::numbers::pi * (geom.r_sample + 0.5 * d_nom) / d_nom));
  const Real sn = det::sin(std::numbers::pi / static_cast<Real>(cols));
  const Real d_m = 2 * geom.r_sample * sn / (1 - sn);
  r_m_ = 0.5 * d_m;
  r_c_ = geom.r_sample + r_m_;
  const Real chord = 2 * r_c_ * det::sin(std::numbers::pi / (2.0 * static_cast<Real>(cols)));
  dz_ = std::sqrt(d_m * d_m - chord * chord);  // diagonal neighbours just touch (docs/model.md §2.1)
  const Real length = (1 + prm.extension) * h;
  need(length <= 1e6 * dz_ && static_cast<Real>(cols) * (length / dz_) <= 1e8,
       "more than 1e8 balls (height / ball diameter too large)");
  const auto rows = static_cast<std::size_t>(std::ceil(length / dz_ - 1e-9)) + 1;
  grid_ = RingGrid{rows, cols};
  const Real z0 = 0.5 * (z_bot + z_top) - 0.5 * static_cast<Real>(rows - 1) * dz_;

  std::vector<core::ParticleSpec> specs;
  specs.reserve(grid_.size());
  for (std::size_t r = 0; r < rows; ++r)
    for (std::size_t c = 0; c < cols; ++c) {
      core::ParticleSpec s;
      const Real th =
          2 * std::numbers::pi * (static_cast<Real>(c) + 0.5 * static_cast<Real>(r % 2)) / static_cast<Real>(cols);
      s.x = r_c_ * det::cos(th), s.y = r_c_ * det::sin(th), s.z = z0 + static_cast<Real>(r) * dz_;
      s.radius = r_m_, s.density = prm.density, s.k_n = prm.k_n, s.k_s = prm.k_s, s.mu = prm.friction;
      s.group = group;
      if (r == 0 || r + 1 == rows) s.flags = core::kFixedTranslation | core::kFixedRotation;  // O-rings
      specs.push_back(s);
    }
  const core::Block blk = sim.add_particles(specs, /*is_sortable=*/false);
  begin_ = blk.begin;
  // Contact bonds east, up_a, up_b of every ball (RingGrid::up_neighbours), in the ring kernel.
  ring_.init(sim, begin_, grid_, prm.bond_strength, prm.bond_strength, prm.tension_ratio);
  if (prm.self_contact) {
    // Only the ring kernel's pairs (bonded, or broken and then its frictional contacts) are excluded:
    // any other two balls that touch (a fold lying on itself) meet in the pair list.
    const auto& ids = sim.particles().id;
    std::vector<std::uint64_t> keys;
    keys.reserve(RingBonds::kSlots * grid_.size());
    for (std::size_t b = 0; b < grid_.size(); ++b)
      for (std::size_t s = 0; s < RingBonds::kSlots; ++s) {
        if (!ring_.has_slot(b, s)) continue;
        const std::uint64_t ia = ids[begin_ + b], ib = ids[begin_ + ring_.partner(b, s)];
        keys.push_back(ia < ib ? (ia << 32) | ib : (ib << 32) | ia);
      }
    sim.exclude_pairs(keys);
  } else {
    sim.exclude_group_pair(group, group);  // topology gives the membrane-membrane bonds
  }
  ring_.shear_rotation = prm.shear_rotation;
  ring_.latex_interrow = prm.latex_interrow;
  ring_.interrow_compression_ratio = prm.interrow_compression_ratio;
  ring_.interrow_shear_elastic = prm.interrow_shear_elastic;
  ring_.interrow_shear_ratio = prm.interrow_shear_ratio;
  ring_.interrow_dz.assign(rows > 0 ? rows - 1 : 0, dz_);  // diagonal neighbours just touch at this row pitch
  // Platen skirts: outer cylinders of the sample radius on the far side of each platen face.
  if (prm.has_skirts) {
    const Real overhang = std::max(Real(0), 0.5 * (length - h));
    const Real ls = prm.skirt_length > 0 ? prm.skirt_length : overhang + 0.2 * h + 2 * d_m;
    const core::WallProps bp = sim.wall_props(geom.bottom_wall);  // copies: adding walls reallocates
    const core::WallProps tp = sim.wall_props(geom.top_wall);
    skirt_[0] = sim.add_cylinder_outer({0, 0, z_bot}, {0, 0, -1}, geom.r_sample, ls, bp.k_n, bp.k_s, prm.friction,
                                       "bottom skirt");
    skirt_[1] =
        sim.add_cylinder_outer({0, 0, z_top}, {0, 0, 1}, geom.r_sample, ls, tp.k_n, tp.k_s, prm.friction, "top skirt");
  }
  rows_.assign(rows, RowState{});
  core::SimParams sp = sim.params();
  sp.has_applied_forces = true;
  sim.set_params(sp);
  attach();
  update_geometry();
}

Real Membrane::z_bottom() const { return sim_->wall(geom_.bottom_wall).pz; }
Real Membrane::z_top() const { return sim_->wall(geom_.top_wall).pz; }

void Membrane::set_pressure(Real p) {
  if (!(p >= 0) || !std::isfinite(p)) {
    std::ostringstream os;
    os << "membrane: pressure = " << p << " Pa is invalid (allowed: finite, >= 0)";
    throw InvalidInput(os.str());
  }
  p_ = p;
}

void Membrane::update_geometry() {
  const auto& ps = sim_->particles();
  const std::size_t n = grid_.cols;
  // Rows in parallel; each row summed serially in index order (deterministic).
  k::for_each_block(grid_.rows, 8, [&](k::BlockRange r) {
    for (std::size_t row = r.begin; row < r.end; ++row) {
      const std::size_t o = begin_ + row * n;
      RowState& st = rows_[row];
      // Gaps and the mean radius from the bond radii (the balls' radii unless rest-length relief grew them).
      st.geom = reduce_row(ps.x.data() + o, ps.y.data() + o, ps.z.data() + o, ring_.bond_r.data() + row * n, n);
      st.uses_fallback = st.geom.is_self_intersecting;
      if (st.uses_fallback) {
        // Sorted-azimuth polygon keeps area and normals sane (docs/model.md §7 case 6).
        const auto ord = azimuth_order(ps.x.data() + o, ps.y.data() + o, n, st.geom.cx, st.geom.cy);
        std::vector<Real> xs(n), ys(n);
        for (std::size_t j = 0; j < n; ++j) xs[j] = ps.x[o + ord[j]], ys[j] = ps.y[o + ord[j]];
        st.geom.area = shoelace_area(xs.data(), ys.data(), n);
        Real per = 0;
        for (std::size_t j = 0; j < n; ++j) {
          const std::size_t q = j + 1 == n ? 0 : j + 1;
          per += norm2d(xs[q] - xs[j], ys[q] - ys[j]);
        }
        st.geom.perimeter = per;
      }
      // The contact radius for the inner surface: the balls' own (rest-length relief leaves it at r_m).
      const Real rm = prm_.hoop_relief_mode == MembraneParams::ReliefMode::rest_length ? r_m_ : st.geom.r_mean;
      const Real a = std::fabs(st.geom.area);
      // Inward offset by the ball radius (exact for a circle), docs/model.md §4.11 step 1.
      st.area_inner = a - st.geom.perimeter * rm + std::numbers::pi * rm * rm;
      st.perimeter_inner = st.geom.perimeter - 2 * std::numbers::pi * rm;
    }
  });
  // Bands clipped to the platen faces (D3); end rows are never loaded.
  const Real zb = z_bottom(), zt = z_top();
  const std::size_t K = grid_.rows;
  for (std::size_t row = 0; row < K; ++row) {
    RowState& st = rows_[row];
    st.z_lo = st.z_hi = st.geom.z_mean;
    st.thickness = st.load_thickness = 0;
    if (row == 0 || row + 1 == K) continue;
    const Real lo = 0.5 * (rows_[row - 1].geom.z_mean + st.geom.z_mean);
    const Real hi = 0.5 * (st.geom.z_mean + rows_[row + 1].geom.z_mean);
    st.z_lo = std::max(lo, zb);
    st.z_hi = std::min(hi, zt);
    st.thickness = std::max(Real(0), st.z_hi - st.z_lo);
    st.load_thickness = st.thickness;
    // D3 alternative: a row wholly beyond a platen face is pressed over its whole band onto the
    // skirt, folded rows included; the rows on the sample, straddling ones included, as before
    // (pressing a straddling row over its whole band pushes its balls into the corner spheres:
    // fig7_p8 stopped at 4.7 % strain that way).
    if (prm_.load_overhang && st.thickness <= 0)
      st.load_thickness = 0.5 * (std::fabs(rows_[row + 1].geom.z_mean - st.geom.z_mean) +
                                 std::fabs(st.geom.z_mean - rows_[row - 1].geom.z_mean));
  }
}

Real Membrane::area_at(Real z, AreaConvention c, std::size_t hint) const {
  // Piecewise-linear in the rows' mean heights (rows are ordered in z): the bracket [lo, lo + 1]
  // with z_lo <= z < z_hi, searched from `hint` (the caller's row: one or two probes, where a binary
  // search costs ~7 unpredictable branches; it finds the same bracket).
  const std::size_t K = grid_.rows;
  auto area = [&](std::size_t r) {
    return c == AreaConvention::centre ? std::fabs(rows_[r].geom.area) : rows_[r].area_inner;
  };
  auto zm = [&](std::size_t r) { return rows_[r].geom.z_mean; };
  if (z <= zm(0)) return area(0);
  if (z >= zm(K - 1)) return area(K - 1);
  std::size_t lo = std::min(hint, K - 2);
  while (lo > 0 && zm(lo) > z) --lo;
  while (lo + 2 < K && zm(lo + 1) <= z) ++lo;
  const std::size_t hi = lo + 1;
  const Real z0 = zm(lo), z1 = zm(hi);
  const Real t = z1 > z0 ? (z - z0) / (z1 - z0) : 0;
  return area(lo) + t * (area(hi) - area(lo));
}

Real Membrane::volume(AreaConvention c) const {
  Real v = 0;
  for (const RowState& st : rows_) {
    if (st.thickness <= 0) continue;
    v += (c == AreaConvention::centre ? std::fabs(st.geom.area) : st.area_inner) * st.thickness;
  }
  return v;
}

template <class F> Real Membrane::sum_over_bands(Real z0, Real z1, F per_height) const {
  Real sum = 0;
  for (const RowState& st : rows_) {
    const Real t = std::min(st.z_hi, z1) - std::max(st.z_lo, z0);
    if (st.thickness > 0 && t > 0) sum += per_height(st) * t;
  }
  return sum;
}

Real Membrane::volume_between(Real z0, Real z1, AreaConvention c) const {
  return sum_over_bands(z0, z1, [c](const RowState& st) {
    return c == AreaConvention::centre ? std::fabs(st.geom.area) : st.area_inner;
  });
}

Real Membrane::lateral_area_between(Real z0, Real z1) const {
  return sum_over_bands(z0, z1, [](const RowState& st) {
    return 2 * std::numbers::pi * std::sqrt(std::max(Real(0), st.area_inner) / std::numbers::pi);
  });
}

Real Membrane::mean_area(AreaConvention c) const {
  const Real h = z_top() - z_bottom();
  return h > 0 ? volume(c) / h : 0;
}

Real Membrane::lateral_area() const {
  Real a = 0;
  for (const RowState& st : rows_) {
    if (st.thickness <= 0) continue;
    a += 2 * std::numbers::pi * std::sqrt(std::max(Real(0), st.area_inner) / std::numbers::pi) * st.thickness;
  }
  return a;
}

void Membrane::apply_forces() {
  auto& ps = sim_->particles();
  const std::size_t n = grid_.cols;
  k::for_each_block(grid_.rows, 8, [&](k::BlockRange r) {
    for (std::size_t row = r.begin; row < r.end; ++row) {
      const std::size_t o = begin_ + row * n;
      row_ball_forces(row, ps.ax.data() + o, ps.ay.data() + o, ps.az.data() + o);
    }
  });
}

void Membrane::row_force_hook(void* user, std::size_t row, Real* fx, Real* fy, Real* fz) {
  static_cast<Membrane*>(user)->row_ball_forces(row, fx, fy, fz);
}

RingApply Membrane::fused_ring_apply() noexcept {
  RingApply a{true, false};
  a.row_force = &Membrane::row_force_hook;
  a.row_force_user = this;
  return a;
}

void Membrane::row_ball_forces(std::size_t row, Real* ax, Real* ay, Real* az) {
  const auto& ps = sim_->particles();
  const std::size_t n = grid_.cols;
  const AreaConvention conv = prm_.area_convention;
  const Real d_m = 2 * r_m_;
  RowState& st = rows_[row];
  st.f_h = st.f_z = 0;
  const std::size_t o = begin_ + row * n;
  if (st.load_thickness <= 0 || p_ <= 0) {  // the membrane balls' applied forces are assigned here
    for (std::size_t j = 0; j < n; ++j) ax[j] = ay[j] = az[j] = 0;
    return;
  }
  const Real perim = conv == AreaConvention::centre ? st.geom.perimeter : st.perimeter_inner;
  st.f_h = p_ * perim * st.load_thickness;  // radial force = p x perimeter x vertical thickness
  // Band edges: z_hi lies between this row and the next, z_lo between the previous and this one
  // (the rows' bracket as hint for the interpolation). Rows beyond the platens (load_overhang) have
  // no vertical component: their band is not on the sample.
  if (prm_.vertical_pressure && st.thickness > 0)
    st.f_z = p_ * (area_at(st.z_hi, conv, row) - area_at(st.z_lo, conv, row - 1));
  const Real fh_each = st.f_h / static_cast<Real>(n);
  const Real fz_each = st.f_z / static_cast<Real>(n);
  // Neighbour order: ring order, or sorted azimuth for a self-intersecting row.
  std::vector<std::size_t> ord, pos;
  if (st.uses_fallback) {
    ord = azimuth_order(ps.x.data() + o, ps.y.data() + o, n, st.geom.cx, st.geom.cy);
    pos.assign(n, 0);
    for (std::size_t q = 0; q < n; ++q) pos[ord[q]] = q;
  }
  const Real orient = st.geom.area >= 0 || st.uses_fallback ? 1.0 : -1.0;
  const Real trib_p = p_ * st.load_thickness * 0.5;  // tributary split: f = trib_p * chord * trib_f
  const Real trib_f = conv == AreaConvention::centre ? 1.0 : perim / st.geom.perimeter;
  const Real cl_min = 1e-3 * d_m;
  auto ball = [&](std::size_t j) {
    std::size_t jp = j + 1 == n ? 0 : j + 1, jm = j == 0 ? n - 1 : j - 1;
    if (st.uses_fallback) {
      const std::size_t q = pos[j];
      jp = ord[q + 1 == n ? 0 : q + 1], jm = ord[q == 0 ? n - 1 : q - 1];
    }
    const Real cx = ps.x[o + jp] - ps.x[o + jm], cy = ps.y[o + jp] - ps.y[o + jm];
    const Real cl = norm2d(cx, cy);
    Real nx, ny;  // outward normal of the row at ball j
    if (cl > cl_min) {
      nx = orient * cy / cl, ny = -orient * cx / cl;
    } else {  // degenerate chord: radial from the row centroid
      const Real rx = ps.x[o + j] - st.geom.cx, ry = ps.y[o + j] - st.geom.cy;
      const Real rl = norm2d(rx, ry);
      nx = rl > 0 ? rx / rl : 0, ny = rl > 0 ? ry / rl : 0;
    }
    const Real f = prm_.tributary_split ? trib_p * cl * trib_f : fh_each;
    ax[j] = -(f * nx);
    ay[j] = -(f * ny);
    az[j] = fz_each;
  };
  if (st.uses_fallback) {
    for (std::size_t j = 0; j < n; ++j) ball(j);
    return;
  }
  // Ring order: balls [1, n - 1) in SIMD lanes (neighbours j - 1 and j + 1 contiguous), the same
  // arithmetic as ball(); a lane block with a degenerate chord takes ball() for all its lanes.
  using B = k::RealBatch;
  using k::load;
  using k::store;
  ball(0);
  std::size_t j = 1;
  for (; j + k::kBatch < n; j += k::kBatch) {
    const std::size_t q = o + j;
    const B cx = load<B>(&ps.x[q + 1]) - load<B>(&ps.x[q - 1]);
    const B cy = load<B>(&ps.y[q + 1]) - load<B>(&ps.y[q - 1]);
    const B cl = k::vsqrt(cx * cx + cy * cy);
    if (!k::all_lanes(cl > B(cl_min))) {
      for (std::size_t l = 0; l < k::kBatch; ++l) ball(j + l);
      continue;
    }
    const B nx = B(orient) * cy / cl, ny = B(-orient) * cx / cl;
    const B f = prm_.tributary_split ? B(trib_p) * cl * B(trib_f) : B(fh_each);
    store<B>(ax + j, -(f * nx));
    store<B>(ay + j, -(f * ny));
    store<B>(az + j, B(fz_each));
  }
  for (; j < n; ++j) ball(j);
}

void Membrane::relieve_hoop_tension() {
  if (!prm_.hoop_relief) return;
  auto& ps = sim_->particles();
  const std::uint64_t step = sim_->step_count();
  const std::size_t n = grid_.cols;
  const bool rest = prm_.hoop_relief_mode == MembraneParams::ReliefMode::rest_length;
  const bool by_force = prm_.hoop_trigger == MembraneParams::HoopTrigger::force;
  std::vector<Real>& rb = ring_.bond_r;
  bool grew = false;
  for (std::size_t row = 1; row + 1 < grid_.rows; ++row) {
    RowState& st = rows_[row];
    if (st.n_growth > 0 && step - st.last_growth_step < static_cast<std::uint64_t>(prm_.hoop_interval)) continue;
    const Real g = st.geom.mean_gap;
    int dir = 0;  // +1 grow, -1 shrink
    if (by_force) {
      // hoop force against the pull limit hoop_force_fraction x f_h / (2 pi) (f_h the row's pressure force)
      const Real t = row_hoop_tension(row);
      const Real limit = prm_.hoop_force_fraction * st.f_h / (2 * std::numbers::pi);
      if (t > limit) dir = 1;
      else if (prm_.hoop_shrink && -t > limit) dir = -1;
    } else {
      const Real thr = prm_.hoop_threshold * st.geom.r_mean;
      if (g > thr) dir = 1;
      else if (prm_.hoop_shrink && g < -prm_.hoop_shrink_threshold * st.geom.r_mean) dir = -1;
    }
    if (dir == 0) continue;
    const std::size_t o = row * n;
    if (rest) {
      // D14: the in-row rest length takes up the mean gap (each bond radius by half of it); contact
      // radius and mass stay. (Growth is relative in the paper's scheme; here it closes the gap.)
      const Real dr = 0.5 * g;
      for (std::size_t j = 0; j < n; ++j) rb[o + j] += dr;
    } else {
      const Real factor = dir > 0 ? 1 + prm_.hoop_growth : 1 / (1 + prm_.hoop_shrink_step);
      for (std::size_t j = 0; j < n; ++j) {
        ps.set_radius_keep_momentum(begin_ + o + j, ps.radius[begin_ + o + j] * factor);
        rb[o + j] = ps.radius[begin_ + o + j];
      }
    }
    st.last_growth_step = step;
    ++st.n_growth;
    ++n_growth_total_;
    grew = grew || !rest;
  }
  if (grew) sim_->request_rebuild();  // radii changed: neighbour cut-offs and wall candidates
  // Meridional relief (D14, latex bonds between rows): a gap between rows whose mean axial tension
  // exceeds hoop_force_fraction x p x its cross-section (the hoop trigger's share, applied to the
  // axial load) takes up its mean stretch in its rest spacing, at most 30 % above the initial pitch,
  // every hoop_interval steps: where the sleeve bulges its meridian lengthens, and a latex sleeve
  // would not add that tension times the meridian's curvature to sigma_3. (Compression: slack.)
  if (prm_.meridional_relief && ring_.latex_interrow && p_ > 0 &&
      step % static_cast<std::uint64_t>(prm_.hoop_interval) == 0) {
    const std::vector<Real> n_ax = ring_.axial_force_profile(*sim_);
    const Real k_ax = 1.5 * static_cast<Real>(n) * ring_.k_t();  // 2 n bonds at ~60 deg: 2 n k sin^2(60 deg)
    for (std::size_t k = 0; k + 1 < grid_.rows; ++k) {
      const Real area = 0.5 * (std::fabs(rows_[k].geom.area) + std::fabs(rows_[k + 1].geom.area));
      if (n_ax[k] < -prm_.hoop_force_fraction * p_ * area && k_ax > 0)
        ring_.interrow_dz[k] = std::min(1.3 * dz_, ring_.interrow_dz[k] - n_ax[k] / k_ax);
    }
  }
}

namespace {

/// The bond-between-rows mask of a lane block from its is_intact flags (0 or 1).
template <class T> inline k::mask_t<T> intact_mask(const std::uint8_t* f) noexcept {
  if constexpr (k::is_batch<T>::value) {
    alignas(64) Real v[k::lanes_of<T>];
    for (std::size_t l = 0; l < k::lanes_of<T>; ++l) v[l] = f[l];
    return k::load<T>(v) != T(0);
  } else {
    return f[0] != 0;
  }
}

/// relieve_interrow_shear_hoop's geometry for lanes of one slot: bonds from balls a, a + 1, ... to
/// their partners b, b + 1, ... (store indices). Writes, per lane, the bond's in-sheet direction t
/// (normal to the bond), its hoop component h (0: the bond takes no share) and the hoop tension
/// term fs . e of its stored shear force. The same arithmetic for T = Real and for a SIMD batch, lane
/// by lane (IEEE sqrt and divide, no contraction), so the two paths give the same bits.
template <class T> inline void interrow_hoop_lanes(const core::ParticleStore& ps, std::size_t a, std::size_t b,
                                                   const Real* fsx, const Real* fsy, const std::uint8_t* intact,
                                                   Real* tx, Real* ty, Real* tz, Real* hb, Real* tt) noexcept {
  using k::load, k::select, k::store;
  const T xa = load<T>(&ps.x[a]), ya = load<T>(&ps.y[a]), za = load<T>(&ps.z[a]);
  const T xb = load<T>(&ps.x[b]), yb = load<T>(&ps.y[b]), zb = load<T>(&ps.z[b]);
  const T dx = xb - xa, dy = yb - ya, dz = zb - za;
  const T d = k::vsqrt(dx * dx + dy * dy + dz * dz);
  const T mx = T(0.5) * (xb + xa), my = T(0.5) * (yb + ya);
  const T rm = k::vsqrt(mx * mx + my * my);
  const auto ok = intact_mask<T>(intact) && d > T(0) && rm > T(0);
  const T ds = select(ok, d, T(1)), rs = select(ok, rm, T(1));
  const T nx = dx / ds, ny = dy / ds, nz = dz / ds, ux = mx / rs, uy = my / rs;
  // hoop at the midpoint, from A to B
  const auto flip = dx * (-uy) + dy * ux < T(0);
  const T ex = select(flip, uy, -uy), ey = select(flip, -ux, ux);
  // t = n x radial: in the sheet, normal to the bond
  T t1 = -nz * uy, t2 = nz * ux, t3 = nx * uy - ny * ux;
  const T tl = k::vsqrt(t1 * t1 + t2 * t2 + t3 * t3);
  const auto ok_t = ok && tl > T(0);
  const T ts = select(ok_t, tl, T(1));
  t1 = t1 / ts, t2 = t2 / ts, t3 = t3 / ts;
  const T h = t1 * ex + t2 * ey;
  const auto use = ok_t && k::vabs(h) > T(0.2);  // (a bond nearly along the axis: no hoop share)
  store<T>(tx, t1), store<T>(ty, t2), store<T>(tz, t3);
  store<T>(hb, select(use, h, T(0)));
  store<T>(tt, load<T>(fsx) * ex + load<T>(fsy) * ey);
}

/// fs += (mean_t / h) t for the lanes with h != 0 (the others keep their bits, -0 included).
template <class T> inline void interrow_hoop_shift(Real mean_t, const Real* tx, const Real* ty, const Real* tz,
                                                   const Real* hb, Real* fsx, Real* fsy, Real* fsz) noexcept {
  using k::load, k::select, k::store;
  const T h = load<T>(hb);
  const auto use = h != T(0);
  const T delta = T(mean_t) / select(use, h, T(1));  // fs + delta t lowers its hoop tension by mean_t
  const T fx = load<T>(fsx), fy = load<T>(fsy), fz = load<T>(fsz);
  store<T>(fsx, select(use, fx + delta * load<T>(tx), fx));
  store<T>(fsy, select(use, fy + delta * load<T>(ty), fy));
  store<T>(fsz, select(use, fz + delta * load<T>(tz), fz));
}

}  // namespace

template <class Path> void Membrane::relieve_interrow_shear_hoop() {
  // The shear springs of the bonds between rows k and k + 1 carry hoop tension where the ring widens
  // (a bond at ~60 deg to the row: the hoop stretch is ~87 % tangential to it), which hoop relief (the
  // in-row rest lengths) never takes off, and which presses the sleeve on the sample by tension x the
  // ring's curvature. Before every force evaluation each gap's mean hoop tension in them is taken off:
  // bond b's stored shear force moves along t_b (in the sheet, normal to the bond) by T / h_b, h_b the
  // hoop component of t_b (A to B), T the gap's mean; the rest (a twist, a ball sliding along the ring,
  // the radial shear that holds a ball on the surface) stays.
  // Per gap and slot (up_a, up_b) the columns whose partner is the ball + a constant offset (no wrap)
  // run in SIMD lanes, the rest on the scalar path of the same code; the gap's mean is then summed
  // serially in (column, slot) order, whatever the SIMD width (docs/determinism.md).
  using B = std::conditional_t<std::is_same_v<Path, k::SimdTag>, k::RealBatch, Real>;
  constexpr std::size_t W = k::lanes_of<B>;
  const auto& ps = sim_->particles();
  const std::size_t n = grid_.cols;
  constexpr std::size_t kGrain = 8;
  const std::size_t gaps = grid_.rows > 0 ? grid_.rows - 1 : 0;
  const std::size_t per_block = 5 * 2 * n;
  if (shear_scratch_.size() < per_block * ((gaps + kGrain - 1) / kGrain))  // (first call only)
    shear_scratch_.resize(per_block * ((gaps + kGrain - 1) / kGrain));
  k::for_each_block(gaps, kGrain, [&](k::BlockRange r) {
    // per slot s (0: up_a, 1: up_b) and column c, at s * n + c
    Real* const tx = shear_scratch_.data() + per_block * (r.begin / kGrain);
    Real *const ty = tx + 2 * n, *const tz = ty + 2 * n, *const hb = tz + 2 * n, *const tt = hb + 2 * n;
    for (std::size_t row = r.begin; row < r.end; ++row) {
      const std::size_t o = row * n;
      const bool even = row % 2 == 0;
      for (std::size_t s = 0; s < 2; ++s) {
        const std::size_t slot = s + 1, k0 = ring_.slot_index(o, slot), q0 = s * n;
        // Columns [lo, hi) have the partner at ball + off (no wrap), as in the ring kernel.
        const std::size_t off = slot == RingBonds::up_a ? (even ? n - 1 : n) : (even ? n : n + 1);
        const std::size_t lo = slot == RingBonds::up_a && even ? 1 : 0;
        const std::size_t hi = slot == RingBonds::up_b && !even ? n - 1 : n;
        const std::size_t c_end = lo + (hi - lo) / W * W;
        auto one = [&]<class T>(std::size_t c, std::size_t partner_ball) {
          interrow_hoop_lanes<T>(ps, begin_ + o + c, begin_ + partner_ball, &ring_.fs_x[k0 + c], &ring_.fs_y[k0 + c],
                                 &ring_.is_intact[k0 + c], tx + q0 + c, ty + q0 + c, tz + q0 + c, hb + q0 + c,
                                 tt + q0 + c);
        };
        for (std::size_t c = 0; c < lo; ++c) one.template operator()<Real>(c, ring_.partner(o + c, slot));
        for (std::size_t c = lo; c < c_end; c += W) one.template operator()<B>(c, o + c + off);
        for (std::size_t c = c_end; c < n; ++c) one.template operator()<Real>(c, ring_.partner(o + c, slot));
      }
      Real sum_t = 0;
      std::size_t cnt = 0;
      for (std::size_t c = 0; c < n; ++c)
        for (std::size_t s = 0; s < 2; ++s)
          if (hb[s * n + c] != 0) sum_t -= tt[s * n + c], ++cnt;  // hoop tension: the pull on B towards A
      if (cnt == 0) continue;
      const Real mean_t = sum_t / static_cast<Real>(cnt);
      for (std::size_t s = 0; s < 2; ++s) {
        const std::size_t k0 = ring_.slot_index(o, s + 1), q0 = s * n, c_end = n / W * W;
        auto shift = [&]<class T>(std::size_t c) {
          interrow_hoop_shift<T>(mean_t, tx + q0 + c, ty + q0 + c, tz + q0 + c, hb + q0 + c, &ring_.fs_x[k0 + c],
                                 &ring_.fs_y[k0 + c], &ring_.fs_z[k0 + c]);
        };
        for (std::size_t c = 0; c < c_end; c += W) shift.template operator()<B>(c);
        for (std::size_t c = c_end; c < n; ++c) shift.template operator()<Real>(c);
      }
    }
  });
}
template void Membrane::relieve_interrow_shear_hoop<k::SimdTag>();
template void Membrane::relieve_interrow_shear_hoop<k::ScalarTag>();

void Membrane::update(bool ball_forces) {
  auto& ps = sim_->particles();
  // End rings clamped to the platens (D10), skirts moving with them.
  const auto& wb = sim_->wall(geom_.bottom_wall);
  const auto& wt = sim_->wall(geom_.top_wall);
  const std::size_t n = grid_.cols, last = begin_ + (grid_.rows - 1) * n;
  const Real vt = prm_.top_ring_follows_platen ? wt.vz : 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    ps.vx[begin_ + j] = ps.vy[begin_ + j] = 0, ps.vz[begin_ + j] = wb.vz;
    ps.vx[last + j] = ps.vy[last + j] = 0, ps.vz[last + j] = vt;
  }
  if (prm_.has_skirts) {
    sim_->set_wall_velocity(skirt_[0], {0, 0, wb.vz});
    sim_->set_wall_velocity(skirt_[1], {0, 0, wt.vz});
  }
  update_geometry();
  if (ball_forces) apply_forces();
  relieve_hoop_tension();  // (radii only: the row forces above and in the ring kernel do not read them)
  if (prm_.interrow_shear_hoop_relief && ring_.latex_interrow) relieve_interrow_shear_hoop();
}

Real Membrane::sheet_depth(std::size_t mb, std::size_t sb) const {
  const auto& ps = sim_->particles();
  const std::size_t n = grid_.cols, K = grid_.rows;
  if (ps.z[mb] < z_bottom() || ps.z[mb] > z_top()) return -std::numeric_limits<Real>::infinity();
  const std::size_t local = mb - begin_, row = local / n, col = local % n;
  if (row == 0 || row + 1 >= K) return -std::numeric_limits<Real>::infinity();  // end rings: clamped
  std::size_t u0 = 0, u1 = 0, d0 = 0, d1 = 0;                                   // RingGrid indices (relative to begin_)
  grid_.up_neighbours(row, col, u0, u1);
  grid_.down_neighbours(row, col, d0, d1);
  u0 += begin_, u1 += begin_, d0 += begin_, d1 += begin_;
  const std::size_t e = begin_ + grid_.index(row, static_cast<std::ptrdiff_t>(col) + 1);
  const std::size_t w = begin_ + grid_.index(row, static_cast<std::ptrdiff_t>(col) - 1);
  const auto at = [&](std::size_t q) { return P3{ps.x[q], ps.y[q], ps.z[q]}; };
  const auto mean = [&](std::size_t a, std::size_t b) {
    return P3{0.5 * (ps.x[a] + ps.x[b]), 0.5 * (ps.y[a] + ps.y[b]), 0.5 * (ps.z[a] + ps.z[b])};
  };
  return membrane::sheet_depth(at(mb), at(sb), at(w), at(e), mean(u0, u1), mean(d0, d1));
}

Real Membrane::radial_strain_rate() const {
  const auto& ps = sim_->particles();
  const Real zb = z_bottom(), zt = z_top();
  Real num = 0, den = 0;
  for (std::size_t i = begin_; i < begin_ + grid_.size(); ++i) {
    if (ps.z[i] < zb || ps.z[i] > zt) continue;
    num += ps.x[i] * ps.vx[i] + ps.y[i] * ps.vy[i];
    den += ps.x[i] * ps.x[i] + ps.y[i] * ps.y[i];
  }
  return den > 0 ? num / den : 0.0;
}

std::vector<Real> Membrane::row_penetration_depths() const {
  const auto& ps = sim_->particles();
  std::vector<Real> out(grid_.rows, -std::numeric_limits<Real>::infinity());
  for_each_sample_contact([&](std::size_t, std::size_t mb, std::size_t sb) {
    Real& d = out[(mb - begin_) / grid_.cols];
    d = std::max(d, sheet_depth(mb, sb) / ps.radius[mb]);
  });
  return out;
}

Real Membrane::max_penetration_depth() const {
  const std::vector<Real> rows = row_penetration_depths();
  return rows.empty() ? -std::numeric_limits<Real>::infinity() : *std::max_element(rows.begin(), rows.end());
}

Real Membrane::row_hoop_tension(std::size_t row) const {
  const Real g = rows_[row].geom.mean_gap;
  return (g > 0 ? ring_.k_t() : ring_.k_n()) * g;
}

std::vector<MonitorEvent> Membrane::check_health() {
  std::vector<MonitorEvent> out;
  const auto& ps = sim_->particles();
  const std::uint64_t step = sim_->step_count();
  const std::size_t n = grid_.cols, K = grid_.rows;
  for (std::size_t row = 0; row < K; ++row) {
    const RowState& st = rows_[row];
    const Real rm = st.geom.r_mean;
    if (st.geom.radial_scatter > rm)
      out.push_back({MonitorEvent::radial_scatter, step, row, ps.id[begin_ + row * n], st.geom.radial_scatter, rm});
    if (st.geom.max_gap > 2 * rm)
      out.push_back(
          {MonitorEvent::gap, step, row, ps.id[begin_ + row * n + st.geom.max_gap_col], st.geom.max_gap, 2 * rm});
    if (st.geom.is_self_intersecting)
      out.push_back({MonitorEvent::self_intersection, step, row, ps.id[begin_ + row * n], 0, 0});
  }
  // Penetration (Fig. 4a): a membrane ball between the platen faces that has entered the sample, i.e.
  // a sample sphere it touches lies beyond the sleeve at the ball, by more than penetration_depth_limit
  // (10 %) of the ball's radius (a healthy membrane ball lies outside the spheres it confines). "Beyond"
  // is membrane::sheet_depth (row_reductions.hpp): beyond the local sheet plane (the lattice normal,
  // outward by the ring array's orientation) of the ball over whose patch the sphere's centre lies.
  // History of the measure: until 2026-12-15 the radial distance alone, which fired on a healthy fold
  // of a barrelled membrane (fig7_p8, 8 MPa, 15 % strain: a sphere resting on a ball from above, 1.7 mm
  // higher and 0.12 mm further out, where the next rows step out by 1.3 mm over 0.3 mm of height); until
  // 2026-12-17 the sheet plane with its normal oriented away from the row's centre, which flipped where a
  // fold of rows sliding over each other tilts the sheet past horizontal, and stopped fig7_p12 at 11-14 %
  // strain on spheres resting on folds from above, inside the sleeve (docs/membrane_fidelity.md).
  // The tolerance is for a ball level with a sphere centre in a surface void of a dilated sample.
  // (Validation case 5's far too soft membrane is caught by the overlap test below: a ball pressed
  // 0.36 mm into a sphere, half the smaller radius being 0.33 mm; its sheet measure peaks at -0.05 r_m,
  // the same under the old normal and this one.) Balls beyond the platens
  // rest on the skirts and may touch a corner sphere from above or below: they are not tested.
  {
    const auto& pl = sim_->pairs();
    for_each_sample_contact([&](std::size_t c, std::size_t mb, std::size_t sb) {
      // A membrane ball pressed into a sphere (or platen-corner sphere) by more than half the smaller
      // radius: the Fig. 4a failure on its way in, caught here before the engine's overlap limit
      // (the same 0.5) so that the diagnosis names the membrane.
      const Real r_min = std::min(ps.radius[mb], ps.radius[sb]);
      if (pl.overlap[c] > 0.5 * r_min) {
        out.push_back({MonitorEvent::penetration, step, (mb - begin_) / n, ps.id[mb], pl.overlap[c], 0.5 * r_min});
        return;
      }
      const Real depth = sheet_depth(mb, sb);  // -inf where not tested
      const Real limit = prm_.penetration_depth_limit * ps.radius[mb];
      if (depth > limit) out.push_back({MonitorEvent::penetration, step, (mb - begin_) / n, ps.id[mb], depth, limit});
    });
  }
  // Penetration (sample side): a sample sphere centre outside the polygon of the nearest row. Nearest
  // at the sphere's azimuth, not by mean z: in shear the rows tilt and slope (by 1.6 mm against a
  // row pitch of 1.3 mm at the azimuth of a false alarm seen in fig7_p8, 8 MPa, 13.9 % strain, the
  // sphere inside rows 75-76 there but outside row 74, the nearest by mean z). So among the rows
  // within 3 of the nearest by mean z, the one whose ball nearest in azimuth (about the row's centre)
  // is nearest in z.
  const Real zb = z_bottom(), zt = z_top();
  const Real cos_half = det::cos(std::numbers::pi / static_cast<Real>(n));
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (i >= begin_ && i < begin_ + grid_.size()) continue;
    if (ps.z[i] < zb || ps.z[i] > zt) continue;
    std::size_t lo = 0, hi = K - 1;
    while (hi - lo > 1) {
      const std::size_t mid = (lo + hi) / 2;
      (rows_[mid].geom.z_mean <= ps.z[i] ? lo : hi) = mid;
    }
    const std::size_t near =
        std::fabs(rows_[lo].geom.z_mean - ps.z[i]) <= std::fabs(rows_[hi].geom.z_mean - ps.z[i]) ? lo : hi;
    {
      const RowState& st = rows_[near];
      if (norm2d(ps.x[i] - st.geom.cx, ps.y[i] - st.geom.cy) < st.geom.radial_min * cos_half)
        continue;  // inside the inscribed circle of the nearest row by mean z: cheap reject
    }
    std::size_t row = near;
    Real best_dz = std::numeric_limits<Real>::infinity();
    for (std::size_t r = near >= 3 ? near - 3 : 0; r <= std::min(K - 1, near + 3); ++r) {
      const RowState& st = rows_[r];
      const Real ux = ps.x[i] - st.geom.cx, uy = ps.y[i] - st.geom.cy;
      const std::size_t o = begin_ + r * n;
      std::size_t jb = 0;
      Real cb = -std::numeric_limits<Real>::infinity();
      for (std::size_t j = 0; j < n; ++j) {  // max cos of the azimuth difference
        const Real vx = ps.x[o + j] - st.geom.cx, vy = ps.y[o + j] - st.geom.cy;
        const Real c = (ux * vx + uy * vy) / (norm2d(vx, vy) + 1e-300);
        if (c > cb) cb = c, jb = j;
      }
      const Real dz = std::fabs(ps.z[o + jb] - ps.z[i]);
      if (dz < best_dz) best_dz = dz, row = r;
    }
    const RowState& st = rows_[row];
    const Real dx = ps.x[i] - st.geom.cx, dy = ps.y[i] - st.geom.cy;
    const Real rho = norm2d(dx, dy);
    if (rho < st.geom.radial_min * cos_half) continue;
    // Inside that row's polygon, or either neighbour's: where the sleeve folds, rows cross in height at
    // the sphere's azimuth and the sleeve at its height is two or three rows, the reversed one inside
    // the others (fig7_p12 at 14.3 %: a sphere 1.05 mm "outside" row 69). A sphere that has passed
    // through the sleeve is outside all of them.
    const auto in_row = [&](std::size_t r) {
      const std::size_t o = begin_ + r * n;
      bool in = false;
      for (std::size_t j = 0, q = n - 1; j < n; q = j++) {
        const Real yj = ps.y[o + j], yq = ps.y[o + q], xj = ps.x[o + j], xq = ps.x[o + q];
        if ((yj > ps.y[i]) != (yq > ps.y[i]) && ps.x[i] < (xq - xj) * (ps.y[i] - yj) / (yq - yj) + xj) in = !in;
      }
      return in;
    };
    const bool inside = in_row(row) || (row > 0 && in_row(row - 1)) || (row + 1 < K && in_row(row + 1));
    if (!inside) out.push_back({MonitorEvent::penetration, step, row, ps.id[i], rho - st.geom.radial_min, 0});
  }
  return out;
}

}  // namespace dem::membrane
