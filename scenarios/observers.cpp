// The triaxial test's observers (pipeline.hpp): history.csv (and its column sidecar history.json),
// snapshots, checkpoints, progress, and the summary. They read the state; none changes it.
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <numbers>
#include <string>
#include <variant>

#include "dem/config.hpp"
#include "dem/core/measure.hpp"
#include "dem/kernels/simd.hpp"
#include "pipeline.hpp"

namespace dem::scenarios {

std::string fmt(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

std::string num4(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

namespace {

/// The inward radial force of membrane-sample contact k on the sample sphere s [N] (0 on the axis).
/// (pl.f is the force on pl.j.)
double inward_radial_force(const core::PairList& pl, const core::ParticleStore& ps, std::size_t k, std::size_t s) {
  const double sg = s == pl.j[k] ? 1.0 : -1.0, rr = std::sqrt(ps.x[s] * ps.x[s] + ps.y[s] * ps.y[s]);
  return rr > 0 ? -(sg * (pl.f_x[k] * ps.x[s] + pl.f_y[k] * ps.y[s]) / rr) : 0.0;
}

// --- history.csv: the column table -----------------------------------------------------------------

/// history.json "schema_version": 2 = sigma3_membrane_contact over the current lateral surface and the
/// membrane_lateral_area and membrane_penetration_depth columns (1: over the initial 2 pi R0 H).
constexpr int kHistorySchemaVersion = 2;

/// summary.json's band detector weighs the spheres by rank: 1 for this share of the most rotated.
constexpr double kBandTopShare = 0.2;

/// One history row's quantities (computed once per row by history_values).
struct HistoryValues {
  std::uint64_t step = 0;
  double time = 0;
  const char* stage = "";
  double ea = 0, ev = 0, q = 0, sigma1 = 0, p_applied = 0, s3m = 0, v = 0, ft = 0, fb = 0;
  std::uint64_t contacts = 0, intact = 0, broken = 0;
  double cn = 0, por = 0, ke = 0, unbalanced = 0, dt = 0, sigma1_a0 = 0, q_measured = 0, v_in = 0;
  std::uint64_t broken_tension = 0, broken_shear = 0, growth = 0;
  double s1m = 0, s3l = 0, srr = 0, s3c = 0, imbalance = 0, f_mem_z = 0, n_mean = 0, n_max = 0, dvz = 0, a_lat = 0,
         pen = 0, sh_sample = 0;
};

/// A column of history.csv: its name, unit, meaning and the value it prints. The header, every row and
/// the sidecar history.json (which plot_history.py and paper.py may read) come from this one table.
struct Column {
  const char* name;
  const char* unit;
  const char* doc;
  std::variant<double HistoryValues::*, std::uint64_t HistoryValues::*, const char * HistoryValues::*> value;
};
using V = HistoryValues;
const Column kColumns[] = {
    {"step", "-", "engine step count", &V::step},
    {"time", "s", "simulated time", &V::time},
    {"stage", "-", "generate, confine, hold or shear", &V::stage},
    {"axial_strain", "-", "(H_s - H) / H_s since the start of shear, compression positive", &V::ea},
    {"volumetric_strain", "-", "(V_s - V) / V_s since the start of shear (membrane volume), compression positive",
     &V::ev},
    {"deviatoric_stress", "Pa", "q = sigma1 - sigma3_applied", &V::q},
    {"sigma1", "Pa", "mean platen force / current cross-section (membrane volume / H)", &V::sigma1},
    {"sigma3_applied", "Pa", "membrane pressure applied", &V::p_applied},
    {"sigma3_measured", "Pa", "minor principal stress, mean of the measurement spheres", &V::s3m},
    {"sample_volume", "m^3", "volume inside the membrane (membrane.area_convention)", &V::v},
    {"platen_force_top", "N", "axial force on the top platen", &V::ft},
    {"platen_force_bottom", "N", "axial force on the bottom platen", &V::fb},
    {"n_contacts", "-", "touching pairs and wall contacts", &V::contacts},
    {"n_bonds_intact", "-", "intact parallel bonds", &V::intact},
    {"n_bonds_broken", "-", "broken parallel bonds since bonding", &V::broken},
    {"coordination_number", "-", "mean of the measurement spheres", &V::cn},
    {"porosity", "-", "mean of the measurement spheres", &V::por},
    {"kinetic_energy", "J", "translational + rotational, all free bodies", &V::ke},
    {"unbalanced_force_ratio", "-", "mean unbalanced force of free sample spheres / mean contact force",
     &V::unbalanced},
    {"dt", "s", "timestep", &V::dt},
    {"sigma1_A0", "Pa", "mean platen force / initial cross-section", &V::sigma1_a0},
    {"deviatoric_stress_measured", "Pa", "sigma1_measured - sigma3_measured", &V::q_measured},
    {"sample_volume_inner", "m^3", "volume inside the membrane balls' inner surface", &V::v_in},
    {"n_bonds_broken_tension", "-", "parallel bonds broken in tension (cumulative)", &V::broken_tension},
    {"n_bonds_broken_shear", "-", "parallel bonds broken in shear (cumulative)", &V::broken_shear},
    {"hoop_growth_events", "-", "membrane hoop relief events (cumulative)", &V::growth},
    {"sigma1_measured", "Pa", "major principal stress, mean of the measurement spheres", &V::s1m},
    {"sigma3_measured_love", "Pa", "minor principal stress of the Love average, measurement spheres", &V::s3l},
    {"sigma_radial_measured", "Pa", "(sigma_xx + sigma_yy) / 2, measurement spheres", &V::srr},
    {"sigma3_membrane_contact", "Pa",
     "radial membrane contact force on the sample / its current lateral area (membrane_lateral_area)", &V::s3c},
    {"force_imbalance", "N",
     "F_top - F_bottom (sample spheres on the platens) - membrane axial force on the sample: inertia + damping",
     &V::imbalance},
    {"membrane_force_on_sample_z", "N", "axial force of the membrane on the sample", &V::f_mem_z},
    {"membrane_axial_force", "N", "sleeve's axial force, mean over the row gaps between the platens", &V::n_mean},
    {"membrane_axial_force_max", "N", "largest |sleeve axial force| over those row gaps", &V::n_max},
    {"damping_frame_strain_rate", "1/s", "dvz/dz of the damping frame (numerics.damping_frame = affine)", &V::dvz},
    {"membrane_lateral_area", "m^2", "sample's lateral surface inside the membrane, sum of 2 pi r t over the rows",
     &V::a_lat},
    {"membrane_penetration_depth", "-",
     "largest sample-sphere centre depth beyond the sheet plane of a touching ball over whose patch it lies / "
     "ball radius (monitor: membrane.penetration_depth_limit; -1 = no contact)",
     &V::pen},
    {"sigma_h_sample", "Pa",
     "(sigma_xx + sigma_yy) / 2 of the whole sample between the platens (slab stress over the membrane's inner "
     "volume): the horizontal stress the sample carries, which equilibrium ties to the membrane's traction",
     &V::sh_sample},
};

std::string history_sidecar() {
  JsonObject cols;
  std::size_t k = 0;
  for (const Column& c : kColumns) {
    JsonObject o;
    o.add("index", k++);
    o.add("type",
          std::visit(
              [](auto m) {
                using T = std::decay_t<decltype(V{}.*m)>;
                return std::is_same_v<T, double> ? "real" : std::is_same_v<T, std::uint64_t> ? "integer" : "text";
              },
              c.value));
    o.add("unit", c.unit);
    o.add("description", c.doc);
    cols.add(c.name, o);
  }
  JsonObject j;
  j.add("file", "history.csv");
  j.add("schema_version", kHistorySchemaVersion);
  j.add("columns", cols);
  return j.str();
}

std::string history_line(const HistoryValues& v) {
  std::string line;
  for (const Column& c : kColumns) {
    if (!line.empty()) line += ',';
    std::visit(
        [&](auto m) {
          using T = std::decay_t<decltype(v.*m)>;
          if constexpr (std::is_same_v<T, double>) line += fmt(v.*m);
          else if constexpr (std::is_same_v<T, std::uint64_t>) line += std::to_string(v.*m);
          else line += v.*m;
        },
        c.value);
  }
  return line + "\n";
}

/// The measurement spheres: output.measurement_spheres along the axis, as large as fits.
std::vector<core::MeasureSphere> spheres(const RunContext& c) {
  std::vector<core::MeasureSphere> out;
  const std::size_t n = static_cast<std::size_t>(c.sc.output.measurement_spheres);
  if (n == 0) return out;
  const double zb = c.sim.wall(c.st.w_bot).pz, zt = c.sim.wall(c.st.w_top).pz, h = zt - zb, zm = 0.5 * (zb + zt);
  const double spacing = n == 1 ? 0.0 : h / static_cast<double>(n + 1);
  double r = c.sc.output.measurement_radius_ratio * 0.5 * c.sc.sample.diameter;
  for (std::size_t k = 0; k < n; ++k) {
    const double zc = zm + (static_cast<double>(k) - 0.5 * static_cast<double>(n - 1)) * spacing;
    r = std::min(r, std::min(zc - zb, zt - zc));  // as large as fits between the platens
  }
  for (std::size_t k = 0; k < n; ++k) {
    const double zc = zm + (static_cast<double>(k) - 0.5 * static_cast<double>(n - 1)) * spacing;
    out.push_back({{0.0, 0.0, zc}, std::max(r, 1e-9)});
  }
  return out;
}

HistoryValues history_values(RunContext& c) {
  const auto& sim = c.sim;
  auto& st = c.st;
  const auto& mem = *c.mem;
  const auto& ps = sim.particles();
  HistoryValues r;
  const double zb = sim.wall(st.w_bot).pz, zt = sim.wall(st.w_top).pz, h = zt - zb;
  r.v = mem.volume(c.conv()), r.v_in = mem.volume(membrane::AreaConvention::inner);
  const double a = h > 0 ? r.v / h : c.area_ref();
  r.ft = sim.wall_props(st.w_top).force[2], r.fb = -sim.wall_props(st.w_bot).force[2];
  r.sigma1 = 0.5 * (r.ft + r.fb) / a;
  const double a0 = std::numbers::pi * 0.25 * c.sc.sample.diameter * c.sc.sample.diameter;
  r.ea = st.stage == kShear ? c.axial_strain() : 0.0;
  r.ev = st.stage == kShear && st.v_s > 0 ? (st.v_s - r.v) / st.v_s : 0.0;
  // measurement spheres
  double s3m = 0, s1m = 0, por = 0, cn = 0, s3l = 0, srr = 0;
  const auto sph = spheres(c);
  for (const auto& s : sph) {
    const core::MeasureResult m = core::measure(sim, &c.bonds, s, 0);
    s1m += m.principal[0], s3m += m.principal[2], por += m.porosity, cn += m.coordination;
    s3l += core::symmetric_eigenvalues(m.stress_love)[2];
    srr += 0.5 * (m.stress_pfc[0] + m.stress_pfc[4]);
  }
  if (!sph.empty()) {
    const double k = static_cast<double>(sph.size());
    s1m /= k, s3m /= k, por /= k, cn /= k, s3l /= k, srr /= k;
  }
  // contacts, unbalanced force, kinetic energy
  const auto& pl = sim.pairs();
  double sum_fc = 0, f_radial = 0;
  std::size_t n_fc = 0;
  for (std::size_t k = 0; k < pl.size(); ++k)
    if (pl.overlap[k] >= 0) {
      sum_fc += std::sqrt(pl.f_x[k] * pl.f_x[k] + pl.f_y[k] * pl.f_y[k] + pl.f_z[k] * pl.f_z[k]);
      ++n_fc;
    }
  // The membrane-sample contacts: the inward radial force on the sample (sigma_3's traction) and the
  // membrane's axial force on it (the axial balance below). (pl.f is the force on pl.j.)
  double f_mem_z = 0;
  mem.for_each_sample_contact([&](std::size_t k, std::size_t, std::size_t s) {
    f_radial += inward_radial_force(pl, ps, k, s);
    f_mem_z += s == pl.j[k] ? pl.f_z[k] : -pl.f_z[k];
  });
  // Over the sample's current lateral surface (history schema 2; schema 1 divided by the initial
  // 2 pi R0 H, which read +9 % at 15 % strain from the area's growth alone: docs/membrane_fidelity.md).
  r.a_lat = mem.lateral_area();
  r.s3c = r.a_lat > 0 ? f_radial / r.a_lat : 0.0;
  r.pen = mem.max_penetration_depth();
  if (!std::isfinite(r.pen)) r.pen = -1;  // no membrane-sample contact
  // The sample's axial balance (D13): F_top - F_bottom (sample spheres on the platens) minus the
  // membrane's axial force on the sample = the sample's inertia and damping forces, which a
  // quasi-static test keeps small against the platen force.
  double ft_s = 0, fb_s = 0;
  const auto& wl = sim.wall_contacts();
  for (std::size_t k = 0; k < wl.size(); ++k) {
    if (ps.group[wl.p[k]] != 0) continue;
    if (wl.w[k] == st.w_top) ft_s -= wl.f_z[k];
    else if (wl.w[k] == st.w_bot) fb_s += wl.f_z[k];
  }
  r.imbalance = ft_s - fb_s - f_mem_z;
  r.f_mem_z = f_mem_z;
  // The sleeve's own axial force (D14), over the row gaps between the platens: mean and largest |.|.
  {
    const auto prof = mem.ring_bonds().axial_force_profile(sim);
    const auto& rows = mem.rows();
    std::size_t cnt = 0;
    for (std::size_t k = 0; k + 1 < rows.size(); ++k) {
      const double zk = 0.5 * (rows[k].geom.z_mean + rows[k + 1].geom.z_mean);
      if (zk <= zb || zk >= zt) continue;
      r.n_mean += prof[k], ++cnt;
      r.n_max = std::max(r.n_max, std::fabs(prof[k]));
    }
    if (cnt > 0) r.n_mean /= static_cast<double>(cnt);
  }
  double sum_fu = 0, ke = 0;
  std::size_t n_free = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.free_t[i] > 0) {
      const double v2 = ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i] + ps.vz[i] * ps.vz[i];
      ke += 0.5 * ps.mass[i] * v2;
      if (ps.group[i] == 0) {
        sum_fu += std::sqrt(ps.fx[i] * ps.fx[i] + ps.fy[i] * ps.fy[i] + ps.fz[i] * ps.fz[i]);
        ++n_free;
      }
    }
    if (ps.free_r[i] > 0 && ps.inv_inertia[i] > 0)
      ke += 0.5 * (ps.wx[i] * ps.wx[i] + ps.wy[i] * ps.wy[i] + ps.wz[i] * ps.wz[i]) / ps.inv_inertia[i];
  }
  r.unbalanced =
      n_fc > 0 && n_free > 0 ? (sum_fu / static_cast<double>(n_free)) / (sum_fc / static_cast<double>(n_fc)) : 0.0;
  // bonds broken since the last row, by mode
  const auto& log = c.bonds.breakage_log();
  for (; st.log_seen < log.size(); ++st.log_seen) {
    const auto& b = log[st.log_seen];
    if (c.bonds.kind[b.bond] != core::BondKind::parallel) continue;
    if (b.mode == core::BreakMode::tension) ++st.broken_tension;
    else ++st.broken_shear;
  }
  r.intact = c.bonds.n_intact(core::BondKind::parallel);
  r.broken = st.bonds_initial - r.intact;
  r.q = r.sigma1 - st.p_applied;
  r.step = sim.step_count(), r.time = sim.time(), r.stage = stage_name(st.stage);
  r.p_applied = st.p_applied, r.s3m = s3m, r.contacts = sim.count_contacts();
  r.cn = cn, r.por = por, r.ke = ke, r.dt = sim.params().dt, r.sigma1_a0 = 0.5 * (r.ft + r.fb) / a0;
  r.q_measured = s1m - s3m, r.broken_tension = st.broken_tension, r.broken_shear = st.broken_shear;
  r.growth = mem.n_growth_events(), r.s1m = s1m, r.s3l = s3l, r.srr = srr, r.dvz = sim.params().damping_dvz_dz;
  if (r.v_in > 0 && h > 0) {
    const auto whole = core::slab_stress(sim, &c.bonds, 0, zb, zt, {r.v_in});
    r.sh_sample = 0.5 * (whole[0].stress[0] + whole[0].stress[4]);
  }
  return r;
}

}  // namespace

