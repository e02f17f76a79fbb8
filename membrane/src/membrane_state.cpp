// Checkpoint state of the membrane (archive.hpp): everything that carries from one step to the next.
#include <type_traits>
#include "dem/core/archive.hpp"
#include "dem/membrane/membrane.hpp"

namespace dem::membrane {

static_assert(std::is_trivially_copyable_v<RowState> && std::is_trivially_copyable_v<MembraneParams> &&
              std::is_trivially_copyable_v<MembraneGeometry> && std::is_trivially_copyable_v<RingGrid>);

void Membrane::save_state(core::OutArchive& ar) const {
  ar.tag("membrane.3");  // .2: MembraneParams::shear_rotation; .3: relief mode, trigger, compression ratio
  ar.io(geom_), ar.io(prm_), ar.io(grid_);
  ar.io(static_cast<std::uint64_t>(begin_));
  ar.io(r_m_), ar.io(r_c_), ar.io(dz_), ar.io(p_);
  ar.io(rows_);
  ar.io(skirt_), ar.io(skirt_offset_);
  ar.io(static_cast<std::uint64_t>(n_growth_total_));
  ring_.save_state(ar);
}

std::unique_ptr<Membrane> Membrane::restore(Simulation& sim, core::BondStore& /*bonds*/, core::InArchive& ar) {
  std::unique_ptr<Membrane> m(new Membrane(sim));
  ar.tag("membrane.3");
  ar.io(m->geom_), ar.io(m->prm_), ar.io(m->grid_);
  std::uint64_t begin = 0, n_growth = 0;
  ar.io(begin);
  m->begin_ = static_cast<std::size_t>(begin);
  ar.io(m->r_m_), ar.io(m->r_c_), ar.io(m->dz_), ar.io(m->p_);
  ar.io(m->rows_);
  ar.io(m->skirt_), ar.io(m->skirt_offset_);
  ar.io(n_growth);
  m->n_growth_total_ = static_cast<std::size_t>(n_growth);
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
