// The membrane-fidelity mechanisms of issue 15 (docs/model.md D13-D15), each against its analytic
// expectation: damping against the platens' affine velocity field, hoop relief of the in-row rest
// lengths only, latex bonds between rows (unloaded by a change of radius, slack in compression), and
// the sample lattice in complete layers with equal platen clearance.
#include <catch2/catch.hpp>
#include <cmath>
#include <map>
#include <numbers>
#include "dem/core/scenes.hpp"
#include "dem/kernels/integrate.hpp"
#include "support/membrane_scenes.hpp"

using namespace dem;
using namespace dem::test;
namespace k = dem::kernels;
using membrane::AreaConvention;
using membrane::MembraneParams;

TEST_CASE("D13 damping frame: no damping force on a sphere moving with the frame; zero frame = PFC bit for bit",
          "[validation][damping]") {
  // One step of the integrator, exact arithmetic expectations: with v_z(t - dt/2) equal to the frame
  // velocity at the sphere, sign(v - v_ref) = 0 and the step is v += F/m dt; with a zero frame it is the
  // absolute-velocity damping v += (F - alpha |F| sign(v))/m dt.
  const Real dt = 1e-6, alpha = 0.7, m = 2e-5, f = 3e-3;
  auto step = [&](Real vz0, Real dvz, Real v_in, Real z_in) {
    std::vector<Real> x{0}, y{0}, z{z_in}, vx{0}, vy{0}, vz{v_in}, w{0}, rot{0}, fx{0}, fy{0}, fz{f}, t{0};
    std::vector<Real> im{1 / m}, ii{1}, one{1}, x0{0};
    k::IntegrateView v{x.data(),   y.data(),  z.data(),   vx.data(),  vy.data(),  vz.data(), w.data(),
                       w.data(),   w.data(),  rot.data(), rot.data(), rot.data(), fx.data(), fy.data(),
                       fz.data(),  t.data(),  t.data(),   t.data(),   im.data(),  ii.data(), one.data(),
                       one.data(), x0.data(), x0.data(),  x0.data()};
    v.frame_vz0 = vz0, v.frame_dvz_dz = dvz;
    k::integrate<false, false, k::ScalarTag>(k::BlockRange{0, 1}, v, dt, alpha);
    return vz[0];
  };
  // a sphere at z = 0.08 m in the field of a top platen at 0.1 m moving down at 0.05 m/s over a fixed bottom
  const Real dvz = -0.05 / 0.1, z = 0.08, v_ref = dvz * z;
  CHECK(step(0, dvz, v_ref, z) == v_ref + f / m * dt);                     // no drag with the frame
  CHECK(step(0, 0, v_ref, z) == v_ref + (f - alpha * f * -1.0) / m * dt);  // PFC: drag against the motion
  CHECK(step(0, 0, v_ref, z) != step(0, dvz, v_ref, z));
  CHECK(step(0, 0, 0.01, z) == 0.01 + (f - alpha * f) / m * dt);  // zero frame: absolute damping
}