std::string history_header() {
  std::string h;
  for (const Column& c : kColumns) {  // (appended: GCC 12's -Wrestrict false positive at -O3, PR 105329)
    if (!h.empty()) h += ',';
    h += c.name;
  }
  return h + "\n";
}

// --- history ----------------------------------------------------------------------------------------

HistoryObserver::~HistoryObserver() { close(); }

void HistoryObserver::close() {
  if (f_) std::fclose(f_), f_ = nullptr;
}

void HistoryObserver::open(bool truncate_to, std::uint64_t bytes) {
  if (truncate_to) {
    std::error_code ec;
    std::filesystem::resize_file(path_, bytes, ec);
    if (ec) throw IoError(path_ + ": cannot truncate: " + ec.message());
    f_ = std::fopen(path_.c_str(), "ab");
  } else {
    f_ = std::fopen(path_.c_str(), "wb");
    if (f_ && std::fputs(history_header().c_str(), f_) < 0)
      throw IoError(path_ + ": write failed: " + std::strerror(errno));
    // The column table beside the file (names, units, meanings), for scripts.
    write_text_atomic((std::filesystem::path(path_).parent_path() / "history.json").string(), history_sidecar());
  }
  if (!f_) throw IoError(path_ + ": cannot open for writing: " + std::strerror(errno));
}

