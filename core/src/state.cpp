// Checkpoint state of the engine objects (archive.hpp): archive files and the save/load pairs of
// ParticleStore, Simulation and BondStore. Every member that carries state from one step to the next
// is written, in declaration order, so a restored object steps bit-identically.
#include <sys/stat.h>
#include <unistd.h>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include "dem/core/archive.hpp"
#include "dem/core/bond_store.hpp"
#include "dem/core/simulation.hpp"

namespace dem::core {

std::uint64_t fnv1a64(std::string_view bytes) noexcept {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

namespace {
struct FileHeader {
  char magic[8];
  std::uint32_t version;
  std::uint32_t reserved;
  std::uint64_t size;
  std::uint64_t checksum;
};
static_assert(sizeof(FileHeader) == 32);
}  // namespace

void write_archive_file(const std::string& path, std::string_view magic, std::uint32_t version,
                        std::string_view payload) {
  if (magic.size() != 8) throw ArchiveError("archive magic must be 8 characters");
  FileHeader h{};
  std::memcpy(h.magic, magic.data(), 8);
  h.version = version;
  h.size = payload.size();
  h.checksum = fnv1a64(payload);
  // A temporary name unique to this process: concurrent writers of the same file (a pressure sweep
  // generating one shared sample) each rename a complete file. On any failure the temporary file is
  // removed (a full disk is not kept full by it) and the previous file, if any, stays as it was.
  const std::string tmp = path + ".tmp." + std::to_string(static_cast<long long>(::getpid()));
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw ArchiveError(path + ": cannot open " + tmp + " for writing: " + std::strerror(errno));
  auto fail = [&](const char* what, int err) {
    if (f) std::fclose(f);
    std::remove(tmp.c_str());
    throw ArchiveError(path + ": " + what + ": " + std::strerror(err) + " (" + tmp + " removed; the previous " +
                       "file, if any, is kept)");
  };
  if (std::fwrite(&h, sizeof h, 1, f) != 1) fail("write failed", errno);
  if (!payload.empty() && std::fwrite(payload.data(), 1, payload.size(), f) != payload.size())
    fail("write failed", errno);
  if (std::fflush(f) != 0) fail("write failed", errno);
  const int rc = std::fclose(f);
  f = nullptr;
  if (rc != 0) fail("write failed", errno);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) fail("cannot rename the temporary file", errno);
}

std::string read_archive_file(const std::string& path, std::string_view magic, std::uint32_t version,
                              std::uint64_t max_bytes) {
  // Only a regular file is read (a FIFO would block, /dev/zero would never end), and only as many
  // bytes as it has, once: no unbounded read, no copies beyond the payload itself.
  struct stat sb {};
  if (::stat(path.c_str(), &sb) != 0)
    throw ArchiveError(path + ": cannot open (missing or unreadable): " + std::strerror(errno));
  if (S_ISDIR(sb.st_mode)) throw ArchiveError(path + ": is a directory, not a " + std::string(magic) + " file");
  if (!S_ISREG(sb.st_mode)) throw ArchiveError(path + ": not a regular file (a FIFO, device or socket); refused");
  const auto size = static_cast<std::uint64_t>(sb.st_size);
  if (size < sizeof(FileHeader))
    throw ArchiveError(path + ": truncated (" + std::to_string(size) + " bytes, shorter than the header)");
  if (max_bytes == 0) {  // the machine's physical memory: a larger state cannot be loaded anyway
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
    max_bytes = pages > 0 && page > 0 ? static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(page)
                                      : std::uint64_t(1) << 40;
  }
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw ArchiveError(path + ": cannot open (missing or unreadable): " + std::strerror(errno));
  FileHeader h{};
  const bool got_header = std::fread(&h, sizeof h, 1, f) == 1;
  auto fail = [&](const std::string& what) {
    std::fclose(f);
    throw ArchiveError(path + ": " + what);
  };
  if (!got_header) fail("cannot read the header: " + std::string(std::strerror(errno)));
  if (std::string_view(h.magic, 8) != magic)
    fail("not a " + std::string(magic) + " file (foreign or corrupted header)");
  if (h.version != version)
    fail("format version " + std::to_string(h.version) + ", this build reads version " + std::to_string(version) +
         " (incompatible)");
  if (h.size != size - sizeof h)
    fail("truncated or padded (header says " + std::to_string(h.size) + " payload bytes, file has " +
         std::to_string(size - sizeof h) + ")");
  if (size > max_bytes)
    fail(std::to_string(size) + " bytes, more than the limit of " + std::to_string(max_bytes) +
         " bytes (this machine's memory); refused");
  std::string payload(static_cast<std::size_t>(h.size), '\0');
  if (!payload.empty() && std::fread(payload.data(), 1, payload.size(), f) != payload.size())
    fail("read failed (truncated while reading?)");
  std::fclose(f);
  if (fnv1a64(payload) != h.checksum) throw ArchiveError(path + ": checksum mismatch (corrupted)");
  return payload;
}

// --- ParticleStore ----------------------------------------------------------------------------------
namespace {
template <class Ar, class PS> void particle_arrays(Ar& ar, PS& s) {
  PS::for_each_real_field(s, [&](const char*, auto& v, Real) { ar.io(v); });
  PS::for_each_tag_field(s, [&](const char*, auto& v) { ar.io(v); });
}
}  // namespace

void ParticleStore::save_state(OutArchive& ar) const {
  ar.tag("particles");
  particle_arrays(ar, *this);
  ar.io(static_cast<std::uint64_t>(n_));
  ar.io(blocks_);
  ar.io(index_of_id_);
}

void ParticleStore::load_state(InArchive& ar) {
  ar.tag("particles");
  particle_arrays(ar, *this);
  std::uint64_t n = 0;
  ar.io(n);
  n_ = static_cast<std::size_t>(n);
  ar.io(blocks_);
  ar.io(index_of_id_);
  const std::size_t np = x.size();
  bool ok = n_ <= np && np % kernels::kLanes == 0 && np - n_ < kernels::kLanes && id.size() == n_ &&
            group.size() == n_ && flags.size() == n_ && material.size() == n_ && index_of_id_.size() == n_;
  for (const auto* v : {&vx, &radius, &mass, &inv_inertia, &free_t, &x0}) ok = ok && v->size() == np;
  for (const Block& b : blocks_) ok = ok && b.begin <= b.end && b.end <= n_;
  for (std::size_t k = 0; ok && k < n_; ++k) ok = id[k] < n_ && index_of_id_[id[k]] == k;
  if (!ok) throw ArchiveError(ar.origin() + ": inconsistent particle arrays (corrupted state)");
}

// --- Simulation -------------------------------------------------------------------------------------
namespace {
template <class Ar, class PL> void pair_arrays(Ar& ar, PL& p) {
  ar.io(p.i), ar.io(p.j), ar.io(p.row), ar.io(p.tr_row), ar.io(p.tr_idx);
  for (auto& v : p.constants) ar.io(v);
  PL::for_each_real_field(p, [&](const char*, auto& v) { ar.io(v); });
  ar.io(p.mr_x), ar.io(p.mr_y), ar.io(p.mr_z);
}
template <class Ar, class WL> void wall_contact_arrays(Ar& ar, WL& w) {
  ar.io(w.p), ar.io(w.w), ar.io(w.row);
  for (auto& v : w.constants) ar.io(v);
  WL::for_each_real_field(w, [&](const char*, auto& v) { ar.io(v); });
  ar.io(w.mr_x), ar.io(w.mr_y), ar.io(w.mr_z);
}
}  // namespace

void Simulation::save_state(OutArchive& ar) const {
  ar.tag("simulation.2");  // .2: SimParams with the contact law (contact_law, hertz_mindlin, rolling)
  ar.io(params_);
  particles_.save_state(ar);
  ar.tag("walls.2");  // .2: WallGeom::plane_group
  ar.io(walls_);
  ar.io(static_cast<std::uint64_t>(wall_props_.size()));
  for (const WallProps& w : wall_props_) {
    ar.io(w.name);
    ar.io(w.k_n), ar.io(w.k_s), ar.io(w.mu), ar.io(w.moved), ar.io(w.force), ar.io(w.n_contacts), ar.io(w.sum_k_n);
  }
  ar.io(wall_enabled_);
  ar.tag("contacts.2");  // .2: the law's constant columns, rolling history
  pair_arrays(ar, pairs_);
  wall_contact_arrays(ar, wall_contacts_);
  ar.io(pair_history_);
  ar.io(wall_history_);
  ar.io(exclude_);
  ar.io(excluded_pairs_);
  ar.io(has_pair_exclusion_);
  ar.tag("counters");
  ar.io(ledger_);
  ar.io(needs_rebuild_);
  ar.io(step_), ar.io(n_rebuilds_), ar.io(time_), ar.io(max_disp2_);
}

void Simulation::load_state(InArchive& ar) {
  ar.tag("simulation.2");
  SimParams p{};
  ar.io(p);
  particles_.load_state(ar);
  ar.tag("walls.2");  // .2: WallGeom::plane_group
  ar.io(walls_);
  std::uint64_t nw = 0;
  ar.io(nw);
  if (nw != walls_.size()) throw ArchiveError(ar.origin() + ": inconsistent wall tables (corrupted state)");
  wall_props_.assign(nw, WallProps{});
  for (WallProps& w : wall_props_) {
    ar.io(w.name);
    ar.io(w.k_n), ar.io(w.k_s), ar.io(w.mu), ar.io(w.moved), ar.io(w.force), ar.io(w.n_contacts), ar.io(w.sum_k_n);
  }
  ar.io(wall_enabled_);
  ar.tag("contacts.2");  // .2: the law's constant columns, rolling history
  pair_arrays(ar, pairs_);
  wall_contact_arrays(ar, wall_contacts_);
  ar.io(pair_history_);
  ar.io(wall_history_);
  ar.io(exclude_);
  ar.io(excluded_pairs_);
  ar.io(has_pair_exclusion_);
  ar.tag("counters");
  ar.io(ledger_);
  ar.io(needs_rebuild_);
  ar.io(step_), ar.io(n_rebuilds_), ar.io(time_), ar.io(max_disp2_);
  if (wall_enabled_.size() != walls_.size()) throw ArchiveError(ar.origin() + ": inconsistent wall tables");
  const std::size_t n = particles_.size();
  bool ok = pairs_.j.size() == pairs_.i.size() && pairs_.f_x.size() == pairs_.i.size() &&
            wall_contacts_.w.size() == wall_contacts_.p.size();
  for (std::size_t c = 0; ok && c < pairs_.i.size(); ++c) ok = pairs_.i[c] < n && pairs_.j[c] < n;
  for (std::size_t c = 0; ok && c < wall_contacts_.p.size(); ++c)
    ok = wall_contacts_.p[c] < n && wall_contacts_.w[c] < walls_.size();
  if (!ok) throw ArchiveError(ar.origin() + ": inconsistent contact lists (corrupted state)");
  modules_.clear();  // not state: their owners re-register on their own restore
  try {
    params_ = p;    // the restored contact lists already have this law's constants and history
    set_params(p);  // validates and selects the compiled variant
  } catch (const InvalidInput& e) {
    throw ArchiveError(ar.origin() + ": invalid engine parameters: " + e.what());
  }
  // The contact lists must have the columns of the restored law (the kernels read them unchecked).
  visit_contact_law(p.contact_law, p.has_rolling(), [&]<class Law>() {
    auto shaped = [](const auto& l, std::size_t m) {
      bool good = true;
      for (std::size_t q = 0; q < Law::n_constants; ++q) good = good && l.constants[q].size() == m;
      if constexpr (Law::has_rolling) good = good && l.mr_x.size() == m && l.mr_y.size() == m && l.mr_z.size() == m;
      return good;
    };
    if (!shaped(pairs_, pairs_.size()) || !shaped(wall_contacts_, wall_contacts_.size()))
      throw ArchiveError(ar.origin() + ": contact lists without the constants of the " +
                         contact_law_name(p.contact_law) + " law (corrupted state)");
  });
}

// --- BondStore --------------------------------------------------------------------------------------
namespace {
template <class Ar, class BS> void bond_arrays(Ar& ar, BS& b) {
  ar.io(b.id_a), ar.io(b.id_b), ar.io(b.i), ar.io(b.j), ar.io(b.kind), ar.io(b.is_intact);
  BS::for_each_real_field(b, [&](const char*, auto& v) { ar.io(v); });
  ar.io(b.mode);
  for (auto* v : {&b.bfx, &b.bfy, &b.bfz, &b.btx, &b.bty, &b.btz}) ar.io(*v);
}
}  // namespace

void BondStore::save_state(OutArchive& ar) const {
  ar.tag("bonds");
  bond_arrays(ar, *this);
  ar.io(std::uint8_t{1}),
      ar.io(static_cast<std::uint64_t>(grain_bonds));  // 1: the former accumulate flag (the store always adds)
  ar.io(dirty_), ar.io(indexed_rebuilds_), ar.io(static_cast<std::uint64_t>(indexed_n_));
  ar.io(adj_row_), ar.io(adj_entry_), ar.io(keys_sorted_), ar.io(log_);
  ar.io(static_cast<std::uint64_t>(n_intact_));
  ar.io(static_cast<std::uint64_t>(n_intact_kind_[0])), ar.io(static_cast<std::uint64_t>(n_intact_kind_[1]));
  ar.io(elastic_);
}

void BondStore::load_state(InArchive& ar) {
  ar.tag("bonds");
  bond_arrays(ar, *this);
  std::uint64_t g = 0, in = 0, n0 = 0, n1 = 0, nt = 0;
  std::uint8_t former_accumulate = 0;  // kept for the format; the store always adds now
  ar.io(former_accumulate), ar.io(g);
  grain_bonds = static_cast<std::size_t>(g);
  ar.io(dirty_), ar.io(indexed_rebuilds_), ar.io(in);
  indexed_n_ = static_cast<std::size_t>(in);
  ar.io(adj_row_), ar.io(adj_entry_), ar.io(keys_sorted_), ar.io(log_);
  ar.io(nt), ar.io(n0), ar.io(n1);
  n_intact_ = nt, n_intact_kind_[0] = n0, n_intact_kind_[1] = n1;
  ar.io(elastic_);
  const std::size_t nb = id_a.size(), np = sim_->particles().size();
  bool ok = grain_bonds > 0 && id_b.size() == nb && i.size() == nb && j.size() == nb && kind.size() == nb &&
            is_intact.size() == nb && f_x.size() == nb && mode.size() == nb && n_intact_ <= nb;
  for (std::size_t k = 0; ok && k < nb; ++k) ok = id_a[k] < np && id_b[k] < np && i[k] < np && j[k] < np;
  if (!ok) throw ArchiveError(ar.origin() + ": inconsistent bond arrays (corrupted state)");
  attached_ = false;
  if (nb > 0) attach();
}

}  // namespace dem::core