TEST_CASE("D13 radial damping frame: no drag on a sphere moving with the sleeve's uniform expansion",
          "[validation][damping]") {
  // v_ref = (e_r x, e_r y, .): a sphere whose horizontal velocity is the radial field at its position
  // takes the undamped step in x and y; one slower or faster than the field is dragged towards it; a
  // zero rate is the axial frame alone, bit for bit (v_ref = +0). Scalar and SIMD lanes agree.
  const Real dt = 1e-6, alpha = 0.7, m = 2e-5, f = 3e-3, e_r = 0.8;
  auto step = [&](Real rate, Real x_in, Real y_in, Real vx_in, Real vy_in, bool simd) {
    const std::size_t n = 2 * k::kLanes;  // every lane the same sphere
    std::vector<Real> x(n, x_in), y(n, y_in), z(n, 0.05), vx(n, vx_in), vy(n, vy_in), vz(n, 0), w(n, 0), rot(n, 0);
    std::vector<Real> fx(n, f), fy(n, -f), fz(n, 0), t(n, 0), im(n, 1 / m), ii(n, 1), one(n, 1), x0(n, 0);
    k::IntegrateView v{x.data(),   y.data(),  z.data(),   vx.data(),  vy.data(),  vz.data(), w.data(),
                       w.data(),   w.data(),  rot.data(), rot.data(), rot.data(), fx.data(), fy.data(),
                       fz.data(),  t.data(),  t.data(),   t.data(),   im.data(),  ii.data(), one.data(),
                       one.data(), x0.data(), x0.data(),  x0.data()};
    v.frame_dvr_dr = rate;
    if (simd) k::integrate<false, false>(k::BlockRange{0, n}, v, dt, alpha);
    else k::integrate<false, false, k::ScalarTag>(k::BlockRange{0, n}, v, dt, alpha);
    for (std::size_t q = 1; q < n; ++q) REQUIRE((vx[q] == vx[0] && vy[q] == vy[0]));
    return std::pair{vx[0], vy[0]};
  };
  const Real x = 0.02, y = -0.015;
  for (bool simd : {false, true}) {
    INFO("simd " << simd);
    const auto with = step(e_r, x, y, e_r * x, e_r * y, simd);  // moving with the field: undamped
    CHECK(with.first == e_r * x + f / m * dt);
    CHECK(with.second == e_r * y + -f / m * dt);
    const auto fast = step(e_r, x, y, 2 * e_r * x, 2 * e_r * y, simd);  // faster outwards: dragged back
    CHECK(fast.first == 2 * e_r * x + (f - alpha * f) / m * dt);
    CHECK(fast.second == 2 * e_r * y + (-f + alpha * f) / m * dt);
    const auto slow = step(e_r, x, y, 0.5 * e_r * x, 0.5 * e_r * y, simd);  // slower: pushed on
    CHECK(slow.first == 0.5 * e_r * x + (f + alpha * f) / m * dt);
    CHECK(slow.second == 0.5 * e_r * y + (-f - alpha * f) / m * dt);
    // zero rate: absolute damping in x and y, whatever the position (v_ref = +0, even at x < 0)
    const auto zero = step(0, -x, y, e_r * x, e_r * y, simd);
    CHECK(zero.first == e_r * x + (f - alpha * f) / m * dt);
    CHECK(zero.second == e_r * y + (-f + alpha * f) / m * dt);
  }
}

TEST_CASE("D15 lattice: complete layers, the surplus removed from the whole column, equal platen clearance",
          "[validation][sample]") {
  core::CylinderSampleSpec sp;
  sp.n_particles = 1100, sp.d_min = 0.0015, sp.d_max = 0.003, sp.radius = 0.01, sp.seed = 7;
  core::ParticleSpec mat;
  const Real s0 = 0.7, spacing = 0.0027;
  const auto lat = core::cylinder_lattice(sp, mat, spacing, s0);
  REQUIRE(lat.specs.size() == sp.n_particles);
  const Real a = s0 * sp.d_max * std::max(1.0, spacing / (s0 * sp.d_max));
  Real z_min = 1e9, z_max = -1e9;
  for (const auto& q : lat.specs) z_min = std::min(z_min, q.z), z_max = std::max(z_max, q.z);
  CHECK(z_min == Approx(0.5 * a));              // bottom layer half a pitch above the bottom platen
  CHECK(lat.z_top - z_max == Approx(0.5 * a));  // and the top platen half a pitch above the top layer
  // the removed spheres come from every layer: no layer holds fewer than per_layer - 3 sigma of the
  // binomial removal (and the top layer is not the partial one)
  const auto full = core::cylinder_lattice(
      [&] {
        auto q = sp;
        q.n_particles = 1u << 20;
        return q;
      }(),
      mat, spacing, s0);
  std::map<long, int> per_layer;
  for (const auto& q : lat.specs) ++per_layer[std::lround(q.z / a - 0.5)];
  const std::size_t layers = per_layer.size();
  const double per = static_cast<double>(lat.specs.size()) / static_cast<double>(layers);
  int min_layer = 1 << 30, max_layer = 0;
  for (const auto& [layer, c] : per_layer) min_layer = std::min(min_layer, c), max_layer = std::max(max_layer, c);
  INFO("layers " << layers << ", spheres per layer " << min_layer << " .. " << max_layer << " (mean " << per << ")");
  CHECK(max_layer - min_layer <= 2 * 3 * std::sqrt(per) + 1);
  CHECK(per_layer.rbegin()->second > 0.8 * per);  // the top layer is not a partial one
  (void)full;
  // the old scheme: the top layer partial
  sp.complete_layers = false;
  const auto old = core::cylinder_lattice(sp, mat, spacing, s0);
  std::map<long, int> old_layer;
  for (const auto& q : old.specs) ++old_layer[std::lround(q.z / a - 0.5)];
  CHECK(old_layer.rbegin()->second < old_layer.begin()->second);
}

