// Binary state archives for checkpoints and saved samples (issue 5 "Reliability"; issue 17 item 5:
// self-describing).
//
// A payload is a sequence of named, versioned sections. A section holds named, typed fields: each is
// written with its name, a type code (FieldType: f64, i64, u64, i32, ..., bool, string, and vectors
// of these) and its byte size, then its value. Only values are written, element by element or as
// arrays of scalars, never the bytes of a struct: no padding reaches a file, and two identical runs
// write identical files. Doubles are copied bit for bit, so a restored run is bit-identical to the
// one that wrote it (same binary, same machine architecture; little-endian).
//
// A struct declares its fields once, with a visitor used both for writing and for reading:
//
//   struct Params {
//     double dt = 1e-7;
//     std::uint64_t steps = 0;
//     Kind kind = Kind::a;
//     template <class V> void fields(V& v) { v("dt", dt), v("steps", steps), v("kind:Kind", kind); }
//   };
//
// (or a free function `template <class V> void fields(V& v, Params& p)` found by argument-dependent
// lookup). fields() must only hand members to v, always the same ones in the same order (the writer
// calls it on a const object). Supported members: arithmetic types and enums (as their underlying
// integer; put the enum's name in the field name, "kind:Kind"), std::string, C arrays and std::array
// of scalars (a vector of fixed length), std::vector of scalars, bool or std::string, described
// structs (nested: fields "name.member"), and std::vector of described structs, written column-wise:
// "name[]" (u64, the element count) and one vector field "name[].member" per member.
//
// Reading parses a section's fields into a name -> (type, bytes) map, then visits the struct: a
// present field of the right type and size is assigned; a MISSING field keeps the value the object
// had (its default for a fresh object), so a file written before a field was added still loads. A
// field of another type or size, a field the reader does not know, a section newer than the reader's
// version, and a missing or unexpected section are refused with an ArchiveError naming the file, the
// section, its version and the field.
//
// Adding a field: one line in the struct's fields(). Bump the section's version when the meaning of
// stored data changes so that the default of a missing field would be wrong (a renamed or re-scaled
// field, a changed enum); readers refuse sections newer than they know and may read older ones
// (FieldReader::version()).
//
// Files carry a header: magic (8 bytes), format version, payload size and an FNV-1a 64 checksum of the
// payload; read_archive_file refuses truncated, corrupted, foreign or incompatible files with an
// ArchiveError naming the file and the problem. write_archive_file is atomic: a temporary file in the
// same folder, flushed, then renamed over the target (a crash leaves the old file intact).
#pragma once
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <iterator>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace dem::core {

static_assert(std::endian::native == std::endian::little, "archives are written little-endian");

/// Unreadable, truncated, corrupted, foreign or incompatible archive (bad input: exit 2 in the CLI).
class ArchiveError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The type code of a field. vector | T: a vector of T (strings: each as a u64 length and its bytes).
enum class FieldType : std::uint8_t {
  f64 = 1,
  f32 = 2,
  i64 = 3,
  u64 = 4,
  i32 = 5,
  u32 = 6,
  i16 = 7,
  u16 = 8,
  i8 = 9,
  u8 = 10,
  boolean = 11,  ///< one byte, 0 or 1
  string = 12,
  vector = 0x80,
};
constexpr FieldType vector_of(FieldType t) noexcept {
  return static_cast<FieldType>(static_cast<std::uint8_t>(FieldType::vector) | static_cast<std::uint8_t>(t));
}
constexpr bool is_vector(FieldType t) noexcept { return (static_cast<std::uint8_t>(t) & 0x80) != 0; }
constexpr FieldType element_type(FieldType t) noexcept {
  return static_cast<FieldType>(static_cast<std::uint8_t>(t) & 0x7f);
}
/// Bytes of one scalar of type t (0 for string and unknown codes).
std::size_t scalar_size(FieldType t) noexcept;
/// "f64", "vector<u8>", "string", or "unknown type 0x.." for a code this build does not know.
std::string type_name(FieldType t);

namespace archive_detail {
template <class> inline constexpr bool dependent_false = false;
template <class T> inline constexpr bool is_scalar = std::is_arithmetic_v<T> || std::is_enum_v<T>;
template <class T> struct is_std_vector : std::false_type {};
template <class T, class A> struct is_std_vector<std::vector<T, A>> : std::true_type {};
template <class T> struct is_std_array : std::false_type {};
template <class T, std::size_t N> struct is_std_array<std::array<T, N>> : std::true_type {};

template <class T> constexpr FieldType scalar_type() {
  if constexpr (std::is_enum_v<T>) {
    return scalar_type<std::underlying_type_t<T>>();
  } else if constexpr (std::is_same_v<T, bool>) {
    return FieldType::boolean;
  } else if constexpr (std::is_floating_point_v<T>) {
    static_assert(sizeof(T) == 8 || sizeof(T) == 4, "f64 or f32 only");
    return sizeof(T) == 8 ? FieldType::f64 : FieldType::f32;
  } else {
    static_assert(std::is_integral_v<T>);
    constexpr bool s = std::is_signed_v<T>;
    if constexpr (sizeof(T) == 8) return s ? FieldType::i64 : FieldType::u64;
    else if constexpr (sizeof(T) == 4) return s ? FieldType::i32 : FieldType::u32;
    else if constexpr (sizeof(T) == 2) return s ? FieldType::i16 : FieldType::u16;
    else return s ? FieldType::i8 : FieldType::u8;
  }
}

/// A visitor that does nothing: detects whether a type is described.
struct Probe {
  template <class T> void operator()(std::string_view, T&) {}
};

inline void append_raw(std::string& out, const void* p, std::size_t n) {
  if (n) out.append(static_cast<const char*>(p), n);
}
template <class T> void append_scalar(std::string& out, const T& v) {
  if constexpr (std::is_same_v<T, bool>) {
    out.push_back(v ? '\1' : '\0');
  } else {
    append_raw(out, &v, sizeof v);
  }
}
template <class T> T load_scalar(const char* p) {
  if constexpr (std::is_same_v<T, bool>) {
    return *p != 0;
  } else {
    T v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
}
}  // namespace archive_detail

template <class T>
concept HasMemberFields = requires(T& t, archive_detail::Probe& p) {
  t.fields(p);
};
template <class T>
concept HasFreeFields = requires(T& t, archive_detail::Probe& p) {
  fields(p, t);
};
/// A struct with a fields() visitor (member, or free function found by argument-dependent lookup).
template <class T>
concept Described = HasMemberFields<T> || HasFreeFields<T>;

template <class V, class T> void visit_fields(V& v, T& t) {
  if constexpr (HasMemberFields<T>) t.fields(v);
  else fields(v, t);
}

/// Writes the fields of one section (the visitor handed to fields() when saving).
class FieldWriter {
 public:
  explicit FieldWriter(std::string& out) : out_(out) {}

  template <class T> void operator()(std::string_view name, const T& v) {
    using U = std::remove_cv_t<T>;
    using namespace archive_detail;
    if constexpr (is_scalar<U>) {
      std::string b;
      append_scalar(b, v);
      put(name, scalar_type<U>(), b);
    } else if constexpr (std::is_same_v<U, std::string>) {
      put(name, FieldType::string, v);
    } else if constexpr (std::is_array_v<U>) {
      put_elems(name, std::begin(v), std::extent_v<U>);
    } else if constexpr (is_std_array<U>::value) {
      put_elems(name, v.data(), v.size());
    } else if constexpr (is_std_vector<U>::value) {
      using E = typename U::value_type;
      if constexpr (std::is_same_v<E, bool>) {
        std::string b;
        for (bool x : v) append_scalar(b, x);
        put(name, vector_of(FieldType::boolean), b);
      } else if constexpr (is_scalar<E>) {
        put_elems(name, v.data(), v.size());
      } else if constexpr (std::is_same_v<E, std::string>) {
        std::string b;
        for (const std::string& s : v) append_string(b, s);
        put(name, vector_of(FieldType::string), b);
      } else if constexpr (Described<E>) {
        put_columns(name, v);
      } else {
        static_assert(dependent_false<U>, "a vector of an undescribed type: give its element type fields()");
      }
    } else if constexpr (Described<U>) {
      const std::size_t n = prefix_.size();
      prefix_.append(name).push_back('.');
      visit_fields(*this, const_cast<U&>(v));  // fields() only hands members to the writer
      prefix_.resize(n);
    } else {
      static_assert(dependent_false<U>, "an undescribed type: give it fields() (archive.hpp)");
    }
  }

 private:
  struct Column {
    std::string name;
    FieldType type;
    std::string bytes;
  };
  /// Collects the columns of a vector of described structs: once to name them (define), then per element.
  struct ColumnCollector {
    explicit ColumnCollector(std::vector<Column>& c) : cols(c) {}
    std::vector<Column>& cols;
    bool define = true;
    std::size_t j = 0;
    std::string prefix;
    template <class T> void operator()(std::string_view name, const T& m) {
      using U = std::remove_cv_t<T>;
      using namespace archive_detail;
      if constexpr (is_scalar<U> || std::is_same_v<U, std::string>) {
        if (define) {
          FieldType t = FieldType::string;
          if constexpr (!std::is_same_v<U, std::string>) t = scalar_type<U>();
          std::string full(prefix);  // (appended: GCC 12's -Wrestrict false positive at -O3, PR 105329)
          full.append(name);
          cols.push_back({std::move(full), vector_of(t), {}});
        } else {
          if (j >= cols.size()) throw std::logic_error("fields() visited more members than before");
          if constexpr (std::is_same_v<U, std::string>) append_string(cols[j].bytes, m);
          else append_scalar(cols[j].bytes, m);
        }
        ++j;
      } else if constexpr (Described<U>) {
        const std::size_t n = prefix.size();
        prefix.append(name).push_back('.');
        visit_fields(*this, const_cast<U&>(m));
        prefix.resize(n);
      } else {
        static_assert(dependent_false<U>, "columns of scalars, strings and described structs only");
      }
    }
  };
  static void append_string(std::string& b, const std::string& s) {
    const auto n = static_cast<std::uint64_t>(s.size());
    archive_detail::append_raw(b, &n, sizeof n);
    b.append(s);
  }
  template <class E> void put_elems(std::string_view name, const E* p, std::size_t n) {
    static_assert(archive_detail::is_scalar<E>, "arrays of scalars only");
    std::string b;
    if constexpr (std::is_same_v<E, bool>) {
      for (std::size_t k = 0; k < n; ++k) archive_detail::append_scalar(b, p[k]);
    } else {
      archive_detail::append_raw(b, p, n * sizeof(E));
    }
    put(name, vector_of(archive_detail::scalar_type<E>()), b);
  }
  template <class S> void put_columns(std::string_view name, const std::vector<S>& v) {
    const std::string base = std::string(name) + "[]";
    (*this)(base, static_cast<std::uint64_t>(v.size()));
    std::vector<Column> cols;
    ColumnCollector c{cols};
    S proto{};
    visit_fields(c, proto);
    c.define = false;
    for (const S& e : v) {
      c.j = 0;
      visit_fields(c, const_cast<S&>(e));
    }
    for (const Column& col : cols) {
      std::string full(base);
      full.append(".").append(col.name);
      put(full, col.type, col.bytes);
    }
  }
  void put(std::string_view name, FieldType type, std::string_view bytes);

  std::string& out_;
  std::string prefix_;
  std::set<std::string, std::less<>> names_;
};

class OutArchive {
 public:
  /// Writes one section: its name, version and the fields that body(FieldWriter&) writes.
  template <class F> void section(std::string_view name, std::uint32_t version, F&& body) {
    const std::size_t at = begin_section(name, version);
    {
      FieldWriter w(buf_);
      body(w);
    }
    end_section(at);
  }
  /// A section holding one described struct.
  template <class T> void write(std::string_view name, std::uint32_t version, const T& obj) {
    section(name, version, [&](FieldWriter& w) { visit_fields(w, const_cast<T&>(obj)); });
  }
  const std::string& bytes() const noexcept { return buf_; }

 private:
  std::size_t begin_section(std::string_view name, std::uint32_t version);
  void end_section(std::size_t at);
  std::string buf_;
};

/// Reads the fields of one section (the visitor handed to fields() when loading).
class FieldReader {
 public:
  struct Entry {
    FieldType type;
    const char* data;
    std::uint64_t size;
    bool used = false;
  };
  FieldReader(std::string origin, std::string section, std::uint32_t version,
              std::map<std::string, Entry, std::less<>> entries)
      : origin_(std::move(origin)), section_(std::move(section)), version_(version), entries_(std::move(entries)) {}

  /// The version of the section as written (<= the reader's).
  std::uint32_t version() const noexcept { return version_; }
  const std::string& section() const noexcept { return section_; }
  const std::string& origin() const noexcept { return origin_; }
  /// Whether the section has this field (relative to the current nesting).
  bool has(std::string_view name) const { return entries_.count(prefix_ + std::string(name)) != 0; }

  template <class T> void operator()(std::string_view name, T& v) {
    using U = std::remove_cv_t<T>;
    static_assert(!std::is_const_v<T>, "the reader assigns");
    using namespace archive_detail;
    const std::string full = prefix_ + std::string(name);
    if constexpr (is_scalar<U>) {
      if (Entry* e = find(full)) {
        expect(full, *e, scalar_type<U>());
        if (e->size != sizeof(U)) bad_size(full, *e, std::to_string(sizeof(U)) + " bytes");
        v = load_scalar<U>(e->data);
      }
    } else if constexpr (std::is_same_v<U, std::string>) {
      if (Entry* e = find(full)) {
        expect(full, *e, FieldType::string);
        v.assign(e->data, static_cast<std::size_t>(e->size));
      }
    } else if constexpr (std::is_array_v<U>) {
      get_fixed(full, std::begin(v), std::extent_v<U>);
    } else if constexpr (is_std_array<U>::value) {
      get_fixed(full, v.data(), v.size());
    } else if constexpr (is_std_vector<U>::value) {
      using E = typename U::value_type;
      if constexpr (is_scalar<E>) {
        if (Entry* e = find(full)) {
          expect(full, *e, vector_of(scalar_type<E>()));
          if (e->size % sizeof(E) != 0) bad_size(full, *e, "a multiple of " + std::to_string(sizeof(E)) + " bytes");
          const std::size_t n = static_cast<std::size_t>(e->size / sizeof(E));
          v.resize(n);
          if constexpr (std::is_same_v<E, bool>) {
            for (std::size_t k = 0; k < n; ++k) v[k] = load_scalar<bool>(e->data + k);
          } else if (n) {
            std::memcpy(v.data(), e->data, n * sizeof(E));
          }
        }
      } else if constexpr (std::is_same_v<E, std::string>) {
        if (Entry* e = find(full)) {
          expect(full, *e, vector_of(FieldType::string));
          v.clear();
          std::size_t at = 0;
          while (at < e->size) v.emplace_back(next_string(full, *e, at));
        }
      } else if constexpr (Described<E>) {
        get_columns(full, v);
      } else {
        static_assert(dependent_false<U>, "a vector of an undescribed type: give its element type fields()");
      }
    } else if constexpr (Described<U>) {
      const std::size_t n = prefix_.size();
      prefix_.append(name).push_back('.');
      visit_fields(*this, v);
      prefix_.resize(n);
    } else {
      static_assert(dependent_false<U>, "an undescribed type: give it fields() (archive.hpp)");
    }
  }

  /// Refuses the section if a field was not read (unknown to this build).
  void finish() const;
  /// Throws ArchiveError "<file>: section 's' (version v), field 'f': what".
  [[noreturn]] void fail(std::string_view field, const std::string& what) const;

 private:
  /// Reads one column of a vector of described structs.
  struct ColumnReader {
    ColumnReader(FieldReader& reader, std::string b, std::size_t count) : r(reader), base(std::move(b)), n(count) {}
    FieldReader& r;
    std::string base;  // "name[]."
    std::size_t n;
    bool define = true;
    std::size_t k = 0, j = 0;
    std::string prefix;
    struct Col {
      const Entry* e;
      std::vector<std::string_view> strings;
    };
    std::vector<Col> cols;
    template <class T> void operator()(std::string_view name, T& m) {
      using U = std::remove_cv_t<T>;
      using namespace archive_detail;
      if constexpr (is_scalar<U> || std::is_same_v<U, std::string>) {
        if (define) {
          const std::string full = prefix + std::string(name);
          Col c{r.find(base + full), {}};
          if (c.e) {
            if constexpr (std::is_same_v<U, std::string>) {
              r.expect(base + full, *c.e, vector_of(FieldType::string));
              std::size_t at = 0;
              while (at < c.e->size) c.strings.push_back(r.next_string(base + full, *c.e, at));
              if (c.strings.size() != n) r.bad_size(base + full, *c.e, std::to_string(n) + " elements");
            } else {
              r.expect(base + full, *c.e, vector_of(scalar_type<U>()));
              if (c.e->size != n * sizeof(U))
                r.bad_size(base + full, *c.e,
                           std::to_string(n) + " elements of " + std::to_string(sizeof(U)) + " bytes");
            }
          }
          cols.push_back(std::move(c));
        } else if (const Col& c = cols.at(j); c.e) {
          if constexpr (std::is_same_v<U, std::string>) m.assign(c.strings[k]);
          else m = load_scalar<U>(c.e->data + k * sizeof(U));
        }
        ++j;
      } else if constexpr (Described<U>) {
        const std::size_t p = prefix.size();
        prefix.append(name).push_back('.');
        visit_fields(*this, m);
        prefix.resize(p);
      } else {
        static_assert(dependent_false<U>, "columns of scalars, strings and described structs only");
      }
    }
  };

  template <class E> void get_fixed(const std::string& full, E* p, std::size_t n) {
    static_assert(archive_detail::is_scalar<E>, "arrays of scalars only");
    if (Entry* e = find(full)) {
      expect(full, *e, vector_of(archive_detail::scalar_type<E>()));
      if (e->size != n * sizeof(E)) bad_size(full, *e, std::to_string(n) + " elements");
      for (std::size_t k = 0; k < n; ++k) p[k] = archive_detail::load_scalar<E>(e->data + k * sizeof(E));
    }
  }
  template <class S> void get_columns(const std::string& full, std::vector<S>& v) {
    const std::string base = full + "[]";
    const Entry* e = find(base);
    if (!e) return;  // missing: the vector keeps its value
    expect(base, *e, FieldType::u64);
    if (e->size != 8) bad_size(base, *e, "8 bytes");
    const auto n = archive_detail::load_scalar<std::uint64_t>(e->data);
    if (n > section_bytes_) fail(base, "implausible element count " + std::to_string(n) + " (corrupted)");
    ColumnReader c{*this, base + ".", static_cast<std::size_t>(n)};
    S proto{};
    visit_fields(c, proto);
    c.define = false;
    std::vector<S> out(static_cast<std::size_t>(n));
    for (std::size_t k = 0; k < out.size(); ++k) {
      c.k = k, c.j = 0;
      visit_fields(c, out[k]);
    }
    v = std::move(out);
  }
  /// The entry of a field by its full name (marked as read), or nullptr if the section does not have it.
  Entry* find(std::string_view full);
  void expect(std::string_view full, const Entry& e, FieldType want) const;
  [[noreturn]] void bad_size(std::string_view full, const Entry& e, const std::string& want) const;
  std::string_view next_string(std::string_view full, const Entry& e, std::size_t& at) const;

  std::string origin_, section_;
  std::uint32_t version_;
  std::map<std::string, Entry, std::less<>> entries_;
  std::string prefix_;
  std::uint64_t section_bytes_ = 0;
  friend class InArchive;
};

class InArchive {
 public:
  explicit InArchive(std::string_view bytes, std::string origin = "archive")
      : p_(bytes.data()), end_(bytes.data() + bytes.size()), origin_(std::move(origin)) {}

  /// Reads the next section, which must be `name` with a version <= max_version: body(FieldReader&)
  /// reads its fields, then every field must have been read.
  template <class F> void section(std::string_view name, std::uint32_t max_version, F&& body) {
    FieldReader r = open_section(name, max_version);
    body(r);
    r.finish();
  }
  /// A section holding one described struct (its missing fields keep the values obj has).
  template <class T> void read(std::string_view name, std::uint32_t max_version, T& obj) {
    section(name, max_version, [&](FieldReader& r) { visit_fields(r, obj); });
  }
  bool at_end() const noexcept { return p_ == end_; }
  const std::string& origin() const noexcept { return origin_; }

 private:
  FieldReader open_section(std::string_view name, std::uint32_t max_version);
  const char* p_;
  const char* end_;
  std::string origin_;
};

/// One field of a payload as stored (for tools and tests): offset and size of its value in the payload.
struct FieldInfo {
  std::string section;
  std::uint32_t version = 0;
  std::string name;
  FieldType type{};
  std::uint64_t offset = 0, size = 0;
};
/// Every field of every section of a payload, in file order (ArchiveError if it is malformed).
std::vector<FieldInfo> list_fields(std::string_view payload, const std::string& origin = "archive");

/// FNV-1a 64-bit hash (checksum of archive payloads).
std::uint64_t fnv1a64(std::string_view bytes) noexcept;

/// Writes header + payload to `path` atomically (temp file + rename). Throws ArchiveError on I/O errors,
/// naming the path and the OS error (e.g. "No space left on device"); the temporary file is removed.
/// `magic` is exactly 8 characters naming the file kind ("TRXCKPT1", "TRXSAMP1").
void write_archive_file(const std::string& path, std::string_view magic, std::uint32_t version,
                        std::string_view payload);
/// Reads a file written by write_archive_file and returns its payload; refuses a missing, truncated,
/// corrupted (checksum), foreign (magic) or incompatible (version: the message names the file's and
/// this build's) file, anything but a regular file (directory, FIFO, device such as /dev/zero;
/// symbolic links are followed) and a file larger than `max_bytes` (0: the machine's physical memory)
/// with a clear ArchiveError.
std::string read_archive_file(const std::string& path, std::string_view magic, std::uint32_t version,
                              std::uint64_t max_bytes = 0);

}  // namespace dem::core
