// The DEM time loop, neighbour search, history merge, timestep estimate and variant dispatch.
#include "dem/core/simulation.hpp"
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <sstream>
#include <type_traits>
#include <utility>
#include "dem/kernels/exec.hpp"
#include "dem/kernels/integrate.hpp"

namespace dem::core {

namespace k = dem::kernels;

namespace {
std::array<Real, 3> unit(std::array<Real, 3> v, const char* what) {
  const Real n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(n > 0) || !std::isfinite(n)) throw InvalidInput(std::string(what) + ": direction must be finite, non-zero");
  return {v[0] / n, v[1] / n, v[2] / n};
}
void require(bool ok, const std::string& msg) {
  if (!ok) throw InvalidInput(msg);
}
std::string num(Real v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
std::uint64_t pair_key(Index a, Index b) { return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b); }
void check_contact_law(const SimParams& p) {
  require(static_cast<std::size_t>(p.contact_law) < ContactModels::size,
          "contact_law = " + std::to_string(static_cast<int>(p.contact_law)) + " is not a compiled contact law");
  if (p.contact_law == ContactLawKind::hertz_mindlin) {
    const auto& h = p.hertz_mindlin;
    require(h.youngs_modulus > 0 && std::isfinite(h.youngs_modulus),
            "hertz_mindlin.youngs_modulus = " + num(h.youngs_modulus) + " is invalid (allowed: finite, > 0)");
    require(h.poisson_ratio >= 0 && h.poisson_ratio < 0.5,
            "hertz_mindlin.poisson_ratio = " + num(h.poisson_ratio) + " is invalid (allowed: [0, 0.5))");
    require(h.restitution > 0 && h.restitution <= 1,
            "hertz_mindlin.restitution = " + num(h.restitution) + " is invalid (allowed: (0, 1])");
  }
  require(p.rolling.mu_r >= 0 && std::isfinite(p.rolling.mu_r),
          "rolling.mu_r = " + num(p.rolling.mu_r) + " is invalid (allowed: finite, >= 0)");
  require(p.rolling.eta_r >= 0 && p.rolling.eta_r <= 1,
          "rolling.eta_r = " + num(p.rolling.eta_r) + " is invalid (allowed: [0, 1])");
  require(!p.has_rolling() || p.has_rotation, "rolling resistance (rolling.mu_r > 0) needs has_rotation");
}
/// The scene's parameters of contact law `Law` (the one mapping of SimParams onto the laws' Params).
template <class Law> typename Law::Params law_params(const SimParams& p) {
  typename Law::Params out;
  using Model = typename Law::model_type;
  if constexpr (std::is_same_v<Model, k::LinearSpring>) out.model = k::LinearSpring::Params{p.beta_n, p.beta_s};
  else if constexpr (std::is_same_v<Model, k::HertzMindlin>) out.model = p.hertz_mindlin;
  else static_assert(sizeof(Model) == 0, "law_params: map the new model's Params from SimParams here");
  if constexpr (Law::has_rolling) out.rolling = p.rolling;
  return out;
}
/// The constant-column count and rolling history of the scene's law.
struct LawShape {
  std::size_t n_constants = 0;
  bool has_rolling = false;
};
LawShape law_shape(const SimParams& p) {
  LawShape out;
  visit_contact_law(p.contact_law, p.has_rolling(), [&]<class Law>() { out = {Law::n_constants, Law::has_rolling}; });
  return out;
}
}  // namespace

Simulation::Simulation(SimParams params) { set_params(params); }

void Simulation::set_params(const SimParams& p) {
  require(p.dt > 0 && std::isfinite(p.dt), "dt = " + num(p.dt) + " is invalid (allowed: finite, > 0)");
  require(p.skin >= 0 && std::isfinite(p.skin), "skin = " + num(p.skin) + " is invalid (allowed: finite, >= 0)");
  require(p.local_damping >= 0 && p.local_damping < 1,
          "local_damping = " + num(p.local_damping) + " is invalid (allowed: [0, 1))");
  require(p.beta_n >= 0 && p.beta_n < 1, "beta_n = " + num(p.beta_n) + " is invalid (allowed: [0, 1))");
  require(p.beta_s >= 0 && p.beta_s < 1, "beta_s = " + num(p.beta_s) + " is invalid (allowed: [0, 1))");
  for (Real g : p.gravity) require(std::isfinite(g), "gravity must be finite");
  require(p.grain_pairs >= k::kLanes && p.grain_pairs % k::kLanes == 0,
          "grain_pairs must be a positive multiple of the virtual lane count " + std::to_string(k::kLanes));
  require(p.grain_particles >= k::kLanes && p.grain_particles % k::kLanes == 0,
          "grain_particles must be a positive multiple of the virtual lane count " + std::to_string(k::kLanes));
  require(p.timestep_check_interval > 0, "timestep_check_interval must be > 0");
  check_contact_law(p);
  const bool recompute = params_.has_viscous != p.has_viscous || params_.beta_n != p.beta_n ||
                         params_.beta_s != p.beta_s || !(params_.hertz_mindlin == p.hertz_mindlin) ||
                         !(params_.rolling == p.rolling);
  // Another law (or rolling on or off) has other constant columns: the lists take them at once.
  const bool reshape = params_.contact_law != p.contact_law || params_.has_rolling() != p.has_rolling();
  params_ = p;
  select_variant();
  if (reshape) {
    reshape_contact_lists();
    set_pair_constants();
  } else if (recompute && pairs_.size() > 0) {
    set_pair_constants();
  }
}

void Simulation::reshape_contact_lists() {
  const LawShape shape = law_shape(params_);
  auto reshape = [&](auto& l) {
    const std::size_t m = l.size();
    for (std::size_t q = 0; q < l.constants.size(); ++q) {
      if (q < shape.n_constants) l.constants[q].assign(m, Real(0));
      else l.constants[q].clear();
    }
    for (auto* v : {&l.mr_x, &l.mr_y, &l.mr_z}) {  // the shear history is kept; a new rolling spring starts at 0
      if (!shape.has_rolling) v->clear();
      else if (v->size() != m) v->assign(m, Real(0));
    }
  };
  reshape(pairs_);
  reshape(wall_contacts_);
}

void Simulation::set_timestep(Real dt) {
  SimParams p = params_;
  p.dt = dt;
  set_params(p);
}

void Simulation::set_damping_frame(Real vz0, Real dvz_dz, Real dvr_dr) {
  require(std::isfinite(vz0) && std::isfinite(dvz_dz) && std::isfinite(dvr_dr), "damping frame must be finite");
  params_.damping_vz0 = vz0, params_.damping_dvz_dz = dvz_dz, params_.damping_dvr_dr = dvr_dr;
}