std::uint64_t HistoryObserver::flush() {
  if (!f_) return 0;
  if (std::fflush(f_) != 0 || std::ferror(f_)) throw IoError(path_ + ": write failed: " + std::strerror(errno));
  return static_cast<std::uint64_t>(std::ftell(f_));
}

void HistoryObserver::row(RunContext& c) {
  const HistoryValues v = history_values(c);
  if (std::fputs(history_line(v).c_str(), f_) < 0) throw IoError(path_ + ": write failed: " + std::strerror(errno));
  last_row_step_ = v.step;
  if (c.st.stage == kShear) c.rows.push_back({v.ea, v.ev, v.q, v.s3m, v.s3c, v.sh_sample});
}

void HistoryObserver::after_step(RunContext& c, const Stage&) {
  if (c.sim.step_count() % c.sc.output.history_every == 0) row(c);
}

void HistoryObserver::stage_ending(RunContext& c, const Stage&, StageId next) {
  // The test's last state is always a row (whatever history_every).
  if (next == kDone && last_row_step_ != c.sim.step_count()) row(c);
}

// --- snapshots --------------------------------------------------------------------------------------

namespace {
/// The sample's mean stress per tenth of the height between the platens (core::slab_stress over the
/// membrane's inner volume of each tenth), next to each snapshot: stress_NNNNN.csv [Pa, compression
/// positive]. s_h = (sxx + syy) / 2 is the slab's horizontal (confining) stress.
void write_stress_profile(RunContext& c, const std::string& path) {
  if (!c.mem) return;
  const double zb = c.sim.wall(c.st.w_bot).pz, zt = c.sim.wall(c.st.w_top).pz;
  constexpr std::size_t kSlabs = 10;
  const double h = (zt - zb) / kSlabs;  // the slab bounds as core::slab_stress draws them
  std::vector<Real> vol(kSlabs);
  for (std::size_t k = 0; k < kSlabs; ++k) {
    vol[k] = c.mem->volume_between(zb + h * static_cast<double>(k), zb + h * static_cast<double>(k + 1),
                                   membrane::AreaConvention::inner);
    if (!(vol[k] > 0)) return;  // no membrane band there (not reached in a triaxial run)
  }
  const auto slabs = core::slab_stress(c.sim, &c.bonds, 0, zb, zt, vol);
  // The membrane's radial traction on each tenth: the inward force of the membrane-sample contacts on
  // spheres centred in the tenth over the tenth's lateral area (the slab's boundary pressure; s_h minus
  // it is the first moment of the shear tractions on the slab's faces).
  std::vector<double> f_rad(kSlabs, 0.0);
  const auto& ps = c.sim.particles();
  const auto& pl = c.sim.pairs();
  c.mem->for_each_sample_contact([&](std::size_t k, std::size_t, std::size_t s) {
    const double t = (ps.z[s] - zb) / h;
    if (t >= 0 && t < kSlabs) f_rad[static_cast<std::size_t>(t)] += inward_radial_force(pl, ps, k, s);
  });
  std::string csv = "slab,z_lo,z_hi,n_spheres,volume,sxx,syy,szz,syz,sxz,sxy,s1,s2,s3,s_h,t_membrane\n";
  for (std::size_t k = 0; k < slabs.size(); ++k) {
    const auto& t = slabs[k].stress;
    csv += std::to_string(k) + "," + fmt(slabs[k].z_lo) + "," + fmt(slabs[k].z_hi) + "," +
           std::to_string(slabs[k].n_balls) + "," + fmt(vol[k]) + "," + fmt(t[0]) + "," + fmt(t[4]) + "," + fmt(t[8]) +
           "," + fmt(t[5]) + "," + fmt(t[2]) + "," + fmt(t[1]) + "," + fmt(slabs[k].principal[0]) + "," +
           fmt(slabs[k].principal[1]) + "," + fmt(slabs[k].principal[2]) + "," + fmt(0.5 * (t[0] + t[4])) + ",";
    const double a_lat = c.mem->lateral_area_between(slabs[k].z_lo, slabs[k].z_hi);
    csv += fmt(a_lat > 0 ? f_rad[k] / a_lat : 0.0) + "\n";
  }
  write_text_atomic(path, csv);
}

/// The sleeve row by row, next to each snapshot: membrane_NNNNN.csv (SI). Per row: its mean height,
/// whether it has a band between the platens (`loaded`), the radius of its centres' polygon
/// (sqrt(|A| / pi)), the band's height, the radial pressure force on it and the inward radial force its
/// balls' contacts put on the sample (and their ratio: what of the row's pressure reaches the sample;
/// the rest goes to the platens' corners, the neighbouring rows and the hoop), that force over the row's
/// inner lateral area (the row's traction, Pa), the axial force across the gap to the row above
/// (compression +; nan for the top row), the hoop tension that hoop relief's force trigger sees
/// (tension +), its hoop relief events, and the penetration monitor's measure at its balls (nan where no
/// ball touches the sample).
void write_membrane_profile(RunContext& c, const std::string& path) {
  if (!c.mem) return;
  const membrane::Membrane& mem = *c.mem;
  const auto& rows = mem.rows();
  const std::size_t cols = mem.grid().cols;
  const auto& ps = c.sim.particles();
  const auto& pl = c.sim.pairs();
  std::vector<double> f_contact(rows.size(), 0.0);
  mem.for_each_sample_contact([&](std::size_t k, std::size_t mb, std::size_t s) {
    f_contact[(mb - mem.begin()) / cols] += inward_radial_force(pl, ps, k, s);
  });
  const auto axial = mem.ring_bonds().axial_force_profile(c.sim);
  const auto depth = mem.row_penetration_depths();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::string csv =
      "row,z_mean,loaded,r_centre,band,f_pressure,f_contact,contact_over_pressure,traction,axial_force,hoop_tension,"
      "n_growth,penetration_depth\n";
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const membrane::RowState& st = rows[k];
    const double f_p = mem.row_pressure_force(k);
    const double a_lat =
        2 * std::numbers::pi * std::sqrt(std::max(0.0, st.area_inner) / std::numbers::pi) * st.thickness;
    csv += std::to_string(k) + "," + fmt(st.geom.z_mean) + "," + (st.thickness > 0 ? "1," : "0,") +
           fmt(std::sqrt(std::fabs(st.geom.area) / std::numbers::pi)) + "," + fmt(st.thickness) + "," + fmt(f_p) + "," +
           fmt(f_contact[k]) + "," + fmt(f_p > 0 ? f_contact[k] / f_p : nan) + "," +
           fmt(a_lat > 0 ? f_contact[k] / a_lat : nan) + "," + fmt(k < axial.size() ? axial[k] : nan) + "," +
           fmt(mem.row_hoop_tension(k)) + "," + std::to_string(st.n_growth) + "," +
           fmt(std::isfinite(depth[k]) ? depth[k] : nan) + "\n";
  }
  write_text_atomic(path, csv);
}
}  // namespace

