// Bond list storage, installation, id -> index mapping, the compute_bonds phase and its bookkeeping.
#include "dem/core/bond_store.hpp"
#include <algorithm>
#include <cmath>
#include <string>
#include <unordered_map>
#include "dem/kernels/exec.hpp"

namespace dem::core {

namespace k = dem::kernels;

namespace {
void require(bool ok, const std::string& msg) {
  if (!ok) throw InvalidInput(msg);
}
}  // namespace

const char* to_string(BreakMode m) noexcept {
  switch (m) {
    case BreakMode::tension: return "tension";
    case BreakMode::shear: return "shear";
    case BreakMode::bending: return "bending";
    case BreakMode::twisting: return "twisting";
    default: return "none";
  }
}

BondStore::~BondStore() { sim_->remove_force_module(*this); }

void BondStore::attach() {
  if (attached_) return;
  sim_->add_force_module(*this);  // switches has_applied_forces on
  attached_ = true;
}

std::size_t BondStore::push_bond(Index a, Index b, BondKind kd) {
  const ParticleStore& ps = sim_->particles();
  require(a < ps.size() && b < ps.size() && a != b,
          "bond (" + std::to_string(a) + ", " + std::to_string(b) + "): ids must be distinct existing particles");
  const std::uint64_t key = Simulation::id_pair_key(a, b);
  auto it = std::lower_bound(keys_sorted_.begin(), keys_sorted_.end(), key);
  require(it == keys_sorted_.end() || *it != key,
          "bond (" + std::to_string(a) + ", " + std::to_string(b) + "): this pair is already bonded");
  keys_sorted_.insert(it, key);
  id_a.push_back(a), id_b.push_back(b), kind.push_back(kd), is_intact.push_back(1);
  i.push_back(0), j.push_back(0);
  for_each_real_field(*this, [](const char*, auto& v) { v.push_back(Real(0)); });
  mode.push_back(BreakMode::none);
  ++n_intact_;
  ++n_intact_kind_[static_cast<int>(kd)];
  dirty_ = true;
  attach();
  return size() - 1;
}

std::size_t BondStore::add_contact_bond(Index a, Index b, ContactBondStrength strength, ContactBondStiffness st) {
  require(strength.f_n_c >= 0 && strength.f_s_c >= 0, "add_contact_bond: strengths must be >= 0");
  const ParticleStore& ps = sim_->particles();
  require(a < ps.size() && b < ps.size(), "add_contact_bond: no such particle id");
  const Index ia = ps.index_of(a), ib = ps.index_of(b);
  const std::size_t c = push_bond(a, b, BondKind::contact);
  k_n[c] = st.k_n >= 0 ? st.k_n : k::series_stiffness(ps.k_n[ia], ps.k_n[ib]);
  k_s[c] = st.k_s >= 0 ? st.k_s : k::series_stiffness(ps.k_s[ia], ps.k_s[ib]);
  mu[c] = st.mu >= 0 ? st.mu : std::min(ps.mu[ia], ps.mu[ib]);
  strength_n[c] = strength.f_n_c, strength_s[c] = strength.f_s_c;
  const std::uint64_t key = Simulation::id_pair_key(a, b);
  sim_->exclude_pairs(std::span<const std::uint64_t>(&key, 1));
  return c;
}

std::size_t BondStore::add_parallel_bond(Index a, Index b, const ParallelBondParams& prm) {
  require(prm.k_n_bar >= 0 && prm.k_s_bar >= 0 && prm.sigma_c >= 0 && prm.tau_c >= 0,
          "add_parallel_bond: stiffness and strengths must be >= 0");
  const ParticleStore& ps = sim_->particles();
  require(a < ps.size() && b < ps.size(), "add_parallel_bond: no such particle id");
  const Real rb =
      prm.r_bar > 0 ? prm.r_bar : prm.lambda_bar * std::min(ps.radius[ps.index_of(a)], ps.radius[ps.index_of(b)]);
  require(rb > 0 && std::isfinite(rb), "add_parallel_bond: bond radius must be > 0 (r_bar or lambda_bar)");
  const std::size_t c = push_bond(a, b, BondKind::parallel);
  k_n[c] = prm.k_n_bar, k_s[c] = prm.k_s_bar, r_bar[c] = rb;
  const Real f = bond_strength_factor(a, b, prm.strength_cov, prm.strength_seed);
  strength_n[c] = f * prm.sigma_c, strength_s[c] = f * prm.tau_c;
  return c;
}

Real bond_strength_factor(Index id_a, Index id_b, Real cov, std::uint64_t seed) noexcept {
  if (!(cov > 0)) return 1;
  // splitmix64 (Steele, Lea & Flood 2014) over a counter started from the pair's key and the seed
  std::uint64_t state = Simulation::id_pair_key(id_a, id_b) ^ (seed * 0x9E3779B97F4A7C15ull + 0xD1B54A32D192ED03ull);
  const auto next = [&state]() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  };
  Real sum = 0;
  for (int k = 0; k < 12; ++k) sum += static_cast<Real>(next() >> 11) * 0x1.0p-53;  // each in [0, 1), exact
  return std::max(Real(0.1), 1 + cov * (sum - 6));
}

