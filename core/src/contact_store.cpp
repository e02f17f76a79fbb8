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
  for_each_real_field(*this, [&](const char*, auto& v) { v.assign(n, Real(0)); });
  resize_law_arrays(*this, n, n_constants, has_rolling);
}

kernels::ConstantColumns PairList::constant_columns() const { return const_columns(*this); }
kernels::MutableConstantColumns PairList::constant_columns() { return mutable_columns(*this); }

kernels::PairView PairList::view() {
  kernels::PairView v{};
  v.n_pairs = size(), v.i = i.data(), v.j = j.data(), v.constants = const_columns(*this);
#define DEM_X(name, doc) v.name = name.data();
  DEM_PAIR_REAL_FIELDS(DEM_X)
#undef DEM_X
  v.mr_x = mr_x.data(), v.mr_y = mr_y.data(), v.mr_z = mr_z.data();
  return v;
}

void WallContactList::resize(std::size_t n, std::size_t n_constants, bool has_rolling) {
  p.resize(n), w.resize(n);
  for_each_real_field(*this, [&](const char*, auto& v) { v.assign(n, Real(0)); });
  resize_law_arrays(*this, n, n_constants, has_rolling);
}

kernels::ConstantColumns WallContactList::constant_columns() const { return const_columns(*this); }
kernels::MutableConstantColumns WallContactList::constant_columns() { return mutable_columns(*this); }

kernels::WallContactView WallContactList::view() {
  kernels::WallContactView v{};
  v.n_entries = size(), v.p = p.data(), v.w = w.data(), v.constants = const_columns(*this);
#define DEM_X(name, doc) v.name = name.data();
  DEM_WALL_CONTACT_REAL_FIELDS(DEM_X)
#undef DEM_X
  v.mr_x = mr_x.data(), v.mr_y = mr_y.data(), v.mr_z = mr_z.data();
  return v;
}

}  // namespace dem::core