void SnapshotObserver::write(RunContext& c, double time_value) {
  if (c.sc.output.snapshot_every_strain <= 0) return;
  char name[64];
  std::snprintf(name, sizeof name, "stress_%05llu.csv", static_cast<unsigned long long>(c.st.n_snapshots));
  write_stress_profile(c, c.path(std::string("snapshots/") + name));
  std::snprintf(name, sizeof name, "membrane_%05llu.csv", static_cast<unsigned long long>(c.st.n_snapshots));
  write_membrane_profile(c, c.path(std::string("snapshots/") + name));
  std::snprintf(name, sizeof name, "snap_%05llu.vtp", static_cast<unsigned long long>(c.st.n_snapshots));
  SnapshotFields f;
  f.bonds_intact = bonds_per_particle(c.sim.particles(), c.bonds);
  if (!c.rot0.empty()) f.rotation_shear = rotation_since(c.sim.particles(), c.rot0);
  write_vtp(c.path(std::string("snapshots/") + name), c.sim.particles(), f);
  c.pvd_times.push_back(time_value);
  pvd_->add(time_value, name);
  ++c.st.n_snapshots;
}

void SnapshotObserver::after_step(RunContext& c, const Stage&) {
  if (c.st.stage != kShear || c.sc.output.snapshot_every_strain <= 0) return;
  const double ea = c.axial_strain();
  if (ea >= c.st.next_snapshot + c.sc.output.snapshot_every_strain) {
    c.st.next_snapshot += c.sc.output.snapshot_every_strain;
    write(c, ea);
  }
}