Block Simulation::add_particles(std::span<const ParticleSpec> specs, bool is_sortable) {
  const Block b = particles_.add_block(specs, is_sortable);
  needs_rebuild_ = true;
  return b;
}

void Simulation::exclude_group_pair(std::uint8_t a, std::uint8_t b) {
  require(a < 16 && b < 16, "exclude_group_pair: groups must be < 16");
  exclude_[a] = static_cast<std::uint16_t>(exclude_[a] | (1u << b));
  exclude_[b] = static_cast<std::uint16_t>(exclude_[b] | (1u << a));
  needs_rebuild_ = true;
}

void Simulation::exclude_pairs(std::span<const std::uint64_t> id_pair_keys) {
  if (id_pair_keys.empty()) return;
  for (std::uint64_t key : id_pair_keys) {
    const auto lo_id = static_cast<Index>(key >> 32), hi_id = static_cast<Index>(key & 0xFFFFFFFFu);
    require(lo_id < hi_id && hi_id < particles_.size(),
            "exclude_pairs: key " + std::to_string(key) + " is not (min id << 32) | max id of existing particles");
  }
  if (id_pair_keys.size() < 16) {  // a few keys (one bond at a time): sorted inserts, O(E) each
    for (std::uint64_t key : id_pair_keys) {
      auto it = std::lower_bound(excluded_pairs_.begin(), excluded_pairs_.end(), key);
      if (it == excluded_pairs_.end() || *it != key) excluded_pairs_.insert(it, key);
    }
  } else {
    excluded_pairs_.insert(excluded_pairs_.end(), id_pair_keys.begin(), id_pair_keys.end());
    std::sort(excluded_pairs_.begin(), excluded_pairs_.end());
    excluded_pairs_.erase(std::unique(excluded_pairs_.begin(), excluded_pairs_.end()), excluded_pairs_.end());
  }
  has_pair_exclusion_.resize(particles_.size(), 0);
  for (std::uint64_t key : id_pair_keys) {
    has_pair_exclusion_[key >> 32] = 1;
    has_pair_exclusion_[key & 0xFFFFFFFFu] = 1;
  }
  needs_rebuild_ = true;
}

// --- walls ------------------------------------------------------------------------------------------
namespace {
void check_wall_material(Real k_n, Real k_s, Real mu, const std::string& name) {
  require(k_n >= 0 && std::isfinite(k_n), "wall '" + name + "': k_n = " + num(k_n) + " is invalid (allowed: >= 0)");
  require(k_s >= 0 && std::isfinite(k_s), "wall '" + name + "': k_s = " + num(k_s) + " is invalid (allowed: >= 0)");
  require(mu >= 0 && std::isfinite(mu), "wall '" + name + "': mu = " + num(mu) + " is invalid (allowed: >= 0)");
}
}  // namespace

std::size_t Simulation::add_plane(std::array<Real, 3> point, std::array<Real, 3> normal, Real k_n, Real k_s, Real mu,
                                  std::string name) {
  check_wall_material(k_n, k_s, mu, name);
  const auto n = unit(normal, "plane normal");
  k::WallGeom g;
  g.kind = k::WallKind::plane;
  g.px = point[0], g.py = point[1], g.pz = point[2];
  g.nx = n[0], g.ny = n[1], g.nz = n[2];
  walls_.push_back(g);
  wall_props_.push_back(WallProps{std::move(name), k_n, k_s, mu});
  wall_enabled_.push_back(true);
  needs_rebuild_ = true;
  return walls_.size() - 1;
}

std::size_t Simulation::add_disc(std::array<Real, 3> centre, std::array<Real, 3> normal, Real radius, Real k_n,
                                 Real k_s, Real mu, std::string name) {
  require(radius > 0 && std::isfinite(radius), "disc '" + name + "': radius = " + num(radius) + " (allowed: > 0)");
  const std::size_t w = add_plane(centre, normal, k_n, k_s, mu, std::move(name));
  walls_[w].kind = k::WallKind::disc;
  walls_[w].radius = radius;
  return w;
}

std::size_t Simulation::add_cylinder(std::array<Real, 3> point, std::array<Real, 3> axis, Real radius, Real k_n,
                                     Real k_s, Real mu, std::string name) {
  require(radius > 0 && std::isfinite(radius), "cylinder '" + name + "': radius = " + num(radius) + " (allowed: > 0)");
  const std::size_t w = add_plane(point, axis, k_n, k_s, mu, std::move(name));
  walls_[w].kind = k::WallKind::cylinder;
  walls_[w].radius = radius;
  return w;
}

std::size_t Simulation::add_cylinder_outer(std::array<Real, 3> point, std::array<Real, 3> axis, Real radius,
                                           Real length, Real k_n, Real k_s, Real mu, std::string name) {
  require(radius > 0 && std::isfinite(radius),
          "outer cylinder '" + name + "': radius = " + num(radius) + " (allowed: > 0)");
  require(std::isfinite(length), "outer cylinder '" + name + "': length must be finite");
  const std::size_t w = add_plane(point, axis, k_n, k_s, mu, std::move(name));
  walls_[w].kind = k::WallKind::cylinder_outer;
  walls_[w].radius = radius;
  walls_[w].length = length;
  return w;
}

void Simulation::set_wall_velocity(std::size_t w, std::array<Real, 3> v) {
  require(w < walls_.size(), "set_wall_velocity: no wall " + std::to_string(w));
  for (Real c : v) require(std::isfinite(c), "wall velocity must be finite");
  walls_[w].vx = v[0], walls_[w].vy = v[1], walls_[w].vz = v[2];
}

void Simulation::set_wall_material(std::size_t w, Real k_n, Real k_s, Real mu) {
  require(w < walls_.size(), "set_wall_material: no wall " + std::to_string(w));
  check_wall_material(k_n, k_s, mu, wall_props_[w].name);
  wall_props_[w].k_n = k_n, wall_props_[w].k_s = k_s, wall_props_[w].mu = mu;
  needs_rebuild_ = true;  // the contact constants are set at the rebuild
}

void Simulation::set_wall_plane_group(std::size_t w, int group) {
  require(w < walls_.size(), "set_wall_plane_group: no wall " + std::to_string(w));
  require(walls_[w].kind == k::WallKind::disc,
          "set_wall_plane_group: wall '" + wall_props_[w].name + "' is not a disc");
  require(group >= -1 && group <= 255,
          "set_wall_plane_group: group = " + std::to_string(group) + " (allowed: -1..255)");
  walls_[w].plane_group = group;
  needs_rebuild_ = true;
}

