// Unit tests of the contact-model building blocks: series rule, shear rotation, Coulomb limit.
#include <catch2/catch.hpp>
#include <cmath>
#include "dem/kernels/contact_models.hpp"

using namespace dem;
using namespace dem::kernels;

TEST_CASE("series_stiffness: PFC series rule", "[unit][contact]") {
  CHECK(series_stiffness(1e7, 1e7) == Approx(5e6).epsilon(1e-15));
  CHECK(series_stiffness(1e7, 3e7) == Approx(7.5e6).epsilon(1e-15));
  CHECK(series_stiffness(0, 0) == 0);
  CHECK(series_stiffness(2e6, 3e6) == series_stiffness(3e6, 2e6));  // symmetric i <-> j
}

TEST_CASE("rotate_shear: exact rotation into the new contact plane keeps magnitude", "[unit][contact]") {
  const Real a = 0.3;  // rotate n about z by 0.3 rad
  Vec3<Real> n_old{1, 0, 0}, n{std::cos(a), std::sin(a), 0};
  Vec3<Real> fs{0, 2.0, 1.0};  // perpendicular to n_old
  rotate_shear(fs, n_old, n, Real(0));
  // Rodrigues about z by a: (0, 2, 1) -> (-2 sin a, 2 cos a, 1). Tolerance: a few ulp of the operands.
  CHECK(fs.x == Approx(-2 * std::sin(a)).epsilon(1e-14));
  CHECK(fs.y == Approx(2 * std::cos(a)).epsilon(1e-14));
  CHECK(fs.z == Approx(1.0).epsilon(1e-14));
  CHECK(std::fabs(dot(fs, n)) < 1e-15);
}

TEST_CASE("rotate_shear: twist about n by phi", "[unit][contact]") {
  Vec3<Real> n{0, 0, 1};
  Vec3<Real> fs{1.0, 0, 0};
  rotate_shear(fs, n, n, Real(0.5));
  CHECK(fs.x == Approx(std::cos(0.5)).epsilon(1e-15));
  CHECK(fs.y == Approx(std::sin(0.5)).epsilon(1e-15));
  CHECK(std::fabs(fs.z) < 1e-16);
}

TEST_CASE("rotate_shear: new contact (n_old = 0) leaves zero history zero", "[unit][contact]") {
  Vec3<Real> fs{0, 0, 0};
  rotate_shear(fs, Vec3<Real>{0, 0, 0}, Vec3<Real>{0, 1, 0}, Real(0.1));
  CHECK(fs.x == 0);
  CHECK(fs.y == 0);
  CHECK(fs.z == 0);
}

TEST_CASE("coulomb_limit: slip plateau is exactly mu Fn, dissipation = force x slip", "[unit][contact]") {
  Vec3<Real> fs{3.0, 4.0, 0};  // |fs| = 5
  const Real ks = 2.0;
  const Real e = coulomb_limit(fs, Real(2.5), ks);
  CHECK(std::sqrt(dot(fs, fs)) == Approx(2.5).epsilon(1e-15));
  CHECK(fs.x / fs.y == Approx(0.75).epsilon(1e-15));           // direction kept
  CHECK(e == Approx(2.5 * (5.0 - 2.5) / ks).epsilon(1e-15));  // friction force x slip
  Vec3<Real> stick{0.1, 0, 0};
  CHECK(coulomb_limit(stick, Real(1.0), ks) == 0);
  CHECK(stick.x == 0.1);
}