void SnapshotObserver::stage_begun(RunContext& c, const Stage&, StageId now) {
  if (now == kShear) write(c, 0.0);
  if (now == kDone) {
    const double ea = c.axial_strain();
    if (c.sc.output.snapshot_every_strain > 0 && (c.pvd_times.empty() || c.pvd_times.back() != ea)) write(c, ea);
  }
}

// --- checkpoints ------------------------------------------------------------------------------------

void CheckpointObserver::after_step(RunContext& c, const Stage&) {
  if (c.sc.output.checkpoint_every_seconds <= 0) return;
  if (c.sim.step_count() % c.sc.output.history_every != 0) return;  // the clock is read at the history rows
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - c.clock.t_ckpt).count() >= c.sc.output.checkpoint_every_seconds)
    c.write_checkpoint();
}

void CheckpointObserver::stage_begun(RunContext& c, const Stage&, StageId) { c.write_checkpoint(); }

// --- progress ---------------------------------------------------------------------------------------

void ProgressObserver::restart(const RunContext& c) {
  progress_steps_ = loop_steps_ = c.sim.step_count();
  t_loop_ = t_progress_ = std::chrono::steady_clock::now();
  last_logged_fraction_ = -1;
}

void ProgressObserver::stage_begun(RunContext& c, const Stage& s, StageId now) {
  last_logged_fraction_ = -1;
  if (!tty_ && now != kDone) show(c, s, true);
}