void Simulation::set_wall_radius(std::size_t w, Real radius) {
  require(w < walls_.size(), "set_wall_radius: no wall " + std::to_string(w));
  require(radius > 0 && std::isfinite(radius), "wall radius = " + num(radius) + " (allowed: > 0)");
  wall_props_[w].moved += std::fabs(radius - walls_[w].radius);
  walls_[w].radius = radius;
}

void Simulation::remove_wall(std::size_t w) {
  require(w < walls_.size(), "remove_wall: no wall " + std::to_string(w));
  wall_enabled_[w] = false;
  wall_props_[w].force = {0, 0, 0};
  needs_rebuild_ = true;
}

// --- neighbour search ---------------------------------------------------------------------------------
void Simulation::rebuild_neighbors() {
  ParticleStore& ps = particles_;
  const std::size_t n = ps.size();
  // 1. Save history keyed by ids (before any re-sort changes the indices).
  pair_history_.clear();
  for (std::size_t c = 0; c < pairs_.size(); ++c) {
    if (pairs_.n_x[c] == 0 && pairs_.n_y[c] == 0 && pairs_.n_z[c] == 0) continue;  // not in contact
    const Index a = ps.id[pairs_.i[c]], b = ps.id[pairs_.j[c]];
    const bool roll = !pairs_.mr_x.empty();
    pair_history_.push_back({pair_key(a, b), b > a, pairs_.fs_x[c], pairs_.fs_y[c], pairs_.fs_z[c], pairs_.n_x[c],
                             pairs_.n_y[c], pairs_.n_z[c], roll ? pairs_.mr_x[c] : 0, roll ? pairs_.mr_y[c] : 0,
                             roll ? pairs_.mr_z[c] : 0});
  }
  std::sort(pair_history_.begin(), pair_history_.end(),
            [](const HistoryRecord& l, const HistoryRecord& r) { return l.key < r.key; });
  wall_history_.clear();
  for (std::size_t c = 0; c < wall_contacts_.size(); ++c) {
    if (wall_contacts_.n_x[c] == 0 && wall_contacts_.n_y[c] == 0 && wall_contacts_.n_z[c] == 0) continue;
    const auto& wc = wall_contacts_;
    const bool roll = !wc.mr_x.empty();
    wall_history_.push_back({(static_cast<std::uint64_t>(ps.id[wc.p[c]]) << 32) | wc.w[c], true, wc.fs_x[c], wc.fs_y[c],
                             wc.fs_z[c], wc.n_x[c], wc.n_y[c], wc.n_z[c], roll ? wc.mr_x[c] : 0, roll ? wc.mr_y[c] : 0,
                             roll ? wc.mr_z[c] : 0});
  }
  std::sort(wall_history_.begin(), wall_history_.end(),
            [](const HistoryRecord& l, const HistoryRecord& r) { return l.key < r.key; });

  // 2. Cell grid: cell edge h >= 2 r_max + skin, so every candidate pair lies in adjacent cells.
  std::array<Real, 3> lo{0, 0, 0}, hi{0, 0, 0};
  Real r_max = 0;
  if (n > 0) {
    lo = {ps.x[0], ps.y[0], ps.z[0]};
    hi = lo;
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(ps.x[i]) || !std::isfinite(ps.y[i]) || !std::isfinite(ps.z[i])) {
        std::ostringstream os;
        os << "step " << step_ << ": particle id " << ps.id[i] << " has a non-finite position (NaN/Inf)";
        throw NumericalError(os.str());
      }
      lo = {std::min(lo[0], ps.x[i]), std::min(lo[1], ps.y[i]), std::min(lo[2], ps.z[i])};
      hi = {std::max(hi[0], ps.x[i]), std::max(hi[1], ps.y[i]), std::max(hi[2], ps.z[i])};
      r_max = std::max(r_max, ps.radius[i]);
    }
  }
  Real h = std::max(2 * r_max + params_.skin, Real(1e-12));
  for (int a = 0; a < 3; ++a)
    if (!((hi[a] - lo[a]) / h < 1e9)) {  // the cell counts below would overflow: a particle has flown off
      std::size_t far = 0;
      const auto& c = a == 0 ? ps.x : a == 1 ? ps.y : ps.z;
      Real mid = 0;  // the mean: a runaway particle is the one farthest from it
      for (std::size_t i = 0; i < n; ++i) mid += c[i] / static_cast<Real>(n);
      for (std::size_t i = 0; i < n; ++i)
        if (std::fabs(c[i] - mid) > std::fabs(c[far] - mid)) far = i;
      std::ostringstream os;
      os << "step " << step_ << ": the particles span " << hi[a] - lo[a] << " m along "
         << "xyz"[a] << " (particle id " << ps.id[far] << " at " << c[far]
         << " m): a particle has left the scene (blow-up)";
      throw NumericalError(os.str());
    }
  std::array<int, 3> dims{1, 1, 1};
  const Real max_cells = 8.0 * static_cast<Real>(n) + 1000.0;
  for (int attempt = 0; attempt < 64; ++attempt) {
    Real total = 1;
    for (int a = 0; a < 3; ++a) {
      dims[a] = static_cast<int>(std::floor((hi[a] - lo[a]) / h)) + 1;
      total *= dims[a];
    }
    if (total <= max_cells) break;
    h *= det::cbrt(total / max_cells) * 1.01;  // sparse scene: coarser cells keep memory O(N)
  }
  std::vector<std::uint32_t> cell_of(n);
  auto cell_index = [&](std::size_t i) {
    const int cx = std::min(dims[0] - 1, static_cast<int>((ps.x[i] - lo[0]) / h));
    const int cy = std::min(dims[1] - 1, static_cast<int>((ps.y[i] - lo[1]) / h));
    const int cz = std::min(dims[2] - 1, static_cast<int>((ps.z[i] - lo[2]) / h));
    return static_cast<std::uint32_t>((cz * dims[1] + cy) * dims[0] + cx);
  };
  for (std::size_t i = 0; i < n; ++i) cell_of[i] = cell_index(i);

  // 3. Spatial re-sort of sortable blocks for locality (ids keep identity).
  if (params_.sort_every_rebuilds > 0 && n_rebuilds_ % static_cast<std::uint64_t>(params_.sort_every_rebuilds) == 0)
    sort_particles(cell_of);

  // 4. Counting sort of particles into cells (serial, O(N)).
  const std::size_t n_cells = static_cast<std::size_t>(dims[0]) * dims[1] * dims[2];
  std::vector<Index> cell_start(n_cells + 1, 0), cell_items(n);
  for (std::size_t i = 0; i < n; ++i) ++cell_start[cell_of[i] + 1];
  for (std::size_t c = 0; c < n_cells; ++c) cell_start[c + 1] += cell_start[c];
  {
    std::vector<Index> fill(cell_start.begin(), cell_start.end() - 1);
    for (std::size_t i = 0; i < n; ++i) cell_items[fill[cell_of[i]]++] = static_cast<Index>(i);
  }
  build_pair_list(cell_start, cell_items, cell_of, dims);
  build_wall_list();
  set_pair_constants();

  for (std::size_t i = 0; i < n; ++i) ps.x0[i] = ps.x[i], ps.y0[i] = ps.y[i], ps.z0[i] = ps.z[i];
  for (auto& wp : wall_props_) wp.moved = 0;
  max_disp2_ = 0;
  needs_rebuild_ = false;
  ++n_rebuilds_;
}