TEST_CASE("sample.jitter = xyz: the lattice points moved off their planes in z too, no two spheres overlapping",
          "[validation][sample]") {
  core::CylinderSampleSpec sp;
  sp.n_particles = 1100, sp.d_min = 0.0015, sp.d_max = 0.003, sp.radius = 0.01, sp.seed = 7;
  sp.start_size = 0.4, sp.jitter_xyz = true;
  core::ParticleSpec mat;
  const Real s0 = sp.start_size, spacing = 0.0027;
  const auto lat = core::cylinder_lattice(sp, mat, spacing, s0);
  REQUIRE(lat.specs.size() == sp.n_particles);
  const Real a = s0 * sp.d_max * std::max(1.0, spacing / (s0 * sp.d_max));
  const Real j = 0.5 * (a - s0 * sp.d_max);  // the documented amplitude, 0.75 mm here
  // every sphere inside the cylinder and between the platens, and no two overlapping (the amplitude is
  // the largest for which that holds whatever the draws)
  std::size_t overlaps = 0;
  for (std::size_t u = 0; u < lat.specs.size(); ++u) {
    const auto& p = lat.specs[u];
    CHECK(std::hypot(p.x, p.y) + p.radius <= sp.radius);
    CHECK(p.z - p.radius >= -1e-15);
    CHECK(p.z + p.radius <= lat.z_top + 1e-15);
    for (std::size_t w = u + 1; w < lat.specs.size(); ++w) {
      const auto& q = lat.specs[w];
      overlaps += std::hypot(p.x - q.x, p.y - q.y, p.z - q.z) < p.radius + q.radius;
    }
  }
  CHECK(overlaps == 0);
  // The planes of centres: the z structure amplitude |<exp(i 2 pi z / a)>| is 1 for centres on the
  // lattice planes (sample.jitter = xy) and |sinc(2 pi j / a)| = 0.565 for a uniform jitter of +-j; its
  // sampling error over 1,100 spheres is ~0.017, so +-0.05 tells the amplitude from half or twice it
  // (0.89, 0.09) and from no z jitter at all.
  const auto amplitude = [&](const std::vector<core::ParticleSpec>& specs) {
    double c = 0, s = 0;
    for (const auto& q : specs)
      c += std::cos(2 * std::numbers::pi * q.z / a), s += std::sin(2 * std::numbers::pi * q.z / a);
    return std::hypot(c, s) / static_cast<double>(specs.size());
  };
  const double kj = 2 * std::numbers::pi * j / a;
  CHECK(amplitude(lat.specs) == Approx(std::sin(kj) / kj).margin(0.05));
  sp.jitter_xyz = false;
  CHECK(amplitude(core::cylinder_lattice(sp, mat, spacing, s0).specs) == Approx(1.0).margin(1e-9));
}

TEST_CASE("sample.mixing_steps: the free flight before the growth mixes the lattice away and ends at rest",
          "[validation][sample]") {
  core::CylinderSampleSpec sp;
  sp.n_particles = 1100, sp.d_min = 0.0015, sp.d_max = 0.003, sp.radius = 0.01, sp.seed = 7, sp.porosity = 0.42;
  sp.start_size = 0.4, sp.jitter_xyz = true, sp.mixing_steps = 4000;
  core::Simulation sim;
  auto st = core::begin_cylinder_sample(sim, sp);
  // The lattice pitch along x of the lattice as placed: the largest |<exp(i 2 pi x / a)>| over the
  // pitches near the spacing (the jittered lattice: ~sinc(2 pi j / a), 0.5-0.6).
  const auto amplitude_x = [&](Real a) {
    const auto& ps = sim.particles();
    double c = 0, s = 0;
    for (std::size_t i = 0; i < ps.size(); ++i)
      c += std::cos(2 * std::numbers::pi * ps.x[i] / a), s += std::sin(2 * std::numbers::pi * ps.x[i] / a);
    return std::hypot(c, s) / static_cast<double>(ps.size());
  };
  double a_best = 0, before = 0;
  for (Real a = 0.0015; a < 0.0045; a += 1e-5)
    if (const double m = amplitude_x(a); m > before) before = m, a_best = a;
  const bool done = core::continue_cylinder_sample(sim, sp, st, [&](const core::CylinderSampleState& s) {
    return s.mixing_done < sp.mixing_steps;  // stop right after the flight
  });
  REQUIRE(!done);
  REQUIRE(st.mixing_done == sp.mixing_steps);
  const double after = amplitude_x(a_best);
  // Each sphere could fly +-3 d_max per component (the lattice's own order then keeps sinc(2 pi 3 d_max
  // / a) ~ 0.05 of it) and collides about twice on the way; the sampling floor over 1,100 spheres is
  // ~0.03. So 0.15 fails if the flight did not happen or went a spacing or less (measured: 0.70 before,
  // 0.031 after, at the 2.18 mm pitch).
  INFO("lattice amplitude along x at a = " << a_best << " m: " << before << " before, " << after << " after");
  CHECK(before > 0.4);
  CHECK(after < 0.15);
  const auto& ps = sim.particles();
  for (std::size_t i = 0; i < ps.size(); ++i) {
    REQUIRE(ps.vx[i] == 0);
    REQUIRE(ps.vy[i] == 0);
    REQUIRE(ps.vz[i] == 0);
    REQUIRE(std::hypot(ps.x[i], ps.y[i]) < sp.radius);
  }
}

