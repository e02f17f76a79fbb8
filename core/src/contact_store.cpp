// SoA contact storage sizing and views.
#include "dem/core/contact_store.hpp"

namespace dem::core {

void PairList::resize(std::size_t n) {
  i.resize(n), j.resize(n);
  for (auto* v : {&k_n, &k_s, &mu, &c_n, &c_s, &fs_x, &fs_y, &fs_z, &n_x, &n_y, &n_z, &f_x, &f_y, &f_z,
                  &ti_x, &ti_y, &ti_z, &tj_x, &tj_y, &tj_z, &overlap, &e_elastic, &e_slip, &e_visc})
    v->assign(n, Real(0));
}

kernels::PairView PairList::view() {
  return {size(),       i.data(),    j.data(),    k_n.data(),  k_s.data(),  mu.data(),
          c_n.data(),   c_s.data(),  fs_x.data(), fs_y.data(), fs_z.data(), n_x.data(),
          n_y.data(),   n_z.data(),  f_x.data(),  f_y.data(),  f_z.data(),  ti_x.data(),
          ti_y.data(),  ti_z.data(), tj_x.data(), tj_y.data(), tj_z.data(), overlap.data(),
          e_elastic.data(), e_slip.data(), e_visc.data()};
}

void WallContactList::resize(std::size_t n) {
  p.resize(n), w.resize(n);
  for (auto* v : {&k_n, &k_s, &mu, &c_n, &c_s, &fs_x, &fs_y, &fs_z, &n_x, &n_y, &n_z, &f_x, &f_y, &f_z,
                  &t_x, &t_y, &t_z, &overlap, &e_elastic, &e_slip, &e_visc})
    v->assign(n, Real(0));
}

kernels::WallContactView WallContactList::view() {
  return {size(),      p.data(),    w.data(),    k_n.data(),     k_s.data(),    mu.data(),
          c_n.data(),  c_s.data(),  fs_x.data(), fs_y.data(),    fs_z.data(),   n_x.data(),
          n_y.data(),  n_z.data(),  f_x.data(),  f_y.data(),     f_z.data(),    t_x.data(),
          t_y.data(),  t_z.data(),  overlap.data(), e_elastic.data(), e_slip.data(), e_visc.data()};
}

}  // namespace dem::core