void Simulation::sort_particles(std::vector<std::uint32_t>& cell_of) {
  ParticleStore& ps = particles_;
  std::vector<Index> perm(ps.size());
  std::iota(perm.begin(), perm.end(), Index(0));
  bool changed = false;
  for (const Block& b : ps.blocks()) {
    if (!b.is_sortable) continue;
    std::sort(
        perm.begin() + static_cast<std::ptrdiff_t>(b.begin), perm.begin() + static_cast<std::ptrdiff_t>(b.end),
        [&](Index l, Index r) { return cell_of[l] != cell_of[r] ? cell_of[l] < cell_of[r] : ps.id[l] < ps.id[r]; });
    for (std::size_t k2 = b.begin; k2 < b.end; ++k2) changed |= perm[k2] != k2;
  }
  if (!changed) return;
  ps.apply_permutation(perm);
  std::vector<std::uint32_t> sorted(cell_of.size());
  for (std::size_t k2 = 0; k2 < cell_of.size(); ++k2) sorted[k2] = cell_of[perm[k2]];
  cell_of.swap(sorted);
}

void Simulation::build_pair_list(const std::vector<Index>& cell_start, const std::vector<Index>& cell_items,
                                 const std::vector<std::uint32_t>& cell_of, std::array<int, 3> dims) {
  const ParticleStore& ps = particles_;
  const std::size_t n = ps.size();
  const std::size_t grain = params_.grain_particles;
  const std::size_t n_blocks = (n + grain - 1) / grain;
  std::vector<std::vector<Index>> block_j(n_blocks);
  std::vector<Index> count(n, 0);
  const Real skin = params_.skin;
  const bool has_pair_excl = !excluded_pairs_.empty();
  k::for_each_block(n, grain, [&](k::BlockRange r) {
    std::vector<Index>& out = block_j[r.begin / grain];
    std::vector<Index> cand;
    for (std::size_t i = r.begin; i < r.end; ++i) {
      const std::uint32_t c = cell_of[i];
      const int cx = static_cast<int>(c % static_cast<std::uint32_t>(dims[0]));
      const int cy = static_cast<int>((c / static_cast<std::uint32_t>(dims[0])) % static_cast<std::uint32_t>(dims[1]));
      const int cz = static_cast<int>(c / static_cast<std::uint32_t>(dims[0] * dims[1]));
      cand.clear();
      const std::uint16_t excl = exclude_[ps.group[i] & 0xFF];
      const bool i_excl = has_pair_excl && ps.id[i] < has_pair_exclusion_.size() && has_pair_exclusion_[ps.id[i]];
      for (int dz = -1; dz <= 1; ++dz) {
        const int z = cz + dz;
        if (z < 0 || z >= dims[2]) continue;
        for (int dy = -1; dy <= 1; ++dy) {
          const int y = cy + dy;
          if (y < 0 || y >= dims[1]) continue;
          for (int dx = -1; dx <= 1; ++dx) {
            const int x = cx + dx;
            if (x < 0 || x >= dims[0]) continue;
            const std::size_t cc = (static_cast<std::size_t>(z) * dims[1] + y) * dims[0] + x;
            for (Index s = cell_start[cc]; s < cell_start[cc + 1]; ++s) {
              const Index j = cell_items[s];
              if (j <= i) continue;
              if (ps.group[j] < 16 && (excl >> ps.group[j]) & 1u) continue;
              if (i_excl && ps.id[j] < has_pair_exclusion_.size() && has_pair_exclusion_[ps.id[j]] &&
                  std::binary_search(excluded_pairs_.begin(), excluded_pairs_.end(), pair_key(ps.id[i], ps.id[j])))
                continue;
              const Real ddx = ps.x[j] - ps.x[i], ddy = ps.y[j] - ps.y[i], ddz = ps.z[j] - ps.z[i];
              const Real cut = ps.radius[i] + ps.radius[j] + skin;
              if (ddx * ddx + ddy * ddy + ddz * ddz < cut * cut) cand.push_back(j);
            }
          }
        }
      }
      std::sort(cand.begin(), cand.end());
      count[i] = static_cast<Index>(cand.size());
      out.insert(out.end(), cand.begin(), cand.end());
    }
  });
  // Concatenate in block order; CSR rows.
  PairList& pl = pairs_;
  pl.row.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) pl.row[i + 1] = pl.row[i] + count[i];
  const std::size_t m = pl.row[n];
  const LawShape shape = law_shape(params_);
  pl.resize(m, shape.n_constants, shape.has_rolling);
  {
    std::size_t off = 0;
    for (const auto& bj : block_j) {
      std::copy(bj.begin(), bj.end(), pl.j.begin() + static_cast<std::ptrdiff_t>(off));
      off += bj.size();
    }
  }
  for (std::size_t i = 0; i < n; ++i)
    for (Index c = pl.row[i]; c < pl.row[i + 1]; ++c) pl.i[c] = static_cast<Index>(i);
  // Transposed index (pairs where the particle is second), ascending pair order.
  pl.tr_row.assign(n + 1, 0);
  for (std::size_t c = 0; c < m; ++c) ++pl.tr_row[pl.j[c] + 1];
  for (std::size_t i = 0; i < n; ++i) pl.tr_row[i + 1] += pl.tr_row[i];
  pl.tr_idx.resize(m);
  {
    std::vector<Index> fill(pl.tr_row.begin(), pl.tr_row.end() - 1);
    for (std::size_t c = 0; c < m; ++c) pl.tr_idx[fill[pl.j[c]]++] = static_cast<Index>(c);
  }
  // Merge shear history keyed by ids (parallel, each pair independent).
  const auto& hist = pair_history_;
  if (!hist.empty()) {
    k::for_each_block(m, params_.grain_pairs, [&](k::BlockRange r) {
      for (std::size_t c = r.begin; c < r.end; ++c) {
        const Index a = ps.id[pl.i[c]], b = ps.id[pl.j[c]];
        const std::uint64_t key = pair_key(a, b);
        auto it = std::lower_bound(hist.begin(), hist.end(), key,
                                   [](const HistoryRecord& h2, std::uint64_t kk) { return h2.key < kk; });
        if (it == hist.end() || it->key != key) continue;
        // Stored vectors are oriented as "force on the second body"; flip if the order changed.
        const bool same = (b > a) == it->b_is_second;
        const Real s = same ? 1.0 : -1.0;
        pl.fs_x[c] = s * it->fs_x, pl.fs_y[c] = s * it->fs_y, pl.fs_z[c] = s * it->fs_z;
        pl.n_x[c] = s * it->n_x, pl.n_y[c] = s * it->n_y, pl.n_z[c] = s * it->n_z;
        if (shape.has_rolling) pl.mr_x[c] = s * it->mr_x, pl.mr_y[c] = s * it->mr_y, pl.mr_z[c] = s * it->mr_z;
      }
    });
  }
}

