// Binary state archives for checkpoints and saved samples (issue 5 "Reliability").
//
// A state class writes its members with OutArchive::io and reads them back with InArchive::io in the
// same order (save_state / load_state pairs). Values are raw bytes of trivially copyable types, so a
// restored run is bit-identical to the one that wrote it (same binary, same machine architecture).
// Files carry a header: magic (8 bytes), format version, payload size and an FNV-1a 64 checksum of the
// payload; read_archive_file refuses truncated, corrupted, foreign or incompatible files with an
// ArchiveError naming the file and the problem. write_archive_file is atomic: a temporary file in the
// same folder, flushed, then renamed over the target (a crash leaves the old file intact).
#pragma once
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace dem::core {

/// Unreadable, truncated, corrupted, foreign or incompatible archive (bad input: exit 2 in the CLI).
class ArchiveError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class OutArchive {
 public:
  template <class T> void io(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const char*>(&v);
    buf_.append(p, sizeof(T));
  }
  template <class T, class A> void io(const std::vector<T, A>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    io(static_cast<std::uint64_t>(v.size()));
    if (!v.empty()) buf_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  template <class A> void io(const std::vector<bool, A>& v) {
    io(static_cast<std::uint64_t>(v.size()));
    for (bool b : v) io(static_cast<std::uint8_t>(b));
  }
  void io(const std::string& s) {
    io(static_cast<std::uint64_t>(s.size()));
    buf_.append(s);
  }
  /// A section tag: checked on reading, so a reader out of step with the writer fails loudly.
  void tag(std::string_view t) { io(std::string(t)); }
  const std::string& bytes() const noexcept { return buf_; }

 private:
  std::string buf_;
};

class InArchive {
 public:
  explicit InArchive(std::string_view bytes, std::string origin = "archive")
      : p_(bytes.data()), end_(bytes.data() + bytes.size()), origin_(std::move(origin)) {}

  template <class T> void io(T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    need(sizeof(T));
    std::memcpy(&v, p_, sizeof(T));
    p_ += sizeof(T);
  }
  template <class T, class A> void io(std::vector<T, A>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const std::uint64_t n = size_prefix(sizeof(T));
    v.resize(n);
    if (n) std::memcpy(v.data(), p_, n * sizeof(T));
    p_ += n * sizeof(T);
  }
  template <class A> void io(std::vector<bool, A>& v) {
    const std::uint64_t n = size_prefix(1);
    v.assign(n, false);
    for (std::uint64_t k = 0; k < n; ++k) {
      std::uint8_t b = 0;
      io(b);
      v[k] = b != 0;
    }
  }
  void io(std::string& s) {
    const std::uint64_t n = size_prefix(1);
    s.assign(p_, n);
    p_ += n;
  }
  void tag(std::string_view t) {
    std::string got;
    io(got);
    if (got != t)
      throw ArchiveError(origin_ + ": section '" + std::string(t) + "' expected, found '" + got.substr(0, 40) +
                         "' (incompatible or corrupted state)");
  }
  bool at_end() const noexcept { return p_ == end_; }
  const std::string& origin() const noexcept { return origin_; }

 private:
  void need(std::size_t n) const {
    if (static_cast<std::size_t>(end_ - p_) < n) throw ArchiveError(origin_ + ": truncated state");
  }
  std::uint64_t size_prefix(std::size_t elem) {
    std::uint64_t n = 0;
    io(n);
    if (elem && n > static_cast<std::uint64_t>(end_ - p_) / elem) throw ArchiveError(origin_ + ": truncated state");
    return n;
  }
  const char* p_;
  const char* end_;
  std::string origin_;
};

/// FNV-1a 64-bit hash (checksum of archive payloads).
std::uint64_t fnv1a64(std::string_view bytes) noexcept;

/// Writes header + payload to `path` atomically (temp file + rename). Throws ArchiveError on I/O errors,
/// naming the path and the OS error (e.g. "No space left on device"); the temporary file is removed.
/// `magic` is exactly 8 characters naming the file kind ("TRXCKPT1", "TRXSAMP1").
void write_archive_file(const std::string& path, std::string_view magic, std::uint32_t version,
                        std::string_view payload);
/// Reads a file written by write_archive_file and returns its payload; refuses a missing, truncated,
/// corrupted (checksum), foreign (magic) or incompatible (version) file, anything but a regular file
/// (directory, FIFO, device such as /dev/zero; symbolic links are followed) and a file larger than
/// `max_bytes` (0: the machine's physical memory) with a clear ArchiveError.
std::string read_archive_file(const std::string& path, std::string_view magic, std::uint32_t version,
                              std::uint64_t max_bytes = 0);

}  // namespace dem::core
