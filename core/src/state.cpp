// Checkpoint state of the engine objects (archive.hpp): archive files and the save/load pairs of
// ParticleStore, Simulation and BondStore, as named sections of named fields. Every member that
// carries state from one step to the next is written, so a restored object steps bit-identically.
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
    fail("format version " + std::to_string(h.version) + ", written by " +
         (h.version < version ? "an older" : "a newer") + " build; this build reads format version " +
         std::to_string(version) + " only (incompatible: use the build that wrote it)");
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
/// Section versions (archive.hpp: bump when the meaning of stored data changes).
constexpr std::uint32_t kSimulationVersion = 1, kParticlesVersion = 1, kWallsVersion = 1, kContactsVersion = 1,
                        kCountersVersion = 1, kBondsVersion = 1;

template <class V, class PS> void particle_fields(V& v, PS& s) {
  // the arrays of DEM_PARTICLE_REAL_FIELDS and DEM_PARTICLE_TAG_FIELDS, by their member names
  PS::for_each_real_field(s, [&](const char* name, auto& a, Real) { v(name, a); });
  PS::for_each_tag_field(s, [&](const char* name, auto& a) { v(name, a); });
}
}  // namespace

/// The fields of the engine objects' sections, one list for saving and loading (friend of the objects).
struct StateFields {
  template <class V, class PS> static void particles(V& v, PS& s) {
    particle_fields(v, s);
    v("n", s.n_), v("blocks", s.blocks_), v("index_of_id", s.index_of_id_);
  }
  template <class V, class S> static void walls(V& v, S& s) {
    v("geometry", s.walls_), v("props", s.wall_props_), v("enabled", s.wall_enabled_);
  }
  template <class V, class S> static void contacts(V& v, S& s) {
    v("pairs", s.pairs_), v("wall_contacts", s.wall_contacts_), v("pair_history", s.pair_history_);
    v("wall_history", s.wall_history_), v("exclude", s.exclude_), v("excluded_pairs", s.excluded_pairs_);
    v("has_pair_exclusion", s.has_pair_exclusion_);
  }
  template <class V, class S> static void counters(V& v, S& s) {
    v("ledger", s.ledger_), v("needs_rebuild", s.needs_rebuild_), v("step", s.step_), v("n_rebuilds", s.n_rebuilds_);
    v("time", s.time_), v("max_disp2", s.max_disp2_);
  }
  template <class V, class B> static void bonds(V& v, B& b);
};

void ParticleStore::save_state(OutArchive& ar) const {
  ar.section("particles", kParticlesVersion, [&](FieldWriter& v) { StateFields::particles(v, *this); });
}

void ParticleStore::load_state(InArchive& ar) {
  ar.section("particles", kParticlesVersion, [&](FieldReader& v) { StateFields::particles(v, *this); });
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
const std::string& constants_name(std::size_t q) {
  static const auto names = [] {
    std::array<std::string, kernels::kMaxContactConstants> n;
    for (std::size_t k = 0; k < n.size(); ++k) n[k] = "constants[" + std::to_string(k) + "]";
    return n;
  }();
  return names[q];
}
template <class V, class PL> void pair_fields(V& v, PL& p) {
  v("i", p.i), v("j", p.j), v("row", p.row), v("tr_row", p.tr_row), v("tr_idx", p.tr_idx);
  for (std::size_t q = 0; q < p.constants.size(); ++q) v(constants_name(q), p.constants[q]);
  PL::for_each_real_field(p, [&](const char* name, auto& a) { v(name, a); });  // DEM_PAIR_REAL_FIELDS
  v("mr_x", p.mr_x), v("mr_y", p.mr_y), v("mr_z", p.mr_z);
}
template <class V, class WL> void wall_contact_fields(V& v, WL& w) {
  v("p", w.p), v("w", w.w), v("row", w.row);
  for (std::size_t q = 0; q < w.constants.size(); ++q) v(constants_name(q), w.constants[q]);
  WL::for_each_real_field(w, [&](const char* name, auto& a) { v(name, a); });  // DEM_WALL_CONTACT_REAL_FIELDS
  v("mr_x", w.mr_x), v("mr_y", w.mr_y), v("mr_z", w.mr_z);
}
}  // namespace