void Simulation::build_wall_list() {
  const ParticleStore& ps = particles_;
  const std::size_t n = ps.size();
  WallContactList& wl = wall_contacts_;
  std::vector<Index> p, w;
  wl.row.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t q = 0; q < walls_.size(); ++q) {
      if (!wall_enabled_[q]) continue;
      Real dist = 0, nx = 0, ny = 0, nz = 0;
      if (!k::wall_closest(walls_[q], ps.group[i], ps.x[i], ps.y[i], ps.z[i], dist, nx, ny, nz)) continue;
      if (dist < ps.radius[i] + params_.skin) {
        p.push_back(static_cast<Index>(i));
        w.push_back(static_cast<Index>(q));
      }
    }
    wl.row[i + 1] = static_cast<Index>(p.size());
  }
  const LawShape shape = law_shape(params_);
  wl.resize(p.size(), shape.n_constants, shape.has_rolling);
  wl.p = std::move(p);
  wl.w = std::move(w);
  for (std::size_t c = 0; c < wl.size(); ++c) {
    const std::uint64_t key = (static_cast<std::uint64_t>(ps.id[wl.p[c]]) << 32) | wl.w[c];
    auto it = std::lower_bound(wall_history_.begin(), wall_history_.end(), key,
                               [](const HistoryRecord& h2, std::uint64_t kk) { return h2.key < kk; });
    if (it == wall_history_.end() || it->key != key) continue;
    wl.fs_x[c] = it->fs_x, wl.fs_y[c] = it->fs_y, wl.fs_z[c] = it->fs_z;
    wl.n_x[c] = it->n_x, wl.n_y[c] = it->n_y, wl.n_z[c] = it->n_z;
    if (shape.has_rolling) wl.mr_x[c] = it->mr_x, wl.mr_y[c] = it->mr_y, wl.mr_z[c] = it->mr_z;
  }
}

void Simulation::set_pair_constants() {
  const ParticleStore& ps = particles_;
  const bool visc = params_.has_viscous;
  auto ball = [&](Index a) {
    return k::ContactBody{ps.k_n[a],
                          ps.k_s[a],
                          ps.mu[a],
                          1 / ps.radius[a],
                          ps.inv_mass[a] * ps.free_t[a],
                          ps.inv_inertia[a] * ps.free_r[a]};
  };
  visit_contact_law(params_.contact_law, params_.has_rolling(), [&]<class Law>() {
    const typename Law::Params prm = law_params<Law>(params_);
    PairList& pl = pairs_;
    const k::MutableConstantColumns cols = pl.constant_columns();
    k::for_each_block(pl.size(), params_.grain_pairs, [&](k::BlockRange r) {
      for (std::size_t c = r.begin; c < r.end; ++c) {
        const Index a = pl.i[c], b = pl.j[c];
        // Effective mass of the pair (a fixed ball counts as infinitely heavy).
        const Real m_eff = 1.0 / (ps.inv_mass[a] * ps.free_t[a] + ps.inv_mass[b] * ps.free_t[b] + 1e-300);
        Law::store(cols, c, Law::pair_constants(prm, k::ContactPair{ball(a), ball(b), m_eff}, visc));
      }
    });
    WallContactList& wl = wall_contacts_;
    const k::MutableConstantColumns wcols = wl.constant_columns();
    for (std::size_t c = 0; c < wl.size(); ++c) {
      const Index a = wl.p[c];
      const WallProps& wp = wall_props_[wl.w[c]];
      const k::ContactBody wall{wp.k_n, wp.k_s, wp.mu, 0, 0, 0};
      Law::store(wcols, c, Law::pair_constants(prm, k::ContactPair{wall, ball(a), ps.mass[a]}, visc));
    }
  });
}