void ProgressObserver::show(RunContext& c, const Stage& s, bool force) {
  if (c.opt.quiet || c.st.stage == kDone) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - t_progress_).count();
  std::string what;
  const double frac = s.progress(c, what);
  if (tty_) {
    if (!force && since < 0.5) return;
    const double rate = static_cast<double>(c.sim.step_count() - progress_steps_) / std::max(since, 1e-9);
    progress_steps_ = c.sim.step_count();
    t_progress_ = now;
    std::string eta;
    if (c.st.stage == kShear && frac > 0) {
      const double rem_strain = c.sc.loading.target_axial_strain - c.axial_strain();
      const double dt_strain = c.sc.loading.platen_velocity * c.sim.params().dt / std::max(c.st.h_s, 1e-12);
      const double rem_s = rem_strain / std::max(dt_strain, 1e-30) / std::max(rate, 1e-9);
      char e[64];
      std::snprintf(e, sizeof e, " | ETA %dm%02ds", static_cast<int>(rem_s / 60),
                    static_cast<int>(std::fmod(rem_s, 60)));
      eta = e;
    }
    std::fprintf(stderr, "\r[%s] %s | step %llu | %.0f steps/s%s   ", stage_name(c.st.stage), what.c_str(),
                 static_cast<unsigned long long>(c.sim.step_count()), rate, eta.c_str());
    std::fflush(stderr);
    c.progress_line_open = true;
  } else {
    if (!force && frac < last_logged_fraction_ + 0.05) return;
    last_logged_fraction_ = std::floor(frac * 20) / 20;
    const double el = std::chrono::duration<double>(now - t_loop_).count();
    const double rate = static_cast<double>(c.sim.step_count() - loop_steps_) / std::max(el, 1e-9);
    std::fprintf(stderr, "[%s] %s | step %llu | %.0f steps/s\n", stage_name(c.st.stage), what.c_str(),
                 static_cast<unsigned long long>(c.sim.step_count()), rate);
  }
}

