// Checkpoint state of the membrane (archive.hpp): everything that carries from one step to the next,
// as the fields of the section "membrane" (then the ring bonds' own section).
#include "dem/core/archive.hpp"
#include "dem/membrane/membrane.hpp"

namespace dem::membrane {

namespace {
constexpr std::uint32_t kMembraneVersion = 1;  // archive.hpp: bump when the meaning of stored data changes
}  // namespace

/// The fields of the membrane's section, one list for saving and loading (friend of Membrane).
struct StateFields {
  template <class V, class M> static void membrane(V& v, M& m) {
    v("geometry", m.geom_), v("params", m.prm_), v("grid", m.grid_), v("begin", m.begin_);
    v("r_m", m.r_m_), v("r_c", m.r_c_), v("dz", m.dz_), v("p", m.p_), v("rows", m.rows_);
    v("skirt", m.skirt_), v("skirt_offset", m.skirt_offset_), v("n_growth_total", m.n_growth_total_);
  }
};

void Membrane::save_state(core::OutArchive& ar) const {
  ar.section("membrane", kMembraneVersion, [&](core::FieldWriter& v) { StateFields::membrane(v, *this); });
  ring_.save_state(ar);
}

std::unique_ptr<Membrane> Membrane::restore(Simulation& sim, core::BondStore& /*bonds*/, core::InArchive& ar) {
  std::unique_ptr<Membrane> m(new Membrane(sim));
  // A parameter missing from an older checkpoint keeps the value it was run with: the engine default
  // of the time (the defaults of these became the reference values in issue 17; the format is the same).
  m->prm_ = legacy_defaults();
  ar.section("membrane", kMembraneVersion, [&](core::FieldReader& v) { StateFields::membrane(v, *m); });
  m->ring_.load_state(ar);
  m->ring_.shear_rotation = m->prm_.shear_rotation;  // a kernel variant, not ring-bond state
  const auto& ps = sim.particles();
  const bool ok = m->grid_.cols >= 3 && m->rows_.size() == m->grid_.rows && m->begin_ + m->grid_.size() <= ps.size() &&
                  m->geom_.bottom_wall < sim.n_walls() && m->geom_.top_wall < sim.n_walls() &&
                  (!m->prm_.has_skirts || (m->skirt_[0] < sim.n_walls() && m->skirt_[1] < sim.n_walls())) &&
                  (m->prm_.shear_rotation == RingBonds::ShearRotation::exact ||
                   m->prm_.shear_rotation == RingBonds::ShearRotation::first_order);
  if (!ok) throw core::ArchiveError(ar.origin() + ": inconsistent membrane state (corrupted)");
  m->attach();
  return m;
}

}  // namespace dem::membrane