// --- the step -------------------------------------------------------------------------------------------
template <class Law, class Features> void step_phases(Simulation& s) {
  constexpr bool kRot = Features::has_rotation;
  constexpr bool kEnergy = Features::has_energy;
  ParticleStore& ps = s.particles_;
  const SimParams& prm = s.params_;
  const Real dt = prm.dt;
  // Phase timing (off by default): lap(slot) adds the time since the previous lap to the slot.
  using clk = std::chrono::steady_clock;
  const bool timed = s.time_phases_;
  clk::time_point t_lap = timed ? clk::now() : clk::time_point{};
  auto lap = [&](double& slot) {
    if (!timed) return;
    const auto now = clk::now();
    slot += std::chrono::duration<double>(now - t_lap).count();
    t_lap = now;
  };
  Simulation::PhaseTimes& pt = s.phase_times_;
  if (s.needs_rebuild_) s.rebuild_neighbors();
  lap(pt.rebuild);

  const k::BodyView body{ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(), ps.vy.data(),
                         ps.vz.data(), ps.wx.data(), ps.wy.data(), ps.wz.data(), ps.radius.data()};
  // compute_contacts
  const k::PairView pv = s.pairs_.view();
  k::for_each_block(pv.n_pairs, prm.grain_pairs, [&](k::BlockRange r) {
    k::compute_contact_forces<Law, Features>(r, body, pv, dt, prm.viscous_no_tension);
  });
  lap(pt.contacts);
  // compute_wall_contacts
  k::WallContactView wv = s.wall_contacts_.view();
  wv.group = ps.group.data();
  k::for_each_block(wv.n_entries, prm.grain_particles, [&](k::BlockRange r) {
    k::compute_wall_forces<Law, Features>(r, body, s.walls_.data(), wv, dt, prm.viscous_no_tension);
  });
  lap(pt.walls);
  if (!s.modules_.empty()) s.run_force_modules();
  lap(pt.modules);
  // gather_forces
  const k::ResultantView out{ps.fx.data(),
                             ps.fy.data(),
                             ps.fz.data(),
                             ps.tx.data(),
                             ps.ty.data(),
                             ps.tz.data(),
                             ps.mass.data(),
                             prm.has_applied_forces ? ps.ax.data() : nullptr,
                             ps.ay.data(),
                             ps.az.data(),
                             prm.has_applied_forces ? ps.atx.data() : nullptr,
                             ps.aty.data(),
                             ps.atz.data(),
                             prm.gravity[0],
                             prm.gravity[1],
                             prm.gravity[2]};
  const k::PairAdjacency adj = s.pairs_.adjacency();
  const k::PairForces pf = s.pairs_.forces();
  const k::WallAdjacency wadj = s.wall_contacts_.adjacency();
  k::for_each_block(ps.size(), prm.grain_particles,
                    [&](k::BlockRange r) { k::gather_forces<kRot>(r, adj, pf, wadj, out); });
  lap(pt.gather);

  // Wall resultants and wall work: one serial pass in entry order (wall contacts are few, a few
  // thousand; a serial sum is deterministic and allocation-free).
  const std::size_t n_w = s.walls_.size();
  {
    for (auto& wp : s.wall_props_) wp.force = {0, 0, 0}, wp.sum_k_n = 0, wp.n_contacts = 0;
    const auto& wl = s.wall_contacts_;
    const k::ConstantColumns wcols = wl.constant_columns();
    Real work = 0;
    for (std::size_t c = 0; c < wl.size(); ++c) {
      if (wl.overlap[c] < 0) continue;
      const Index w = wl.w[c];
      WallProps& wp = s.wall_props_[w];
      wp.force[0] -= wl.f_x[c], wp.force[1] -= wl.f_y[c], wp.force[2] -= wl.f_z[c];
      wp.sum_k_n += Law::stiffness(Law::template load<Real>(wcols, c), wl.overlap[c]).k_n;
      ++wp.n_contacts;
      if constexpr (kEnergy) {
        const auto& g = s.walls_[w];
        work += (wl.f_x[c] * g.vx + wl.f_y[c] * g.vy + wl.f_z[c] * g.vz) * dt;
      }
    }
    if constexpr (kEnergy) s.ledger_.work_walls += work;
  }
  if constexpr (kEnergy) {
    struct E {
      Real el = 0, slip = 0, visc = 0;
    };
    auto sum_contacts = [&](std::size_t m, const Real* el, const Real* sl, const Real* vi) {
      return k::reduce_blocks(
          m, prm.grain_pairs, E{},
          [&](k::BlockRange r) {
            E e;
            for (std::size_t c = r.begin; c < r.end; ++c) {
              e.el += el[c], e.slip += sl[c];
              if constexpr (Features::has_viscous || Law::has_rolling) e.visc += vi[c];
            }
            return e;
          },
          [](E a, const E& b) {
            return E{a.el + b.el, a.slip + b.slip, a.visc + b.visc};
          });
    };
    const E ep =
        sum_contacts(s.pairs_.size(), s.pairs_.e_elastic.data(), s.pairs_.e_slip.data(), s.pairs_.e_visc.data());
    const E ew = sum_contacts(s.wall_contacts_.size(), s.wall_contacts_.e_elastic.data(),
                              s.wall_contacts_.e_slip.data(), s.wall_contacts_.e_visc.data());
    s.ledger_.elastic = ep.el + ew.el;
    s.ledger_.dissipated_friction += ep.slip + ew.slip;
    s.ledger_.dissipated_viscous += ep.visc + ew.visc;
  }

  lap(pt.sums);
  // integrate
  k::IntegrateView iv{ps.x.data(),      ps.y.data(),      ps.z.data(),  ps.vx.data(),       ps.vy.data(),
                      ps.vz.data(),     ps.wx.data(),     ps.wy.data(), ps.wz.data(),       ps.rot_x.data(),
                      ps.rot_y.data(),  ps.rot_z.data(),  ps.fx.data(), ps.fy.data(),       ps.fz.data(),
                      ps.tx.data(),     ps.ty.data(),     ps.tz.data(), ps.inv_mass.data(), ps.inv_inertia.data(),
                      ps.free_t.data(), ps.free_r.data(), ps.x0.data(), ps.y0.data(),       ps.z0.data()};
  iv.mass = ps.mass.data();
  if (prm.has_applied_forces) {
    iv.ax = ps.ax.data(), iv.ay = ps.ay.data(), iv.az = ps.az.data();
    iv.atx = ps.atx.data(), iv.aty = ps.aty.data(), iv.atz = ps.atz.data();
    auto& ia = s.internal_;
    if (prm.track_energy && !s.modules_.empty() && ia[0].size() == ps.size())
      iv.ix = ia[0].data(), iv.iy = ia[1].data(), iv.iz = ia[2].data(), iv.itx = ia[3].data(), iv.ity = ia[4].data(),
      iv.itz = ia[5].data();
  }
  iv.gx = prm.gravity[0], iv.gy = prm.gravity[1], iv.gz = prm.gravity[2];
  iv.frame_vz0 = prm.damping_vz0, iv.frame_dvz_dz = prm.damping_dvz_dz, iv.frame_dvr_dr = prm.damping_dvr_dr;
  const Real alpha = prm.local_damping;
  const k::IntegrateStats st = k::reduce_blocks(
      ps.size(), prm.grain_particles, k::IntegrateStats{},
      [&](k::BlockRange r) { return k::integrate<kRot, kEnergy>(r, iv, dt, alpha); },
      [](k::IntegrateStats a, const k::IntegrateStats& b) {
        return k::IntegrateStats{std::max(a.max_disp2, b.max_disp2), a.work_damping + b.work_damping,
                                 a.kinetic + b.kinetic, a.work_body + b.work_body, a.work_internal + b.work_internal};
      });
  if constexpr (kEnergy) {
    s.ledger_.kinetic = st.kinetic;
    s.ledger_.dissipated_damping -= st.work_damping;
    s.ledger_.work_body += st.work_body - st.work_internal;  // internal (bond) work is strain energy
  }
  // move_walls
  Real wall_moved = 0;
  for (std::size_t q = 0; q < n_w; ++q) {
    auto& g = s.walls_[q];
    g.px += g.vx * dt, g.py += g.vy * dt, g.pz += g.vz * dt;
    s.wall_props_[q].moved += std::sqrt(g.vx * g.vx + g.vy * g.vy + g.vz * g.vz) * dt;
    if (s.wall_enabled_[q]) wall_moved = std::max(wall_moved, s.wall_props_[q].moved);
  }
  s.max_disp2_ = st.max_disp2;
  const Real d_max = std::sqrt(st.max_disp2);
  if (2 * d_max > prm.skin || d_max + wall_moved > prm.skin) s.needs_rebuild_ = true;
  ++s.step_;
  s.time_ += dt;
  lap(pt.integrate);
  if (timed) ++pt.steps;
}

