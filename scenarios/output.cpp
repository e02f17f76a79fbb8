// Output writers of the `triax run` pipeline: see output.hpp.
#include "output.hpp"
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <sys/wait.h>
#include <system_error>
#include <unistd.h>

namespace dem::scenarios {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Atomic text files
// ---------------------------------------------------------------------------------------------

void write_text_atomic(const std::string& path, const std::string& text) {
  if (path.empty()) throw IoError("cannot write '': empty path");
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  auto fail = [&](const char* what, int err) {
    std::remove(tmp.c_str());
    throw IoError("cannot write '" + path + "': " + what + ": " + std::strerror(err));
  };
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) fail("cannot create temporary file", errno);
  const std::size_t n = text.empty() ? 0 : std::fwrite(text.data(), 1, text.size(), f);
  const int write_err = errno;
  if (n != text.size()) {
    std::fclose(f);
    fail("write failed", write_err);
  }
  if (std::fflush(f) != 0) {
    const int e = errno;
    std::fclose(f);
    fail("write failed", e);
  }
  if (std::fclose(f) != 0) fail("close failed", errno);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) fail("rename failed", errno);
}

namespace {

// ---------------------------------------------------------------------------------------------
// Number formatting
// ---------------------------------------------------------------------------------------------

/// Shortest round-trip decimal form of v.
inline void append_real(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}
template <class I> inline void append_int(std::string& out, I v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

std::string xml_escape(std::string_view s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&apos;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string xml_unescape(std::string_view s) {
  static constexpr std::pair<std::string_view, char> kEntities[] = {
      {"&amp;", '&'}, {"&lt;", '<'}, {"&gt;", '>'}, {"&quot;", '"'}, {"&apos;", '\''}};
  std::string o;
  o.reserve(s.size());
  for (std::size_t i = 0; i < s.size();) {
    bool matched = false;
    if (s[i] == '&') {
      for (const auto& [ent, ch] : kEntities) {
        if (s.substr(i, ent.size()) == ent) {
          o += ch;
          i += ent.size();
          matched = true;
          break;
        }
      }
    }
    if (!matched) o += s[i++];
  }
  return o;
}

// ---------------------------------------------------------------------------------------------
// VTK DataArray helpers
// ---------------------------------------------------------------------------------------------

void open_array(std::string& out, const char* type, const char* name, int components) {
  out += "        <DataArray type=\"";
  out += type;
  out += "\" Name=\"";
  out += name;
  out += '"';
  if (components > 1) {
    out += " NumberOfComponents=\"";
    append_int(out, components);
    out += '"';
  }
  out += " format=\"ascii\">\n";
}
void close_array(std::string& out) { out += "        </DataArray>\n"; }

template <class F> void scalar_array(std::string& out, const char* type, const char* name, std::size_t n, F&& value) {
  open_array(out, type, name, 1);
  for (std::size_t i = 0; i < n; ++i) {
    value(out, i);
    out += '\n';
  }
  close_array(out);
}

template <class A>
void vector_array(std::string& out, const char* name, std::size_t n, const A& ax, const A& ay, const A& az) {
  open_array(out, "Float64", name, 3);
  for (std::size_t i = 0; i < n; ++i) {
    append_real(out, ax[i]);
    out += ' ';
    append_real(out, ay[i]);
    out += ' ';
    append_real(out, az[i]);
    out += '\n';
  }
  close_array(out);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// VTK snapshots
// ---------------------------------------------------------------------------------------------

std::string vtp_text(const core::ParticleStore& ps, const SnapshotFields& f) {
  const std::size_t n = ps.size();
  if (!f.bonds_intact.empty() && f.bonds_intact.size() != n)
    throw std::invalid_argument("write_vtp: bonds_intact has " + std::to_string(f.bonds_intact.size()) +
                                " entries for " + std::to_string(n) + " particles");
  if (!f.rotation_shear.empty() && f.rotation_shear.size() != n)
    throw std::invalid_argument("write_vtp: rotation_shear has " + std::to_string(f.rotation_shear.size()) +
                                " entries for " + std::to_string(n) + " particles");
  std::string out;
  out.reserve(1024 + n * 420);
  out +=
      "<?xml version=\"1.0\"?>\n"
      "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
      "  <PolyData>\n"
      "    <Piece NumberOfPoints=\"";
  append_int(out, n);
  out += "\" NumberOfVerts=\"";
  append_int(out, n);
  out += "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n";

  out += "      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n";
  scalar_array(out, "Float64", "radius", n, [&](std::string& o, std::size_t i) { append_real(o, ps.radius[i]); });
  vector_array(out, "velocity", n, ps.vx, ps.vy, ps.vz);
  vector_array(out, "rotation", n, ps.rot_x, ps.rot_y, ps.rot_z);
  scalar_array(out, "Float64", "rotation_magnitude", n, [&](std::string& o, std::size_t i) {
    append_real(o, std::sqrt(ps.rot_x[i] * ps.rot_x[i] + ps.rot_y[i] * ps.rot_y[i] + ps.rot_z[i] * ps.rot_z[i]));
  });
  scalar_array(out, "Int64", "id", n,
               [&](std::string& o, std::size_t i) { append_int(o, static_cast<std::int64_t>(ps.id[i])); });
  scalar_array(out, "Int32", "kind", n,
               [&](std::string& o, std::size_t i) { append_int(o, static_cast<std::int32_t>(ps.group[i])); });
  scalar_array(out, "Int32", "bonds_intact", n, [&](std::string& o, std::size_t i) {
    append_int(o, f.bonds_intact.empty() ? std::int32_t{0} : f.bonds_intact[i]);
  });
  if (!f.rotation_shear.empty())
    scalar_array(out, "Float64", "rotation_shear", n,
                 [&](std::string& o, std::size_t i) { append_real(o, f.rotation_shear[i]); });
  out += "      </PointData>\n";

  out += "      <Points>\n";
  vector_array(out, "Points", n, ps.x, ps.y, ps.z);
  out += "      </Points>\n";

  out += "      <Verts>\n";
  scalar_array(out, "Int64", "connectivity", n, [](std::string& o, std::size_t i) { append_int(o, i); });
  scalar_array(out, "Int64", "offsets", n, [](std::string& o, std::size_t i) { append_int(o, i + 1); });
  out += "      </Verts>\n";

  out +=
      "    </Piece>\n"
      "  </PolyData>\n"
      "</VTKFile>\n";
  return out;
}

void write_vtp(const std::string& path, const core::ParticleStore& ps, const SnapshotFields& f) {
  write_text_atomic(path, vtp_text(ps, f));
}

std::vector<std::int32_t> bonds_per_particle(const core::ParticleStore& ps, const core::BondStore& bonds) {
  const std::size_t n = ps.size();
  std::vector<std::int32_t> count(n, 0);
  for (std::size_t k = 0; k < bonds.size(); ++k) {
    if (!bonds.is_intact[k]) continue;
    const std::size_t a = ps.index_of(bonds.id_a[k]), b = ps.index_of(bonds.id_b[k]);
    if (a < n) ++count[a];
    if (b < n) ++count[b];
  }
  return count;
}

// ---------------------------------------------------------------------------------------------
// PvdIndex
// ---------------------------------------------------------------------------------------------

PvdIndex::PvdIndex(std::string path) : path_(std::move(path)) {}

std::string PvdIndex::text() const {
  std::string out =
      "<?xml version=\"1.0\"?>\n"
      "<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
      "  <Collection>\n";
  for (const Entry& e : entries_) {
    out += "    <DataSet timestep=\"";
    append_real(out, e.time);
    out += "\" group=\"\" part=\"0\" file=\"";
    out += xml_escape(e.file);
    out += "\"/>\n";
  }
  out +=
      "  </Collection>\n"
      "</VTKFile>\n";
  return out;
}

void PvdIndex::add(double time, const std::string& relative_file) {
  bool replaced = false;
  for (Entry& e : entries_) {
    if (e.file == relative_file) {
      e.time = time;
      replaced = true;
      break;
    }
  }
  if (!replaced) entries_.push_back({time, relative_file});
  write_text_atomic(path_, text());
}

void PvdIndex::load_existing() {
  entries_.clear();
  std::error_code ec;
  if (!fs::exists(path_, ec)) return;
  std::ifstream in(path_, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read '" + path_ + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string s = ss.str();
  auto fail = [&](const std::string& why) { throw std::runtime_error("cannot parse '" + path_ + "': " + why); };
  if (s.find("<Collection") == std::string::npos) fail("no <Collection> element");
  // The attribute `name` of the element [begin, end): its raw (escaped) value.
  auto attribute = [&](std::size_t begin, std::size_t end, std::string_view name) -> std::string {
    const std::string key = " " + std::string(name) + "=\"";
    const std::size_t k = s.find(key, begin);
    if (k == std::string::npos || k >= end) fail("a DataSet without " + std::string(name));
    const std::size_t v = k + key.size();
    const std::size_t q = s.find('"', v);
    if (q == std::string::npos || q >= end) fail("unterminated attribute " + std::string(name));
    return s.substr(v, q - v);
  };
  for (std::size_t pos = s.find("<DataSet"); pos != std::string::npos; pos = s.find("<DataSet", pos + 1)) {
    const std::size_t end = s.find('>', pos);
    if (end == std::string::npos) fail("unterminated DataSet element");
    const std::string t = attribute(pos, end, "timestep");
    Entry e;
    const auto r = std::from_chars(t.data(), t.data() + t.size(), e.time);
    if (r.ec != std::errc() || r.ptr != t.data() + t.size()) fail("bad timestep \"" + t + "\"");
    e.file = xml_unescape(attribute(pos, end, "file"));
    entries_.push_back(std::move(e));
  }
}

// ---------------------------------------------------------------------------------------------
// JsonObject
// ---------------------------------------------------------------------------------------------

std::string JsonObject::quote(std::string_view s) {
  std::string o;
  o.reserve(s.size() + 2);
  o += '"';
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    switch (c) {
      case '"': o += "\\\""; break;
      case '\\': o += "\\\\"; break;
      case '\n': o += "\\n"; break;
      case '\r': o += "\\r"; break;
      case '\t': o += "\\t"; break;
      case '\b': o += "\\b"; break;
      case '\f': o += "\\f"; break;
      default:
        if (u < 0x20 || u == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(u));
          o += buf;
        } else {
          o += c;
        }
    }
  }
  o += '"';
  return o;
}

std::string JsonObject::number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

JsonObject::Member& JsonObject::slot(std::string_view key) {
  for (Member& m : members_)
    if (m.key == key) {
      m.object.clear();
      return m;
    }
  members_.push_back({std::string(key), {}, {}});
  return members_.back();
}

void JsonObject::add(std::string_view key, double v) { slot(key).value = number(v); }
void JsonObject::add(std::string_view key, std::int64_t v) { slot(key).value = std::to_string(v); }
void JsonObject::add(std::string_view key, std::uint64_t v) { slot(key).value = std::to_string(v); }
void JsonObject::add(std::string_view key, bool v) { slot(key).value = v ? "true" : "false"; }
void JsonObject::add(std::string_view key, std::string_view v) { slot(key).value = quote(v); }
void JsonObject::add_null(std::string_view key) { slot(key).value = "null"; }
void JsonObject::add(std::string_view key, const JsonObject& v) {
  JsonObject copy = v;  // v may be (part of) *this
  Member& m = slot(key);
  m.value.clear();
  m.object.push_back(std::move(copy));
}

void JsonObject::str_indented(std::string& out, int indent) const {
  if (members_.empty()) {
    out += "{}";
    return;
  }
  const std::string pad(static_cast<std::size_t>(indent + 2), ' ');
  out += "{\n";
  for (std::size_t k = 0; k < members_.size(); ++k) {
    const Member& m = members_[k];
    out += pad;
    out += quote(m.key);
    out += ": ";
    if (!m.object.empty()) m.object.front().str_indented(out, indent + 2);
    else out += m.value;
    if (k + 1 < members_.size()) out += ',';
    out += '\n';
  }
  out.append(static_cast<std::size_t>(indent), ' ');
  out += '}';
}

std::string JsonObject::str() const {
  std::string out;
  str_indented(out, 0);
  out += '\n';
  return out;
}

// ---------------------------------------------------------------------------------------------
// Plots
// ---------------------------------------------------------------------------------------------

std::string shell_quote(std::string_view s) {
  std::string o = "'";
  for (char c : s) {
    if (c == '\'') o += "'\\''";
    else o += c;
  }
  o += '\'';
  return o;
}

namespace {

int run_shell(const std::string& cmd) {
  const int st = std::system(cmd.c_str());
  if (st == -1 || !WIFEXITED(st)) return -1;
  return WEXITSTATUS(st);
}

bool imports_matplotlib(const std::string& python) {
  return run_shell(shell_quote(python) + " -c 'import matplotlib' </dev/null >/dev/null 2>&1") == 0;
}

std::string find_plot_script(std::string& looked) {
  std::vector<fs::path> candidates;
#ifdef TRIAX_SCRIPTS_DIR
  candidates.push_back(fs::path(TRIAX_SCRIPTS_DIR) / "plot_history.py");
#endif
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back(exe.parent_path() / ".." / ".." / "scenarios" / "plot_history.py");
  for (const fs::path& p : candidates) {
    if (fs::is_regular_file(p, ec)) return fs::weakly_canonical(p, ec).string();
    looked += (looked.empty() ? "" : ", ") + p.string();
  }
  return {};
}

/// The last `n` non-empty lines of a text file, joined by "; ".
std::string tail_lines(const fs::path& p, std::size_t n) {
  std::ifstream in(p);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) lines.push_back(line);
  std::string o;
  for (std::size_t k = lines.size() > n ? lines.size() - n : 0; k < lines.size(); ++k)
    o += (o.empty() ? "" : "; ") + lines[k];
  return o;
}

}  // namespace

bool run_plots(const std::string& outdir, std::string& message) {
  try {
    std::string python;
    for (const char* candidate : {"/usr/bin/python3", "python3"}) {
      if (imports_matplotlib(candidate)) {
        python = candidate;
        break;
      }
    }
    if (python.empty()) {
      message = "plots skipped: matplotlib not found";
      return false;
    }
    std::string looked;
    const std::string script = find_plot_script(looked);
    if (script.empty()) {
      message = "plots skipped: plot_history.py not found (looked for " + looked + ")";
      return false;
    }
    const fs::path plots = fs::path(outdir) / "plots";
    std::error_code ec;
    fs::create_directories(plots, ec);
    if (ec) {
      message = "plots skipped: cannot create " + plots.string() + ": " + ec.message();
      return false;
    }
    const fs::path log = plots / "plot_history.log";
    const int rc = run_shell(shell_quote(python) + " " + shell_quote(script) + " " + shell_quote(outdir) +
                             " </dev/null >" + shell_quote(log.string()) + " 2>&1");
    if (rc != 0) {
      const std::string tail = tail_lines(log, 3);
      message = "plots failed (" + python + " " + script + " exited with " + std::to_string(rc) + ")" +
                (tail.empty() ? std::string() : ": " + tail) + " [log: " + log.string() + "]";
      return false;
    }
    message = "plots written to " + plots.string();
    return true;
  } catch (const std::exception& e) {
    message = std::string("plots skipped: ") + e.what();
    return false;
  }
}

}  // namespace dem::scenarios