TEST_CASE("sample.generation_friction: the spheres grow and consolidate with it, and relax with sample.friction",
          "[validation][sample]") {
  core::CylinderSampleSpec sp;
  sp.n_particles = 200, sp.d_min = 0.0015, sp.d_max = 0.003, sp.radius = 0.007, sp.seed = 3, sp.porosity = 0.42;
  sp.mu = 0.5, sp.mu_generation = 0.27, sp.max_consolidation_steps = 300;
  core::Simulation sim;
  auto st = core::begin_cylinder_sample(sim, sp);
  const auto& ps = sim.particles();
  std::size_t during = 0, relaxing = 0, after = 0, n = 0, steps_during = 0, steps_relaxing = 0;
  using S = core::CylinderSampleState;
  const bool done = core::continue_cylinder_sample(sim, sp, st, [&](const S& s) {
    const bool gen = s.phase == S::growth || s.phase == S::consolidation;
    (gen ? steps_during : steps_relaxing) += 1;
    for (std::size_t i = 0; i < ps.size(); ++i)
      if (ps.group[i] == sp.group) (gen ? during : relaxing) += ps.mu[i] != (gen ? sp.mu_generation : sp.mu);
    return true;  // go on
  });
  REQUIRE(done);
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.group[i] == sp.group) ++n, after += ps.mu[i] != sp.mu;
  CHECK(n == sp.n_particles);
  CHECK(steps_during > 0);
  CHECK(steps_relaxing > 0);
  CHECK(during == 0);    // every sphere at the generation friction at every step of the growth and consolidation
  CHECK(relaxing == 0);  // and at the sample's own friction in the relaxation after it
  CHECK(after == 0);
}

namespace {
/// A membrane on its rigid core, pressure p, settled.
MembraneScene settled(const MembraneParams& mp, Real p, Real r0, Real h, int steps) {
  auto s = make_membrane_scene(mp, true, 1e-7, r0, h);
  s.mem->set_pressure(p);
  s.sim->run(static_cast<std::uint64_t>(steps));
  return s;
}
MembraneParams base_params() {
  MembraneParams mp = membrane::legacy_defaults();  // the engine defaults these tests were written on
  mp.k_n = mp.k_s = 2e5;
  mp.area_convention = AreaConvention::centre;
  return mp;
}
Real max_axial(const MembraneScene& s, Real z0, Real z1) {
  const auto prof = s.mem->ring_bonds().axial_force_profile(*s.sim);
  const auto& rows = s.mem->rows();
  Real m = 0;
  for (std::size_t k = 0; k + 1 < rows.size(); ++k) {
    const Real zk = 0.5 * (rows[k].geom.z_mean + rows[k + 1].geom.z_mean);
    if (zk > z0 && zk < z1) m = std::max(m, std::fabs(prof[k]));
  }
  return m;
}
}  // namespace