// The contact lists as nested fields ("pairs.i", "wall_contacts.p", ...).
template <class V> void fields(V& v, PairList& p) { pair_fields(v, p); }
template <class V> void fields(V& v, WallContactList& w) { wall_contact_fields(v, w); }

void Simulation::save_state(OutArchive& ar) const {
  ar.write("simulation", kSimulationVersion, params_);
  particles_.save_state(ar);
  ar.section("walls", kWallsVersion, [&](FieldWriter& v) { StateFields::walls(v, *this); });
  ar.section("contacts", kContactsVersion, [&](FieldWriter& v) { StateFields::contacts(v, *this); });
  ar.section("counters", kCountersVersion, [&](FieldWriter& v) { StateFields::counters(v, *this); });
}

void Simulation::load_state(InArchive& ar) {
  SimParams p{};
  ar.read("simulation", kSimulationVersion, p);
  particles_.load_state(ar);
  walls_.clear(), wall_props_.clear(), wall_enabled_.clear();
  ar.section("walls", kWallsVersion, [&](FieldReader& v) { StateFields::walls(v, *this); });
  if (wall_props_.size() != walls_.size())
    throw ArchiveError(ar.origin() + ": inconsistent wall tables (corrupted state)");
  ar.section("contacts", kContactsVersion, [&](FieldReader& v) { StateFields::contacts(v, *this); });
  ar.section("counters", kCountersVersion, [&](FieldReader& v) { StateFields::counters(v, *this); });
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
template <class V, class BS> void bond_fields(V& v, BS& b) {
  v("id_a", b.id_a), v("id_b", b.id_b), v("i", b.i), v("j", b.j), v("kind:BondKind", b.kind);
  v("is_intact", b.is_intact);
  BS::for_each_real_field(b, [&](const char* name, auto& a) { v(name, a); });  // DEM_BOND_REAL_FIELDS
  v("mode:BreakMode", b.mode), v("bfx", b.bfx), v("bfy", b.bfy), v("bfz", b.bfz), v("btx", b.btx);
  v("bty", b.bty), v("btz", b.btz), v("grain_bonds", b.grain_bonds);
}
}  // namespace

template <class V, class B> void StateFields::bonds(V& v, B& b) {
  bond_fields(v, b);
  v("dirty", b.dirty_), v("indexed_rebuilds", b.indexed_rebuilds_), v("indexed_n", b.indexed_n_);
  v("adj_row", b.adj_row_), v("adj_entry", b.adj_entry_), v("keys_sorted", b.keys_sorted_), v("log", b.log_);
  v("n_intact", b.n_intact_), v("n_intact_kind", b.n_intact_kind_), v("elastic", b.elastic_);
}

void BondStore::save_state(OutArchive& ar) const {
  ar.section("bonds", kBondsVersion, [&](FieldWriter& v) { StateFields::bonds(v, *this); });
}

void BondStore::load_state(InArchive& ar) {
  ar.section("bonds", kBondsVersion, [&](FieldReader& v) { StateFields::bonds(v, *this); });
  const std::size_t nb = id_a.size(), np = sim_->particles().size();
  bool ok = grain_bonds > 0 && id_b.size() == nb && i.size() == nb && j.size() == nb && kind.size() == nb &&
            is_intact.size() == nb && f_x.size() == nb && mode.size() == nb && n_intact_ <= nb;
  for (std::size_t k = 0; ok && k < nb; ++k) ok = id_a[k] < np && id_b[k] < np && i[k] < np && j[k] < np;
  if (!ok) throw ArchiveError(ar.origin() + ": inconsistent bond arrays (corrupted state)");
  attached_ = false;
  if (nb > 0) attach();
}

}  // namespace dem::core