template <class Law, class Features> void step_variant(Simulation& s) { step_phases<Law, Features>(s); }

namespace {
/// The compiled variants: contact models (contact_laws.hpp) x rolling x rotation x viscous x energy,
/// entry ((model * 2 + rolling) * 8 + rotation * 4 + viscous * 2 + energy); rolling without rotation
/// is refused by set_params and has no entry.
using StepFn = void (*)(Simulation&);
constexpr std::size_t kStepVariants = ContactModels::size * 2 * 8;
template <std::size_t E> constexpr StepFn step_entry() {
  constexpr std::size_t model = E / 16, feat = E % 8;
  constexpr bool rolling = (E / 8) % 2 == 1, rot = (feat & 4) != 0, visc = (feat & 2) != 0, energy = (feat & 1) != 0;
  if constexpr (rolling && !rot) return nullptr;
  else return &step_variant<contact_law_t<model, rolling>, k::ContactFeatures<rot, visc, energy>>;
}
template <std::size_t... E> constexpr std::array<StepFn, sizeof...(E)> step_table(std::index_sequence<E...>) {
  return {step_entry<E>()...};
}
}  // namespace

void Simulation::select_variant() {
  static constexpr std::array<StepFn, kStepVariants> table = step_table(std::make_index_sequence<kStepVariants>{});
  const std::size_t key = (static_cast<std::size_t>(params_.contact_law) * 2 + (params_.has_rolling() ? 1 : 0)) * 8 +
                          (params_.has_rotation ? 4 : 0) + (params_.has_viscous ? 2 : 0) +
                          (params_.track_energy ? 1 : 0);
  step_fn_ = table[key];
}

void Simulation::step() {
  step_fn_(*this);
  if (params_.check_timestep && (step_ - 1) % static_cast<std::uint64_t>(params_.timestep_check_interval) == 0)
    check_timestep();
}

void Simulation::run(std::uint64_t n_steps) {
  for (std::uint64_t s = 0; s < n_steps; ++s) step();
}

void Simulation::check_timestep() {
  const Real crit = critical_timestep();
  if (params_.dt > crit) {
    std::ostringstream os;
    os << "step " << step_ << ": timestep " << params_.dt << " s exceeds the critical estimate " << crit
       << " s (docs/model.md §4.7); use dt <= " << 0.8 * crit << " (safety 0.8) or set check_timestep = false";
    throw NumericalError(os.str());
  }
}

// --- diagnostics --------------------------------------------------------------------------------------
Real Simulation::critical_timestep() const {
  const ParticleStore& ps = particles_;
  const std::size_t n = ps.size();
  std::vector<Real> k_tr(n, 0), k_rot(n, 0);
  // The contacts' tangent stiffnesses at their overlaps (the law's; the linear law's are K_n, K_s).
  visit_contact_law(params_.contact_law, params_.has_rolling(), [&]<class Law>() {
    const PairList& pl = pairs_;
    const k::ConstantColumns pcols = pl.constant_columns();
    for (std::size_t c = 0; c < pl.size(); ++c) {
      if (pl.overlap[c] < 0) continue;
      const Index a = pl.i[c], b = pl.j[c];
      const k::Stiffness st = Law::stiffness(Law::template load<Real>(pcols, c), pl.overlap[c]);
      const Real kk = st.k_n + st.k_t;
      k_tr[a] += kk, k_tr[b] += kk;
      const Real la = ps.radius[a] - 0.5 * pl.overlap[c], lb = ps.radius[b] - 0.5 * pl.overlap[c];
      k_rot[a] += st.k_t * la * la, k_rot[b] += st.k_t * lb * lb;
      if constexpr (Law::has_rolling) k_rot[a] += st.k_r, k_rot[b] += st.k_r;
    }
    const WallContactList& wl = wall_contacts_;
    const k::ConstantColumns wcols = wl.constant_columns();
    for (std::size_t c = 0; c < wl.size(); ++c) {
      if (wl.overlap[c] < 0) continue;
      const Index a = wl.p[c];
      const k::Stiffness st = Law::stiffness(Law::template load<Real>(wcols, c), wl.overlap[c]);
      k_tr[a] += st.k_n + st.k_t;
      const Real la = ps.radius[a] - 0.5 * wl.overlap[c];
      k_rot[a] += st.k_t * la * la;
      if constexpr (Law::has_rolling) k_rot[a] += st.k_r;
    }
  });
  for (const ForceModule* m : modules_) m->add_stiffness(*this, k_tr, k_rot);
  Real dt = std::numeric_limits<Real>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    if (k_tr[i] > 0 && ps.free_t[i] > 0) dt = std::min(dt, std::sqrt(ps.mass[i] / k_tr[i]));
    if (params_.has_rotation && k_rot[i] > 0 && ps.free_r[i] > 0)
      dt = std::min(dt, std::sqrt(1.0 / (ps.inv_inertia[i] * k_rot[i])));
  }
  return dt;
}

Real Simulation::nominal_timestep(int coordination) const {
  const ParticleStore& ps = particles_;
  Real k_wall = 0;
  for (std::size_t q = 0; q < walls_.size(); ++q)
    if (wall_enabled_[q]) k_wall = std::max(k_wall, wall_props_[q].k_n + wall_props_[q].k_s);
  Real dt = std::numeric_limits<Real>::infinity();
  visit_contact_law(params_.contact_law, params_.has_rolling(), [&]<class Law>() {
    const typename Law::Params prm = law_params<Law>(params_);
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const k::ContactBody ball{ps.k_n[i], ps.k_s[i], ps.mu[i], 1 / ps.radius[i], ps.inv_mass[i], ps.inv_inertia[i]};
      const k::NominalStiffness st = Law::nominal(prm, ball, ps.radius[i], k_wall, coordination);
      if (st.k_tr > 0) dt = std::min(dt, std::sqrt(ps.mass[i] / st.k_tr));
      if (params_.has_rotation && st.k_rot > 0) dt = std::min(dt, std::sqrt(1.0 / (ps.inv_inertia[i] * st.k_rot)));
    }
  });
  return dt;
}

std::size_t Simulation::count_contacts() const {
  std::size_t n = 0;
  for (Real u : pairs_.overlap) n += u >= 0;
  return n;
}