TEST_CASE("D14 rest-length relief: 5 % inflation grows the bond radii, not the balls; hoop pull within the trigger",
          "[validation][membrane]") {
  const Real p = 1e5, r0 = 0.010, h = 0.04;
  MembraneParams mp = base_params();
  mp.hoop_relief_mode = MembraneParams::ReliefMode::rest_length;
  mp.hoop_trigger = MembraneParams::HoopTrigger::force;
  mp.hoop_force_fraction = 0.005;
  auto s = settled(mp, p, r0, h, 1500);
  const Real r_ball0 = s.sim->particles().radius[s.mem->begin() + s.mem->grid().cols * (s.mem->grid().rows / 2)];
  const int n_inc = 400;
  for (int g = 1; g <= n_inc; ++g) {
    s.sim->set_wall_radius(s.core_wall, r0 * (1 + 0.05 * g / n_inc));
    s.sim->run(20);
  }
  s.sim->run(1500);
  const auto& rows = s.mem->rows();
  const std::size_t mid = rows.size() / 2, o = mid * s.mem->grid().cols;
  const auto& ps = s.sim->particles();
  CHECK(ps.radius[s.mem->begin() + o] == r_ball0);  // contact radius and mass unchanged
  const Real rb = s.mem->ring_bonds().bond_r[o];
  // the in-row rest length tracks the circumference: the bond radius grows by ~5 % (+- one event's gap)
  CHECK(rb / r_ball0 - 1 == Approx(0.05).margin(0.005));
  // the in-row hoop pull on a ball stays below the trigger: K |gap| <= fraction f_h / (2 pi) (+ the
  // growth of one 100-step interval: 5 % over 8,000 steps, 6e-5 of r per interval)
  for (std::size_t k = 1; k + 1 < rows.size(); ++k) {
    if (rows[k].thickness <= 0 || rows[k].geom.z_mean < 0.1 * h || rows[k].geom.z_mean > 0.9 * h) continue;
    const Real pull = s.mem->ring_bonds().k_n() * std::fabs(rows[k].geom.mean_gap);
    const Real limit = mp.hoop_force_fraction * rows[k].f_h / (2 * std::numbers::pi);
    const Real one_interval = s.mem->ring_bonds().k_n() * 2 * std::numbers::pi * 0.05 * r0 / 8000.0 * 100 /
                              static_cast<Real>(s.mem->grid().cols);
    INFO("row " << k << ": pull " << pull << " N, limit " << limit << " N");
    CHECK(pull <= limit + one_interval);
  }
}

TEST_CASE("D14 latex bonds between rows: a 5 % inflation does not load them; the linear ones it does",
          "[validation][membrane]") {
  const Real p = 1e5, r0 = 0.010, h = 0.04;
  Real axial[2] = {0, 0};
  for (int latex = 0; latex < 2; ++latex) {
    MembraneParams mp = base_params();
    mp.hoop_relief_mode = MembraneParams::ReliefMode::rest_length;
    mp.hoop_trigger = MembraneParams::HoopTrigger::force;
    mp.latex_interrow = latex == 1;
    mp.interrow_compression_ratio = 0;
    auto s = settled(mp, p, r0, h, 1500);
    for (int g = 1; g <= 200; ++g) {
      s.sim->set_wall_radius(s.core_wall, r0 * (1 + 0.05 * g / 200));
      s.sim->run(20);
    }
    s.sim->run(1000);
    axial[latex] = max_axial(s, 0.2 * h, 0.8 * h);
  }
  const Real pa = p * std::numbers::pi * r0 * r0;  // the axial load scale p A
  INFO("largest axial force in the central rows: linear " << axial[0] << " N, latex " << axial[1] << " N; p A = " << pa
                                                          << " N");
  // Linear bonds between rows are stretched by the inflation's growth of the horizontal chord between
  // the rows' balls (+ 5 % of the half pitch); latex bonds are at rest whatever the radius. Both feel
  // the clamped sleeve's path over the cones between the inflated core and the clamped end rings
  // (the rows are pulled toward the ends), which is real: so the latex sleeve carries much less, not
  // nothing (measured: 39.5 N against 6.5 N, p A = 31 N).
  CHECK(axial[1] < 0.25 * axial[0]);
}

TEST_CASE("D14 latex bonds between rows: 5 % axial shortening of the sleeve carries no axial load (slack)",
          "[validation][membrane]") {
  const Real p = 1e5, r0 = 0.010, h = 0.04;
  Real axial[2] = {0, 0};
  for (int latex = 0; latex < 2; ++latex) {
    MembraneParams mp = base_params();
    mp.latex_interrow = latex == 1;
    mp.interrow_compression_ratio = 0;
    auto s = settled(mp, p, r0, h, 1500);
    // the top platen (and the top O-ring with it) down by 5 % of H, slowly
    const std::size_t top = 1;
    const Real v = -0.05 * h / (4000 * 1e-7);
    s.sim->set_wall_velocity(top, {0, 0, v});
    s.sim->run(4000);
    s.sim->set_wall_velocity(top, {0, 0, 0});
    s.sim->run(1000);
    axial[latex] = max_axial(s, 0.2 * h, 0.8 * h);
  }
  const Real pa = p * std::numbers::pi * r0 * r0;
  INFO("axial force after 5 % shortening: linear " << axial[0] << " N, latex " << axial[1] << " N; p A = " << pa
                                                   << " N");
  CHECK(axial[1] < 0.01 * pa);  // slack: the latex sleeve takes up the shortening
  CHECK(axial[0] > 0.5 * pa);   // the linear sleeve stands as a column
}
