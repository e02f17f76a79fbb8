// The sample preparation in resumable form (issue 16): stopped after any step, saved and loaded with
// its state, it continues bit-identically to the uninterrupted prepare_cylinder_sample.
#include <catch2/catch.hpp>
#include <cstring>
#include "dem/core/archive.hpp"
#include "dem/core/scenes.hpp"

using namespace dem;
using namespace dem::core;

namespace {
CylinderSampleSpec small_spec() {
  CylinderSampleSpec spec;
  spec.n_particles = 150;
  spec.d_min = 0.0015, spec.d_max = 0.0024, spec.radius = 0.008;
  spec.max_consolidation_steps = 3000;
  spec.seed = 5;
  return spec;
}
SimParams params() {
  SimParams p;
  p.skin = 2e-4;
  p.check_timestep = false;
  return p;
}
bool same_bits(const AlignedVector<Real>& a, const AlignedVector<Real>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Real)) == 0;
}
}  // namespace

TEST_CASE("sample preparation: stopped after any step, checkpointed and continued, it is bit-identical",
          "[unit][scenes]") {
  const CylinderSampleSpec spec = small_spec();
  Simulation ref(params());
  const CylinderSample whole = prepare_cylinder_sample(ref, spec);
  REQUIRE(whole.steps > 20000);
  // growth (first step, inside and at the end of an increment), consolidation, final relaxation
  for (const std::uint64_t stop_after : {std::uint64_t(1), std::uint64_t(400), std::uint64_t(7123),
                                         std::uint64_t(20001), std::uint64_t(whole.steps - 50)}) {
    INFO("stopped after step " << stop_after);
    Simulation a(params());
    CylinderSampleState st = begin_cylinder_sample(a, spec);
    std::uint64_t calls = 0;
    REQUIRE_FALSE(
        continue_cylinder_sample(a, spec, st, [&](const CylinderSampleState&) { return ++calls < stop_after; }));
    CHECK(a.step_count() == stop_after);
    OutArchive out;
    a.save_state(out);
    out.write("sample_state", 1, st);
    Simulation b(params());
    InArchive in(out.bytes());
    b.load_state(in);
    CylinderSampleState st2;
    in.read("sample_state", 1, st2);
    CHECK(in.at_end());
    REQUIRE(continue_cylinder_sample(b, spec, st2));
    CHECK(st2.phase == CylinderSampleState::done);
    CHECK(st2.out.steps == whole.steps);
    CHECK(st2.out.height == whole.height);
    const auto& p = b.particles();
    const auto& q = ref.particles();
    CHECK(same_bits(p.x, q.x));
    CHECK(same_bits(p.z, q.z));
    CHECK(same_bits(p.vz, q.vz));
    CHECK(same_bits(p.radius, q.radius));
    CHECK(b.wall(st2.out.top).pz == ref.wall(whole.top).pz);
  }
}