void Simulation::add_force_module(ForceModule& m) {
  if (std::find(modules_.begin(), modules_.end(), &m) != modules_.end()) return;
  std::vector<ForceModule*> next = modules_;
  const auto pos = std::upper_bound(next.begin(), next.end(), m.order(),
                                    [](ForceOrder o, const ForceModule* x) { return o < x->order(); });
  next.insert(pos, &m);
  bool seen_adder = false;
  std::size_t n_assigning = 0;
  for (std::size_t a = 0; a < next.size(); ++a) {
    const IndexRange ra = next[a]->assigned_range();
    if (ra.empty()) {
      seen_adder = true;
      continue;
    }
    if (seen_adder)
      throw InvalidInput(std::string("force module ") + next[a]->name() +
                         ": it assigns its particles' applied forces, so it must run before every module that adds "
                         "(ForceOrder)");
    if (++n_assigning > kMaxAssigningModules)
      throw InvalidInput("force modules: at most " + std::to_string(kMaxAssigningModules) + " may assign a range");
    for (std::size_t b = 0; b < a; ++b) {
      const IndexRange rb = next[b]->assigned_range();
      if (ra.begin < rb.end && rb.begin < ra.end)
        throw InvalidInput(std::string("force modules ") + next[b]->name() + " and " + next[a]->name() +
                           " assign overlapping particle ranges");
    }
  }
  modules_ = std::move(next);
  if (!params_.has_applied_forces) {
    SimParams p = params_;
    p.has_applied_forces = true;
    set_params(p);
  }
}

void Simulation::remove_force_module(const ForceModule& m) noexcept {
  const auto it = std::find(modules_.begin(), modules_.end(), &m);
  if (it != modules_.end()) modules_.erase(it);
}

void Simulation::run_force_modules() {
  ParticleStore& ps = particles_;
  const std::size_t n = ps.size();
  // 1. the applied arrays of every particle that no module assigns start at zero
  std::array<IndexRange, kMaxAssigningModules> own{};
  std::size_t n_own = 0;
  for (const ForceModule* m : modules_) {
    const IndexRange r = m->assigned_range();
    if (!r.empty() && n_own < own.size()) own[n_own++] = {std::min(r.begin, n), std::min(r.end, n)};
  }
  for (std::size_t q = 1; q < n_own; ++q)  // insertion sort by begin (a handful of ranges)
    for (std::size_t p = q; p > 0 && own[p].begin < own[p - 1].begin; --p) std::swap(own[p], own[p - 1]);
  auto zero = [&](std::size_t a, std::size_t b) {
    if (b <= a) return;
    k::for_each_block(b - a, 4096, [&](k::BlockRange r) {
      for (std::size_t i = a + r.begin; i < a + r.end; ++i)
        ps.ax[i] = ps.ay[i] = ps.az[i] = ps.atx[i] = ps.aty[i] = ps.atz[i] = 0;
    });
  };
  std::size_t at = 0;
  for (std::size_t q = 0; q < n_own; ++q) zero(at, own[q].begin), at = std::max(at, own[q].end);
  zero(at, n);
  // 2. the modules' forces, in ForceOrder
  for (ForceModule* m : modules_) m->compute(*this);
  // 3. their energy terms and internal forces
  if (params_.track_energy) {
    for (auto& v : internal_) v.assign(n, Real(0));
    ledger_.elastic_bonds = 0;
    const InternalForces in{internal_[0], internal_[1], internal_[2], internal_[3], internal_[4], internal_[5]};
    for (ForceModule* m : modules_) m->book_energy(*this, in);
  }
}

void Simulation::check_health(const HealthLimits& lim) const {
  const ParticleStore& ps = particles_;
  auto fail = [&](std::size_t i, const char* what, Real value, const char* limit) {
    std::ostringstream os;
    os << "step " << step_ << ": particle id " << ps.id[i] << " at (" << ps.x[i] << ", " << ps.y[i] << ", " << ps.z[i]
       << "): " << what << " = " << value << " (" << limit << ")";
    throw NumericalError(os.str());
  };
  for (std::size_t i = 0; i < ps.size(); ++i) {
    for (Real v : {ps.x[i], ps.y[i], ps.z[i]})
      if (!std::isfinite(v)) fail(i, "position", v, "must be finite");
    for (Real v : {ps.vx[i], ps.vy[i], ps.vz[i], ps.wx[i], ps.wy[i], ps.wz[i]})
      if (!std::isfinite(v)) fail(i, "velocity", v, "must be finite");
    for (Real v : {ps.fx[i], ps.fy[i], ps.fz[i], ps.tx[i], ps.ty[i], ps.tz[i]})
      if (!std::isfinite(v)) fail(i, "force", v, "must be finite");
    const Real speed = std::sqrt(ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i] + ps.vz[i] * ps.vz[i]);
    if (speed * params_.dt > lim.max_step_fraction * ps.radius[i]) {
      std::ostringstream lim_text;
      lim_text << "it moves " << speed * params_.dt << " m per step of " << params_.dt << " s, more than "
               << lim.max_step_fraction << " of its radius " << ps.radius[i] << " m: kinetic blow-up";
      fail(i, "speed [m/s]", speed, lim_text.str().c_str());
    }
    if (ps.x[i] < lim.lo[0] || ps.y[i] < lim.lo[1] || ps.z[i] < lim.lo[2] || ps.x[i] > lim.hi[0] ||
        ps.y[i] > lim.hi[1] || ps.z[i] > lim.hi[2])
      fail(i, "distance from the domain centre [m]",
           std::sqrt(ps.x[i] * ps.x[i] + ps.y[i] * ps.y[i] + ps.z[i] * ps.z[i]), "left the domain");
  }
  for (std::size_t c = 0; c < pairs_.size(); ++c) {
    const Real u = pairs_.overlap[c];
    if (u <= 0) continue;
    const Real ratio = u / std::min(ps.radius[pairs_.i[c]], ps.radius[pairs_.j[c]]);
    if (ratio > lim.max_overlap_ratio) fail(pairs_.i[c], "contact overlap / radius", ratio, "above the limit");
  }
  for (std::size_t c = 0; c < wall_contacts_.size(); ++c) {
    const Real u = wall_contacts_.overlap[c];
    if (u > 0 && u / ps.radius[wall_contacts_.p[c]] > lim.max_overlap_ratio)
      fail(wall_contacts_.p[c], "wall overlap / radius", u / ps.radius[wall_contacts_.p[c]], "above the limit");
  }
}

Real Simulation::max_relative_overlap() const {
  Real m = 0;
  const ParticleStore& ps = particles_;
  for (std::size_t c = 0; c < pairs_.size(); ++c)
    if (pairs_.overlap[c] > 0)
      m = std::max(m, pairs_.overlap[c] / std::min(ps.radius[pairs_.i[c]], ps.radius[pairs_.j[c]]));
  for (std::size_t c = 0; c < wall_contacts_.size(); ++c)
    if (wall_contacts_.overlap[c] > 0) m = std::max(m, wall_contacts_.overlap[c] / ps.radius[wall_contacts_.p[c]]);
  return m;
}

}  // namespace dem::core
