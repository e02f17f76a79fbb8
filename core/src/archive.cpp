// Named, typed, versioned sections of state archives (archive.hpp). Layout of a payload, all integers
// little-endian:
//   section := u16 name length, name, u32 version, u64 body bytes, body
//   body    := field*
//   field   := u16 name length, name, u8 type (FieldType), u64 value bytes, value
#include <limits>
#include "dem/core/archive.hpp"

namespace dem::core {

std::size_t scalar_size(FieldType t) noexcept {
  switch (t) {
    case FieldType::f64:
    case FieldType::i64:
    case FieldType::u64: return 8;
    case FieldType::f32:
    case FieldType::i32:
    case FieldType::u32: return 4;
    case FieldType::i16:
    case FieldType::u16: return 2;
    case FieldType::i8:
    case FieldType::u8:
    case FieldType::boolean: return 1;
    default: return 0;
  }
}

std::string type_name(FieldType t) {
  static const char* const names[] = {"?",   "f64", "f32", "i64", "u64",  "i32",   "u32",
                                      "i16", "u16", "i8",  "u8",  "bool", "string"};
  const auto e = static_cast<std::uint8_t>(element_type(t));
  if (e == 0 || e > static_cast<std::uint8_t>(FieldType::string)) {
    static const char hex[] = "0123456789abcdef";
    const auto c = static_cast<std::uint8_t>(t);
    return std::string("unknown type 0x") + hex[c >> 4] + hex[c & 15];
  }
  return is_vector(t) ? "vector<" + std::string(names[e]) + ">" : std::string(names[e]);
}

namespace {
template <class T> void put_int(std::string& out, T v) { out.append(reinterpret_cast<const char*>(&v), sizeof v); }

void put_name(std::string& out, std::string_view name, const char* what) {
  if (name.empty() || name.size() > std::numeric_limits<std::uint16_t>::max())
    throw std::logic_error(std::string("archive: a ") + what + " name must have 1 to 65535 characters");
  put_int(out, static_cast<std::uint16_t>(name.size()));
  out.append(name);
}

/// A bounds-checked cursor over a payload.
struct Cursor {
  const char* p;
  const char* end;
  const std::string& origin;
  std::uint64_t left() const noexcept { return static_cast<std::uint64_t>(end - p); }
  [[noreturn]] void truncated(const std::string& where) const {
    throw ArchiveError(origin + ": truncated state (" + where + ")");
  }
  template <class T> T get(const std::string& where) {
    if (left() < sizeof(T)) truncated(where);
    T v;
    std::memcpy(&v, p, sizeof v);
    p += sizeof v;
    return v;
  }
  std::string_view bytes(std::uint64_t n, const std::string& where) {
    if (left() < n) truncated(where);
    std::string_view s(p, static_cast<std::size_t>(n));
    p += n;
    return s;
  }
  std::string_view name(const std::string& where) {
    const auto n = get<std::uint16_t>(where);
    return bytes(n, where);
  }
};

struct RawSection {
  std::string_view name;
  std::uint32_t version = 0;
  const char* body = nullptr;
  std::uint64_t size = 0;
};
RawSection next_section(Cursor& c) {
  RawSection s;
  s.name = c.name("a section name");
  const std::string where = "section '" + std::string(s.name) + "'";
  s.version = c.get<std::uint32_t>(where);
  s.size = c.get<std::uint64_t>(where);
  s.body = c.bytes(s.size, where).data();
  return s;
}
struct RawField {
  std::string_view name;
  FieldType type{};
  const char* data = nullptr;
  std::uint64_t size = 0;
};
/// The fields of a section body, in order.
std::vector<RawField> fields_of(const RawSection& s, const std::string& origin) {
  std::vector<RawField> out;
  Cursor c{s.body, s.body + s.size, origin};
  const std::string where = "section '" + std::string(s.name) + "' (version " + std::to_string(s.version) + ")";
  while (c.left() > 0) {
    RawField f;
    f.name = c.name(where + ", a field name");
    const std::string fw = where + ", field '" + std::string(f.name) + "'";
    f.type = static_cast<FieldType>(c.get<std::uint8_t>(fw));
    f.size = c.get<std::uint64_t>(fw);
    f.data = c.bytes(f.size, fw).data();
    out.push_back(f);
  }
  return out;
}
}  // namespace

void FieldWriter::put(std::string_view name, FieldType type, std::string_view bytes) {
  std::string full = prefix_ + std::string(name);
  if (!names_.insert(full).second) throw std::logic_error("archive: field '" + full + "' written twice in a section");
  put_name(out_, full, "field");
  put_int(out_, static_cast<std::uint8_t>(type));
  put_int(out_, static_cast<std::uint64_t>(bytes.size()));
  out_.append(bytes);
}

std::size_t OutArchive::begin_section(std::string_view name, std::uint32_t version) {
  put_name(buf_, name, "section");
  put_int(buf_, version);
  const std::size_t at = buf_.size();
  put_int(buf_, std::uint64_t{0});  // the body's size, set by end_section
  return at;
}

void OutArchive::end_section(std::size_t at) {
  const auto n = static_cast<std::uint64_t>(buf_.size() - at - sizeof(std::uint64_t));
  std::memcpy(buf_.data() + at, &n, sizeof n);
}

void FieldReader::fail(std::string_view field, const std::string& what) const {
  throw ArchiveError(origin_ + ": section '" + section_ + "' (version " + std::to_string(version_) + "), field '" +
                     std::string(field) + "': " + what);
}

void FieldReader::finish() const {
  for (const auto& [name, e] : entries_)
    if (!e.used)
      fail(name, "unknown to this build (" + type_name(e.type) + ", " + std::to_string(e.size) +
                     " bytes): written by a newer build or corrupted; refused");
}

FieldReader::Entry* FieldReader::find(std::string_view full) {
  const auto it = entries_.find(full);
  if (it == entries_.end()) return nullptr;
  it->second.used = true;
  return &it->second;
}

void FieldReader::expect(std::string_view full, const Entry& e, FieldType want) const {
  if (e.type != want)
    fail(full, "stored as " + type_name(e.type) + " (" + std::to_string(e.size) + " bytes), this build reads " +
                   type_name(want) + " (incompatible or corrupted state)");
}

void FieldReader::bad_size(std::string_view full, const Entry& e, const std::string& want) const {
  fail(full, type_name(e.type) + " of " + std::to_string(e.size) + " bytes, this build reads " + want +
                 " (incompatible or corrupted state)");
}

std::string_view FieldReader::next_string(std::string_view full, const Entry& e, std::size_t& at) const {
  std::uint64_t n = 0;
  if (e.size - at < sizeof n) bad_size(full, e, "a list of strings, each with its length");
  std::memcpy(&n, e.data + at, sizeof n);
  at += sizeof n;
  if (e.size - at < n) bad_size(full, e, "a list of strings, each with its length");
  std::string_view s(e.data + at, static_cast<std::size_t>(n));
  at += static_cast<std::size_t>(n);
  return s;
}

FieldReader InArchive::open_section(std::string_view name, std::uint32_t max_version) {
  if (at_end())
    throw ArchiveError(origin_ + ": section '" + std::string(name) +
                       "' expected, found the end of the state (incompatible or corrupted)");
  Cursor c{p_, end_, origin_};
  const RawSection s = next_section(c);
  if (s.name != name)
    throw ArchiveError(origin_ + ": section '" + std::string(name) + "' expected, found section '" +
                       std::string(s.name.substr(0, 60)) + "' (incompatible or corrupted state)");
  if (s.version > max_version)
    throw ArchiveError(origin_ + ": section '" + std::string(name) + "' has version " + std::to_string(s.version) +
                       ", this build reads versions up to " + std::to_string(max_version) +
                       " (written by a newer build); refused");
  std::map<std::string, FieldReader::Entry, std::less<>> entries;
  for (const RawField& f : fields_of(s, origin_))
    if (!entries.emplace(std::string(f.name), FieldReader::Entry{f.type, f.data, f.size}).second)
      throw ArchiveError(origin_ + ": section '" + std::string(name) + "' (version " + std::to_string(s.version) +
                         "), field '" + std::string(f.name) + "': stored twice (corrupted)");
  p_ = c.p;
  FieldReader r(origin_, std::string(name), s.version, std::move(entries));
  r.section_bytes_ = s.size;
  return r;
}

std::vector<FieldInfo> list_fields(std::string_view payload, const std::string& origin) {
  std::vector<FieldInfo> out;
  Cursor c{payload.data(), payload.data() + payload.size(), origin};
  while (c.left() > 0) {
    const RawSection s = next_section(c);
    for (const RawField& f : fields_of(s, origin))
      out.push_back({std::string(s.name), s.version, std::string(f.name), f.type,
                     static_cast<std::uint64_t>(f.data - payload.data()), f.size});
  }
  return out;
}

}  // namespace dem::core