std::size_t BondStore::install_parallel_bonds(std::uint8_t group_a, std::uint8_t group_b, Real gap_tolerance,
                                              const ParallelBondParams& prm) {
  require(gap_tolerance >= 0 && std::isfinite(gap_tolerance), "install_parallel_bonds: gap_tolerance must be >= 0");
  const ParticleStore& ps = sim_->particles();
  const std::size_t n = ps.size();
  Real r_max = 0;
  for (std::size_t q = 0; q < n; ++q) r_max = std::max(r_max, ps.radius[q]);
  const Real h = 2 * r_max + gap_tolerance;
  if (n == 0 || !(h > 0)) return 0;
  // Hash grid of cell edge h: every candidate pair lies in adjacent cells.
  auto cell = [&](Real v) { return static_cast<std::int64_t>(std::floor(v / h)); };
  auto hash = [](std::int64_t cx, std::int64_t cy, std::int64_t cz) {
    return (static_cast<std::uint64_t>(cx) * 73856093u) ^ (static_cast<std::uint64_t>(cy) * 19349663u) ^
           (static_cast<std::uint64_t>(cz) * 83492791u);
  };
  std::unordered_map<std::uint64_t, std::vector<Index>> grid;
  auto in_groups = [&](std::size_t q) { return ps.group[q] == group_a || ps.group[q] == group_b; };
  for (std::size_t q = 0; q < n; ++q)
    if (in_groups(q)) grid[hash(cell(ps.x[q]), cell(ps.y[q]), cell(ps.z[q]))].push_back(static_cast<Index>(q));
  std::vector<std::uint64_t> found;
  for (std::size_t q = 0; q < n; ++q) {
    if (!in_groups(q)) continue;
    const std::int64_t cx = cell(ps.x[q]), cy = cell(ps.y[q]), cz = cell(ps.z[q]);
    for (std::int64_t dz = -1; dz <= 1; ++dz)
      for (std::int64_t dy = -1; dy <= 1; ++dy)
        for (std::int64_t dx = -1; dx <= 1; ++dx) {
          auto it = grid.find(hash(cx + dx, cy + dy, cz + dz));
          if (it == grid.end()) continue;
          for (Index s : it->second) {
            if (ps.id[s] <= ps.id[q]) continue;
            const bool groups_ok = (ps.group[q] == group_a && ps.group[s] == group_b) ||
                                   (ps.group[q] == group_b && ps.group[s] == group_a);
            if (!groups_ok) continue;
            const Real ex = ps.x[s] - ps.x[q], ey = ps.y[s] - ps.y[q], ez = ps.z[s] - ps.z[q];
            const Real gap = std::sqrt(ex * ex + ey * ey + ez * ez) - ps.radius[q] - ps.radius[s];
            if (gap <= gap_tolerance) found.push_back(Simulation::id_pair_key(ps.id[q], ps.id[s]));
          }
        }
  }
  std::sort(found.begin(), found.end());
  found.erase(std::unique(found.begin(), found.end()), found.end());  // hash collisions may repeat cells
  std::size_t added = 0;
  for (std::uint64_t key : found) {
    if (std::binary_search(keys_sorted_.begin(), keys_sorted_.end(), key)) continue;
    add_parallel_bond(static_cast<Index>(key >> 32), static_cast<Index>(key & 0xFFFFFFFFu), prm);
    ++added;
  }
  return added;
}