// --- summary ----------------------------------------------------------------------------------------

std::string summary_text(const RunContext& c, const std::string& status, const std::string& message) {
  const Scenario& sc = c.sc;
  const auto& st = c.st;
  const auto& rows = c.rows;
  JsonObject j;
  j.add("name", sc.name);
  j.add("status", status);
  if (!message.empty()) j.add("message", message);
  // shear-curve results
  double q_peak = 0, ea_peak = 0, ea_dil = 0;
  for (const auto& r : rows)
    if (r.q > q_peak) q_peak = r.q, ea_peak = r.ea;
  const Sigma3Deviations dev = sigma3_deviations(rows, sc.loading.confining_pressure);
  // maximum rate of dilation -d(eps_v)/d(eps_a): eps_v resampled on a 0.05 % strain grid, slope over +-0.25 %
  if (rows.size() >= 2) {
    const double de = 0.0005, half = 0.0025;
    const double e_end = rows.back().ea;
    std::vector<double> grid_ev;
    std::size_t k = 0;
    for (double e = 0; e <= e_end; e += de) {
      while (k + 1 < rows.size() && rows[k + 1].ea < e) ++k;
      const auto& a = rows[k];
      const auto& b = rows[std::min(k + 1, rows.size() - 1)];
      const double t = b.ea > a.ea ? std::clamp((e - a.ea) / (b.ea - a.ea), 0.0, 1.0) : 0.0;
      grid_ev.push_back(a.ev + t * (b.ev - a.ev));
    }
    const auto w = static_cast<std::size_t>(std::lround(half / de));
    double best = -1e300;
    for (std::size_t i = w; i + w < grid_ev.size(); ++i) {
      const double rate = -(grid_ev[i + w] - grid_ev[i - w]) / (2 * half);
      if (rate > best) best = rate, ea_dil = static_cast<double>(i) * de;
    }
  }
  j.add("peak_deviatoric_stress", q_peak);
  j.add("axial_strain_at_peak", ea_peak);
  j.add("axial_strain_at_max_dilation_rate", ea_dil);
  j.add("max_sigma3_deviation", dev.spheres);
  j.add("final_axial_strain", rows.empty() ? 0.0 : rows.back().ea);
  j.add("final_volumetric_strain", rows.empty() ? 0.0 : rows.back().ev);
  j.add("final_deviatoric_stress", rows.empty() ? 0.0 : rows.back().q);
  j.add("confining_pressure", sc.loading.confining_pressure);
  j.add("steps", static_cast<std::uint64_t>(c.sim.step_count()));
  j.add("steps_generation", st.gen_steps);
  j.add("steps_confinement", st.steps_confine + st.steps_hold);
  j.add("dt_shear", st.dt_shear);
  j.add("n_sample", st.n_sample);
  j.add("n_membrane", st.n_membrane);
  j.add("bonds_initial", st.bonds_initial);
  {  // the realised strength scatter (bonds.strength_scatter): mean and CoV of strength / the key's value,
     // over the bonds that are not capped (bonds.end_strength_factor); a capped bond is one whose strength
     // is not its scatter factor's
    double n = 0, sum = 0, sum2 = 0;
    std::uint64_t capped = 0;
    for (std::size_t b = 0; b < c.bonds.size(); ++b)
      if (c.bonds.kind[b] == core::BondKind::parallel) {
        const double f = c.bonds.strength_n[b] / sc.bonds.normal_strength;
        const double f_scatter = core::bond_strength_factor(c.bonds.id_a[b], c.bonds.id_b[b], sc.bonds.strength_scatter,
                                                            sc.bonds.scatter_seed);
        if (std::fabs(f - f_scatter) > 1e-9 * f_scatter) {
          ++capped;
          continue;
        }
        n += 1, sum += f, sum2 += f * f;
      }
    const double mean = n > 0 ? sum / n : 1;
    j.add("bond_strength_factor_mean", mean);
    j.add("bond_strength_factor_cov", n > 0 ? std::sqrt(std::max(0.0, sum2 / n - mean * mean)) / mean : 0.0);
    j.add("bonds_capped", capped);
  }
  const std::uint64_t broken = st.bonds_initial - c.bonds.n_intact(core::BondKind::parallel);
  const bool sheared = st.stage == kShear || st.stage == kDone;
  j.add("bonds_broken", broken);
  j.add("bonds_broken_confinement", sheared ? st.bonds_broken_confine : broken);
  j.add("bonds_broken_shear", sheared ? broken - st.bonds_broken_confine : std::uint64_t(0));
  j.add("hoop_growth_events", static_cast<std::uint64_t>(c.mem ? c.mem->n_growth_events() : 0));
  j.add("monitor_warnings", st.monitor_warnings);
  j.add("density_scaling", sc.numerics.density_scaling);
  // sigma3 within the paper's 5 % band during shear (measurement spheres and membrane contact traction);
  // the whole sample's horizontal stress beside it, not part of the verdict (a banded sample's local
  // measure can leave the band while the sample as a whole carries p; docs/membrane_fidelity.md)
  j.add("max_sigma3_contact_deviation", dev.contact);
  j.add("max_sigma_h_sample_deviation", dev.sample);
  j.add("sigma3_within_5pct", dev.within_5pct());
  // the sample's profile at the start of shear (D15): ends against the interior
  j.add("profile_interior_solid_fraction", c.profile0.interior_solid_fraction);
  j.add("profile_max_solid_fraction_dev", c.profile0.max_solid_fraction_dev);
  j.add("profile_interior_bonds_per_sphere", c.profile0.interior_bonds_per_sphere);
  j.add("profile_max_bonds_per_sphere_rel_dev", c.profile0.max_bonds_rel_dev);
  j.add("profile_max_coordination_rel_dev", c.profile0.max_coordination_rel_dev);
  // the failure mode: shear band in the rotation since the start of shear, and the bulge
  if (c.mem && sheared && !c.rot0.empty()) {
    const double zb = c.sim.wall(st.w_bot).pz, zt = c.sim.wall(st.w_top).pz;
    // slabs 2-8 mean diameters thick, scored by significance (the matched filter: a slab of fixed
    // thickness scored by contrast leans flatter than a thinner band); the layers within 1.5 d_max of
    // the platens and the membrane left out; rank weights (the fifth most rotated interior spheres), so
    // that a few fast rollers do not win, and whole cross-sections only (analysis.hpp)
    const BandResult b = detect_band(c.sim, 0, rotation_since(c.sim.particles(), c.rot0), zb, zt,
                                     0.5 * (sc.sample.d_min + sc.sample.d_max), 1.5 * sc.sample.d_max,
                                     0.5 * sc.sample.diameter - 1.5 * sc.sample.d_max,
                                     {kBandTopShare, true, BandScore::significance, {2, 3, 4, 5, 6, 7, 8}, true});
    j.add("band_found", b.found);
    j.add("band_dip_deg", b.dip_deg);
    j.add("band_dip_direction_deg", b.dip_direction_deg);
    j.add("band_axis_height", b.z_axis);
    j.add("band_contrast", b.contrast);
    j.add("band_top_share", kBandTopShare);
    j.add("band_ranked_share", b.share);
    j.add("band_rotation_share", b.rotation_share);
    j.add("band_sphere_fraction", b.fraction_inside);
    j.add("band_thickness", b.thickness);
    j.add("band_significance", b.significance);
    const BulgeProfile bp = bulge_profile(*c.mem, c.sim, zb, zt);
    j.add("bulge_index", bp.index);
    j.add("barrel_index", bp.barrel_index);
    std::string t;
    for (std::size_t k = 0; k < bp.tenths.size(); ++k) {  // (appended: the -Wrestrict false positive)
      if (k) t += ',';
      t += fmt(bp.tenths[k]);
    }
    j.add("bulge_profile_tenths", t);
  }
  j.add("version", std::string(DEM_VERSION) + " (git " + DEM_GIT_HASH + ")");
  // timing (differs between runs; everything above is a pure function of the input)
  const auto& clk = c.clock;
  const double wall =
      st.wall_seconds + std::chrono::duration<double>(std::chrono::steady_clock::now() - clk.t_start).count();
  // particle-steps of this run's processes: generation steps with the sample only, then everything
  const double steps = static_cast<double>(st.steps_timed + c.sim.step_count() - clk.steps_start);
  // generation steps count only if this run made the sample (a loaded sample's are not in `steps`)
  const bool made_sample = steps + static_cast<double>(st.gen_steps) > static_cast<double>(c.sim.step_count());
  const double gen = made_sample ? std::min(steps, static_cast<double>(st.gen_steps)) : 0.0;
  const double pst =
      gen * static_cast<double>(st.n_sample) + (steps - gen) * static_cast<double>(c.sim.particles().size());
  j.add("threads", static_cast<std::int64_t>(c.opt.threads));
  // The build's instruction set: results do not depend on it (docs/determinism.md), speed does.
  j.add("simd", std::string(DEM_SIMD_CHOICE) + ": " + dem::kernels::simd_arch_name() + " x" +
                    std::to_string(dem::kernels::kBatch));
  j.add("wall_seconds", wall);
  j.add("particle_steps_per_second", wall > 0 ? pst / wall : 0.0);
  // The membrane's own work (update + ring bonds) against full steps of the shear stage, this
  // process only (a resumed run times the part after the resume).
  j.add("timing_shear_steps", clk.shear_steps_timed);
  j.add("timing_shear_step_seconds", clk.shear_step_wall);
  j.add("timing_shear_membrane_seconds", clk.shear_membrane_wall);
  j.add("timing_shear_membrane_share", clk.shear_step_wall > 0 ? clk.shear_membrane_wall / clk.shear_step_wall : 0.0);
  return j.str();
}

}  // namespace dem::scenarios
