// SoA contact storage sizing and views.
#include "dem/core/contact_store.hpp"

namespace dem::core {

namespace {
template <class L> void resize_law_arrays(L& l, std::size_t n, std::size_t n_constants, bool has_rolling) {
  for (std::size_t q = 0; q < l.constants.size(); ++q) {
    if (q < n_constants) l.constants[q].assign(n, Real(0));
    else l.constants[q].clear();
  }
  for (auto* v : {&l.mr_x, &l.mr_y, &l.mr_z}) {
    if (has_rolling) v->assign(n, Real(0));
    else v->clear();
  }
}
template <class L> kernels::ConstantColumns const_columns(const L& l) {
  kernels::ConstantColumns c{};
  for (std::size_t q = 0; q < c.size(); ++q) c[q] = l.constants[q].data();
  return c;
}
template <class L> kernels::MutableConstantColumns mutable_columns(L& l) {
  kernels::MutableConstantColumns c{};
  for (std::size_t q = 0; q < c.size(); ++q) c[q] = l.constants[q].data();
  return c;
}
}  // namespace

void PairList::resize(std::size_t n, std::size_t n_constants, bool has_rolling) {
  i.resize(n), j.resize(n);
  for (auto* v : {&fs_x, &fs_y, &fs_z, &n_x, &n_y, &n_z, &f_x, &f_y, &f_z, &ti_x, &ti_y, &ti_z, &tj_x, &tj_y, &tj_z,
                  &overlap, &e_elastic, &e_slip, &e_visc})
    v->assign(n, Real(0));
  resize_law_arrays(*this, n, n_constants, has_rolling);
}

kernels::ConstantColumns PairList::constant_columns() const { return const_columns(*this); }
kernels::MutableConstantColumns PairList::constant_columns() { return mutable_columns(*this); }

kernels::PairView PairList::view() {
  kernels::PairView v{size(),      i.data(),       j.data(),         const_columns(*this), fs_x.data(),  fs_y.data(),
                      fs_z.data(), n_x.data(),     n_y.data(),       n_z.data(),           f_x.data(),   f_y.data(),
                      f_z.data(),  ti_x.data(),    ti_y.data(),      ti_z.data(),          tj_x.data(),  tj_y.data(),
                      tj_z.data(), overlap.data(), e_elastic.data(), e_slip.data(),        e_visc.data()};
  v.mr_x = mr_x.data(), v.mr_y = mr_y.data(), v.mr_z = mr_z.data();
  return v;
}

void WallContactList::resize(std::size_t n, std::size_t n_constants, bool has_rolling) {
  p.resize(n), w.resize(n);
  for (auto* v : {&fs_x, &fs_y, &fs_z, &n_x, &n_y, &n_z, &f_x, &f_y, &f_z, &t_x, &t_y, &t_z, &overlap, &e_elastic,
                  &e_slip, &e_visc})
    v->assign(n, Real(0));
  resize_law_arrays(*this, n, n_constants, has_rolling);
}

kernels::ConstantColumns WallContactList::constant_columns() const { return const_columns(*this); }
kernels::MutableConstantColumns WallContactList::constant_columns() { return mutable_columns(*this); }

kernels::WallContactView WallContactList::view() {
  kernels::WallContactView v{size(),      p.data(),       w.data(),         const_columns(*this), fs_x.data(),
                             fs_y.data(), fs_z.data(),    n_x.data(),       n_y.data(),           n_z.data(),
                             f_x.data(),  f_y.data(),     f_z.data(),       t_x.data(),           t_y.data(),
                             t_z.data(),  overlap.data(), e_elastic.data(), e_slip.data(),        e_visc.data()};
  v.mr_x = mr_x.data(), v.mr_y = mr_y.data(), v.mr_z = mr_z.data();
  return v;
}

}  // namespace dem::core