k::BondView BondStore::view() {
  k::BondView v{};
  v.n_bonds = size(), v.i = i.data(), v.j = j.data(), v.kind = kind.data(), v.is_intact = is_intact.data();
  v.mode = mode.data();
#define DEM_X(name, doc) v.name = name.data();
  DEM_BOND_REAL_FIELDS(DEM_X)
#undef DEM_X
  return v;
}

void BondStore::reindex() {
  const ParticleStore& ps = sim_->particles();
  const std::size_t n = ps.size(), m = size();
  for (std::size_t c = 0; c < m; ++c) i[c] = ps.index_of(id_a[c]), j[c] = ps.index_of(id_b[c]);
  // CSR by particle: for each particle its bonds in bond order (as A and as B interleaved by index).
  adj_row_.assign(n + 1, 0);
  for (std::size_t c = 0; c < m; ++c) ++adj_row_[i[c] + 1], ++adj_row_[j[c] + 1];
  for (std::size_t q = 0; q < n; ++q) adj_row_[q + 1] += adj_row_[q];
  adj_entry_.resize(2 * m);
  std::vector<Index> fill(adj_row_.begin(), adj_row_.end() - 1);
  for (std::size_t c = 0; c < m; ++c) {
    adj_entry_[fill[i[c]]++] = static_cast<Index>(2 * c);
    adj_entry_[fill[j[c]]++] = static_cast<Index>(2 * c + 1);
  }
  for (auto* v : {&bfx, &bfy, &bfz, &btx, &bty, &btz}) v->assign(n, Real(0));
  indexed_rebuilds_ = sim_->n_rebuilds();
  indexed_n_ = n;
  dirty_ = false;
}

void BondStore::compute() {
  if (!sim_->params().has_applied_forces) {
    // Someone replaced the parameters since attach(): without the applied arrays the bond forces would
    // be silently ignored. The switch is read at run time by the gather (not a compiled feature).
    SimParams p = sim_->params();
    p.has_applied_forces = true;
    sim_->set_params(p);
  }
  ParticleStore& ps = sim_->particles();
  const SimParams& prm = sim_->params();
  // Re-sorts happen only inside neighbour rebuilds, so indices are refreshed after each rebuild.
  if (dirty_ || indexed_rebuilds_ != sim_->n_rebuilds() || indexed_n_ != ps.size()) reindex();
  const std::size_t m = size();
  const k::BodyView body{ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(), ps.vy.data(),
                         ps.vz.data(), ps.wx.data(), ps.wy.data(), ps.wz.data(), ps.radius.data()};
  const k::BondView bv = view();
  const Real dt = prm.dt;
  const bool rot = prm.has_rotation;
  // 1. all bond forces, 2. all breakage checks, 3. all removals (serial, bond order): the outcome does
  // not depend on iteration order or thread count (docs/model.md §7.4).
  k::for_each_block(m, grain_bonds, [&](k::BlockRange r) {
    if (rot) k::compute_bond_forces_simd<true>(r, body, bv, dt);
    else k::compute_bond_forces_simd<false>(r, body, bv, dt);
  });
  k::for_each_block(m, grain_bonds, [&](k::BlockRange r) { k::check_bond_breakage(r, bv); });
  Real released = 0;
  for (std::size_t c = 0; c < m; ++c) {
    if (mode[c] == BreakMode::none) continue;
    BreakRecord rec;
    rec.step = sim_->step_count();
    rec.mode = mode[c];
    rec.bond = c;
    rec.id_a = id_a[c], rec.id_b = id_b[c];
    {
      const Index a = i[c], b = j[c];
      const Real ex = ps.x[b] - ps.x[a], ey = ps.y[b] - ps.y[a], ez = ps.z[b] - ps.z[a];
      const Real d = std::sqrt(ex * ex + ey * ey + ez * ez);
      const Real s = d > 0 ? (ps.radius[a] - 0.5 * overlap[c]) / d : Real(0);
      rec.x = ps.x[a] + s * ex, rec.y = ps.y[a] + s * ey, rec.z = ps.z[a] + s * ez;
    }
    is_intact[c] = 0;
    --n_intact_;
    --n_intact_kind_[static_cast<int>(kind[c])];
    // Parallel bond: force, moment and stiffness removed at once. Contact bond: becomes an ordinary
    // contact; if it is open (U_n < 0: the tensile force is dropped at once) it carries nothing.
    const bool drop_all = kind[c] == BondKind::parallel || overlap[c] < 0;
    if (drop_all) {
      rec.energy = e_elastic[c];
      released += e_elastic[c];
      for (auto* v : {&fn_bar, &fs_x, &fs_y, &fs_z, &mn_bar, &ms_x, &ms_y, &ms_z, &n_x,  &n_y,      &n_z,
                      &f_x,    &f_y,  &f_z,  &ti_x, &ti_y,   &ti_z, &tj_x, &tj_y, &tj_z, &e_elastic})
        (*v)[c] = 0;
    }
    log_.push_back(rec);
  }
  // 4. per-particle gather in a fixed order, then into the store's applied arrays.
  const k::BondAdjacency adj{adj_row_.data(), adj_entry_.data()};
  const k::BondResultantView out{bfx.data(), bfy.data(), bfz.data(), btx.data(), bty.data(), btz.data()};
  k::for_each_block(ps.size(), prm.grain_particles, [&](k::BlockRange r) {
    if (rot) k::gather_bond_forces<true>(r, adj, bv, out);
    else k::gather_bond_forces<false>(r, adj, bv, out);
    for (std::size_t q = r.begin; q < r.end; ++q) {
      ps.ax[q] += bfx[q], ps.ay[q] += bfy[q], ps.az[q] += bfz[q];
      ps.atx[q] += btx[q], ps.aty[q] += bty[q], ps.atz[q] += btz[q];
    }
  });
  // 5. energy terms (fixed-block reduction, serial combine), only with track_energy.
  if (prm.track_energy) {
    struct E {
      Real el = 0, slip = 0;
    };
    const E e = k::reduce_blocks(
        m, grain_bonds, E{},
        [&](k::BlockRange r) {
          E part;
          for (std::size_t c = r.begin; c < r.end; ++c) part.el += e_elastic[c], part.slip += e_slip[c];
          return part;
        },
        [](E a, const E& b) {
          return E{a.el + b.el, a.slip + b.slip};
        });
    elastic_ = e.el, released_step_ = released, slip_step_ = e.slip;
  }
}

void BondStore::book_energy(Simulation& sim, const InternalForces& in) {
  EnergyLedger& led = sim.energy_ledger();
  led.elastic_bonds += elastic_;
  led.released_bonds += released_step_;
  led.dissipated_friction += slip_step_;
  const std::size_t n = std::min(in.fx.size(), bfx.size());
  for (std::size_t q = 0; q < n; ++q) {
    in.fx[q] += bfx[q], in.fy[q] += bfy[q], in.fz[q] += bfz[q];
    in.tx[q] += btx[q], in.ty[q] += bty[q], in.tz[q] += btz[q];
  }
}

void BondStore::add_stiffness(std::span<Real> k_tr, std::span<Real> k_rot) const {
  const ParticleStore& ps = sim_->particles();
  for (std::size_t c = 0; c < size(); ++c) {
    const Index a = ps.index_of(id_a[c]), b = ps.index_of(id_b[c]);
    const Real ex = ps.x[b] - ps.x[a], ey = ps.y[b] - ps.y[a], ez = ps.z[b] - ps.z[a];
    const Real u_n = ps.radius[a] + ps.radius[b] - std::sqrt(ex * ex + ey * ey + ez * ez);
    const Real la = ps.radius[a] - 0.5 * u_n, lb = ps.radius[b] - 0.5 * u_n;
    Real kt = 0, kr_a = 0, kr_b = 0;
    if (kind[c] == BondKind::contact) {
      if (!is_intact[c] && u_n < 0) continue;  // an open broken contact bond has no stiffness
      kt = k_n[c] + k_s[c];
      kr_a = k_s[c] * la * la, kr_b = k_s[c] * lb * lb;
    } else {
      if (!is_intact[c]) continue;
      const k::BondSection sec = k::bond_section(r_bar[c]);
      kt = (k_n[c] + k_s[c]) * sec.area;  // §4.7
      const Real kr0 = k_n[c] * sec.inertia + k_s[c] * sec.polar;
      kr_a = kr0 + k_s[c] * sec.area * la * la, kr_b = kr0 + k_s[c] * sec.area * lb * lb;
    }
    k_tr[a] += kt, k_tr[b] += kt;
    k_rot[a] += kr_a, k_rot[b] += kr_b;
  }
}

}  // namespace dem::core
