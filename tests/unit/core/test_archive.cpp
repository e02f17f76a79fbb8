// Self-describing state archives (core/archive.hpp; issue 17 item 5): named, typed, versioned
// sections; a struct's fields declared once for writing and reading; missing fields at their
// defaults; unknown fields, wrong types and sizes, newer sections and unexpected sections refused
// with the file, section, version and field named; no padding bytes in the output; every member of
// the checkpointed structs described.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <new>
#include <string>
#include <vector>
#include "dem/core/archive.hpp"
#include "dem/core/bond_store.hpp"
#include "dem/core/scenes.hpp"
#include "dem/core/simulation.hpp"
#include "dem/membrane/membrane.hpp"
#include "run_state.hpp"  // scenarios/: the run's checkpointed structs

using namespace dem;
using namespace dem::core;
using Catch::Matchers::Contains;

namespace {

enum class Colour : std::uint8_t { red = 1, green = 2 };

struct Inner {
  double a = 1.5;
  std::string label = "inner";
  template <class V> void fields(V& v) { v("a", a), v("label", label); }
};
struct Row {
  std::uint64_t step = 0;
  bool flag = false;  // padding follows
  double x = 0;
  Inner inner;
  template <class V> void fields(V& v) { v("step", step), v("flag", flag), v("x", x), v("inner", inner); }
};
/// Every kind of member the archive supports.
struct Everything {
  double d = 0.1;
  float f = 0.2f;
  std::int64_t i64 = -3;
  std::uint64_t u64 = 4;
  std::int32_t i32 = -5;
  std::uint32_t u32 = 6;
  std::int16_t i16 = -7;
  std::uint16_t u16 = 8;
  std::int8_t i8 = -9;
  std::uint8_t u8 = 10;
  bool b = true;
  Colour colour = Colour::red;
  std::string s = "text";
  std::array<double, 3> arr{1, 2, 3};
  std::size_t carr[2] = {11, 12};
  std::vector<double> vd{0.5, 0.25};
  std::vector<bool> vb{true, false, true};
  std::vector<std::string> vs{"a", "", "ccc"};
  std::vector<Colour> ve{Colour::green};
  Inner inner;
  std::vector<Row> rows;
  template <class V> void fields(V& v) {
    v("d", d), v("f", f), v("i64", i64), v("u64", u64), v("i32", i32), v("u32", u32), v("i16", i16);
    v("u16", u16), v("i8", i8), v("u8", u8), v("b", b), v("colour:Colour", colour), v("s", s), v("arr", arr);
    v("carr", carr), v("vd", vd), v("vb", vb), v("vs", vs), v("ve:Colour", ve), v("inner", inner), v("rows", rows);
  }
};

/// Row as an older writer had it (no x) and as a newer one has it (an extra member).
struct OldRow {
  std::uint64_t step = 0;
  bool flag = false;
  Inner inner;
  template <class V> void fields(V& v) { v("step", step), v("flag", flag), v("inner", inner); }
};
struct NewRow {
  std::uint64_t step = 0;
  double extra = 0;
  template <class V> void fields(V& v) { v("step", step), v("extra", extra); }
};

Everything changed() {
  Everything e;
  e.d = -0.0, e.f = -1.25f, e.i64 = std::numeric_limits<std::int64_t>::min(), e.u64 = ~0ull, e.i32 = -70000;
  e.u32 = 4000000000u, e.i16 = -300, e.u16 = 65000, e.i8 = -128, e.u8 = 255, e.b = false, e.colour = Colour::green;
  e.s = std::string("with\0nul", 8), e.arr = {std::numeric_limits<double>::denorm_min(), 1e308, -1e-300};
  e.carr[0] = 99, e.carr[1] = 100, e.vd = {std::nan("0x123"), 1.0 / 3.0}, e.vb = {false, true};
  e.vs = {"x", "yy"}, e.ve = {Colour::red, Colour::green}, e.inner = {2.5, "changed"};
  e.rows = {Row{1, true, 0.1, {3.5, "r1"}}, Row{2, false, -0.2, {4.5, ""}}, Row{3, true, 1e-9, {5.5, "r3"}}};
  return e;
}

std::uint64_t bits(double v) {
  std::uint64_t u;
  std::memcpy(&u, &v, sizeof u);
  return u;
}

void check_same(const Everything& a, const Everything& b) {
  CHECK(bits(a.d) == bits(b.d));
  CHECK(a.f == b.f);
  CHECK(a.i64 == b.i64);
  CHECK(a.u64 == b.u64);
  CHECK(a.i32 == b.i32);
  CHECK(a.u32 == b.u32);
  CHECK(a.i16 == b.i16);
  CHECK(a.u16 == b.u16);
  CHECK(a.i8 == b.i8);
  CHECK(a.u8 == b.u8);
  CHECK(a.b == b.b);
  CHECK(a.colour == b.colour);
  CHECK(a.s == b.s);
  for (std::size_t k = 0; k < 3; ++k) CHECK(bits(a.arr[k]) == bits(b.arr[k]));
  CHECK(a.carr[0] == b.carr[0]);
  CHECK(a.carr[1] == b.carr[1]);
  REQUIRE(a.vd.size() == b.vd.size());
  for (std::size_t k = 0; k < a.vd.size(); ++k) CHECK(bits(a.vd[k]) == bits(b.vd[k]));  // NaN payload too
  CHECK(a.vb == b.vb);
  CHECK(a.vs == b.vs);
  CHECK(a.ve == b.ve);
  CHECK(a.inner.a == b.inner.a);
  CHECK(a.inner.label == b.inner.label);
  REQUIRE(a.rows.size() == b.rows.size());
  for (std::size_t k = 0; k < a.rows.size(); ++k) {
    CHECK(a.rows[k].step == b.rows[k].step);
    CHECK(a.rows[k].flag == b.rows[k].flag);
    CHECK(bits(a.rows[k].x) == bits(b.rows[k].x));
    CHECK(a.rows[k].inner.a == b.rows[k].inner.a);
    CHECK(a.rows[k].inner.label == b.rows[k].inner.label);
  }
}

/// Reads section "demo" (reader version `max_version`) of `bytes` into a default Everything.
Everything read_demo(const std::string& bytes, std::uint32_t max_version = 1) {
  InArchive in(bytes, "demo.bin");
  Everything e;
  in.read("demo", max_version, e);
  CHECK(in.at_end());
  return e;
}

std::string message_of(const std::string& bytes, std::uint32_t max_version = 1) {
  try {
    read_demo(bytes, max_version);
  } catch (const ArchiveError& e) {
    return e.what();
  }
  return "(not refused)";
}

}  // namespace

TEST_CASE("archive: a described struct round trips bit for bit, every field named and typed", "[unit][archive]") {
  const Everything a = changed();
  OutArchive out;
  out.write("demo", 1, a);
  check_same(a, read_demo(out.bytes()));
  // The payload lists its fields by name, type and size.
  const auto info = list_fields(out.bytes());
  auto find = [&](const std::string& name) {
    const auto it = std::find_if(info.begin(), info.end(), [&](const FieldInfo& f) { return f.name == name; });
    REQUIRE(it != info.end());
    CHECK(it->section == "demo");
    CHECK(it->version == 1);
    return *it;
  };
  CHECK(find("d").type == FieldType::f64);
  CHECK(find("d").size == 8);
  CHECK(find("colour:Colour").type == FieldType::u8);
  CHECK(find("b").type == FieldType::boolean);
  CHECK(find("s").size == 8);
  CHECK(type_name(find("arr").type) == "vector<f64>");
  CHECK(find("arr").size == 24);
  CHECK(type_name(find("carr").type) == "vector<u64>");
  CHECK(type_name(find("vs").type) == "vector<string>");
  CHECK(find("inner.label").type == FieldType::string);
  CHECK(find("rows[]").type == FieldType::u64);  // the element count, then one column per member
  CHECK(type_name(find("rows[].x").type) == "vector<f64>");
  CHECK(find("rows[].x").size == 3 * 8);
  CHECK(type_name(find("rows[].flag").type) == "vector<bool>");
  CHECK(type_name(find("rows[].inner.label").type) == "vector<string>");
  // Two sections in a row, read back in order; an empty vector of structs stays empty.
  OutArchive two;
  two.write("demo", 1, a);
  two.write("demo", 1, Everything{});
  InArchive in(two.bytes(), "two.bin");
  Everything x, y = changed();
  in.read("demo", 1, x);
  in.read("demo", 1, y);
  CHECK(in.at_end());
  check_same(x, a);
  check_same(y, Everything{});
}

TEST_CASE("archive: a field the writer did not have (an older writer) loads at its default", "[unit][archive]") {
  const Everything a = changed();
  OutArchive out;
  out.section("demo", 1, [&](FieldWriter& v) {
    Everything e = a;
    // every field but "u32", "inner.label" and the column "rows[].x"
    v("d", e.d), v("f", e.f), v("i64", e.i64), v("u64", e.u64), v("i32", e.i32), v("i16", e.i16);
    v("u16", e.u16), v("i8", e.i8), v("u8", e.u8), v("b", e.b), v("colour:Colour", e.colour), v("s", e.s);
    v("arr", e.arr), v("carr", e.carr), v("vd", e.vd), v("vb", e.vb), v("vs", e.vs), v("ve:Colour", e.ve);
    v("inner.a", e.inner.a);
    std::vector<OldRow> old;
    for (const Row& r : a.rows) old.push_back({r.step, r.flag, r.inner});
    v("rows", old);
  });
  const Everything b = read_demo(out.bytes());
  const Everything def;
  CHECK(b.u32 == def.u32);
  CHECK(b.inner.label == def.inner.label);
  CHECK(b.inner.a == a.inner.a);
  REQUIRE(b.rows.size() == a.rows.size());
  for (std::size_t k = 0; k < b.rows.size(); ++k) {
    CHECK(b.rows[k].x == Row{}.x);
    CHECK(b.rows[k].step == a.rows[k].step);
    CHECK(b.rows[k].inner.label == a.rows[k].inner.label);
  }
  CHECK(b.i16 == a.i16);
  CHECK(b.vs == a.vs);
}

TEST_CASE("archive: an unknown field, a wrong type or size, a newer section and an unexpected section are refused",
          "[unit][archive]") {
  const Everything a = changed();
  SECTION("unknown field") {
    OutArchive out;
    out.section("demo", 1, [&](FieldWriter& v) {
      visit_fields(v, const_cast<Everything&>(a));
      v("added_later", 1.0);
    });
    const std::string m = message_of(out.bytes());
    CHECK_THAT(m, Contains("demo.bin") && Contains("section 'demo' (version 1)") && Contains("field 'added_later'") &&
                      Contains("unknown"));
  }
  SECTION("unknown column of a vector of structs") {
    OutArchive out;
    out.section("demo", 1, [&](FieldWriter& v) { v("rows", std::vector<NewRow>(2)); });
    CHECK_THAT(message_of(out.bytes()), Contains("field 'rows[].extra'") && Contains("unknown"));
  }
  SECTION("wrong type") {
    OutArchive out;
    out.section("demo", 1, [&](FieldWriter& v) { v("d", std::int32_t{3}); });
    CHECK_THAT(message_of(out.bytes()), Contains("demo.bin") && Contains("section 'demo' (version 1)") &&
                                            Contains("field 'd'") && Contains("stored as i32") &&
                                            Contains("reads f64"));
    OutArchive vec;
    vec.section("demo", 1, [&](FieldWriter& v) { v("vd", std::vector<float>{1.f}); });
    CHECK_THAT(message_of(vec.bytes()), Contains("field 'vd'") && Contains("vector<f32>") && Contains("vector<f64>"));
    OutArchive enm;  // an enum stored with another underlying type
    enm.section("demo", 1, [&](FieldWriter& v) { v("colour:Colour", std::uint32_t{1}); });
    CHECK_THAT(message_of(enm.bytes()), Contains("field 'colour:Colour'") && Contains("u32"));
  }
  SECTION("wrong size") {
    OutArchive out;  // a fixed-length array of another length
    out.section("demo", 1, [&](FieldWriter& v) { v("arr", std::vector<double>{1, 2}); });
    CHECK_THAT(message_of(out.bytes()), Contains("field 'arr'") && Contains("16 bytes") && Contains("3 elements"));
    OutArchive col;  // a column shorter than the element count
    col.section("demo", 1, [&](FieldWriter& v) {
      v("rows[]", std::uint64_t{3});
      v("rows[].x", std::vector<double>{1});
    });
    CHECK_THAT(message_of(col.bytes()), Contains("field 'rows[].x'") && Contains("3 elements"));
  }
  SECTION("newer section version") {
    OutArchive out;
    out.write("demo", 2, a);
    const std::string m = message_of(out.bytes(), 1);
    CHECK_THAT(m, Contains("demo.bin") && Contains("section 'demo' has version 2") && Contains("up to 1") &&
                      Contains("newer build"));
    check_same(read_demo(out.bytes(), 2), a);  // a reader that knows version 2
    OutArchive old;
    old.write("demo", 1, a);
    InArchive in(old.bytes(), "old.bin");
    Everything e;
    in.section("demo", 2, [&](FieldReader& v) {
      CHECK(v.version() == 1);  // an older section, for the reader to migrate
      visit_fields(v, e);
    });
    check_same(e, a);
  }
  SECTION("missing or unexpected section") {
    OutArchive out;
    out.write("other", 1, a);
    CHECK_THAT(message_of(out.bytes()),
               Contains("demo.bin") && Contains("section 'demo' expected") && Contains("found section 'other'"));
    CHECK_THAT(message_of(std::string()), Contains("section 'demo' expected") && Contains("end of the state"));
  }
  SECTION("truncated or corrupted payload") {
    OutArchive out;
    out.write("demo", 1, a);
    for (std::size_t cut : {std::size_t(1), std::size_t(9), out.bytes().size() / 2, out.bytes().size() - 1})
      CHECK_THAT(message_of(out.bytes().substr(0, cut)), Contains("truncated"));
  }
}

TEST_CASE("archive: no padding reaches the output (identical values give identical bytes)", "[unit][archive]") {
  // Rows (a bool then a double: 7 padding bytes) and the checkpointed structs with padding, built in
  // memory filled with different garbage: the written bytes do not depend on it.
  auto bytes_of = [](unsigned char garbage) {
    alignas(64) unsigned char mem[3][1024];
    std::memset(mem, garbage, sizeof mem);
    auto* row = new (mem[0]) Row{7, true, 0.5, {1, "x"}};
    auto* rec = new (mem[1]) HistoryRecord{42, true, 1, 2, 3, 4, 5, 6, 7, 8, 9};
    auto* brk = new (mem[2]) BreakRecord{};
    brk->mode = BreakMode::shear, brk->bond = 3;
    OutArchive out;
    out.section("padding", 1, [&](FieldWriter& v) {
      v("row", *row), v("history", *rec), v("break", *brk);
      v("rows", std::vector<Row>(2, *row)), v("histories", std::vector<HistoryRecord>(3, *rec));
    });
    std::string b = out.bytes();
    row->~Row();
    return b;
  };
  CHECK(bytes_of(0x00) == bytes_of(0xff));
  CHECK(bytes_of(0x00) == bytes_of(0x5a));
}

namespace {
/// Records where each member handed to the visitor sits in the object (nested structs as one member).
struct Cover {
  const char* base;
  struct Member {
    std::size_t offset, size, align;
    std::string name;
  };
  std::vector<Member> members;
  template <class T> void operator()(std::string_view name, T& m) {
    members.push_back(
        {static_cast<std::size_t>(reinterpret_cast<const char*>(&m) - base), sizeof(T), alignof(T), std::string(name)});
  }
};
/// The members handed to fields() tile the struct: each starts where the previous one ends, rounded
/// up to its alignment, and the last ends where sizeof rounds up to. A member left out of fields()
/// leaves a hole (unless it is smaller than the padding before an aligned member).
template <class S> void check_covered(const char* what) {
  INFO(what);
  S s{};
  Cover c{reinterpret_cast<const char*>(&s), {}};
  visit_fields(c, s);
  std::sort(c.members.begin(), c.members.end(), [](const auto& a, const auto& b) { return a.offset < b.offset; });
  REQUIRE(!c.members.empty());
  CHECK(c.members.front().offset == 0);
  auto up = [](std::size_t n, std::size_t a) { return (n + a - 1) / a * a; };
  std::size_t end = 0;
  for (const auto& m : c.members) {
    INFO("member " << m.name);
    CHECK(m.offset == up(end, m.align));
    end = m.offset + m.size;
  }
  CHECK(up(end, alignof(S)) == sizeof(S));
}
}  // namespace

TEST_CASE("archive: every member of the checkpointed structs is in its fields()", "[unit][archive]") {
  check_covered<SimParams>("SimParams");
  check_covered<EnergyLedger>("EnergyLedger");
  check_covered<WallProps>("WallProps");
  check_covered<HistoryRecord>("HistoryRecord");
  check_covered<Block>("Block");
  check_covered<BreakRecord>("BreakRecord");
  check_covered<kernels::WallGeom>("WallGeom");
  check_covered<kernels::HertzMindlin::Params>("HertzMindlin::Params");
  check_covered<kernels::RollingResistance::Params>("RollingResistance::Params");
  check_covered<CylinderSample>("CylinderSample");
  check_covered<CylinderSampleState>("CylinderSampleState");
  check_covered<membrane::MembraneParams>("MembraneParams");
  check_covered<membrane::MembraneGeometry>("MembraneGeometry");
  check_covered<membrane::RowState>("RowState");
  check_covered<membrane::RowGeom>("RowGeom");
  check_covered<membrane::RingGrid>("RingGrid");
  check_covered<scenarios::RunState>("RunState");
  check_covered<scenarios::ShearRow>("ShearRow");
  check_covered<scenarios::ProfileSpread>("ProfileSpread");
}

TEST_CASE("archive: a simulation's state is sections of named fields", "[unit][archive]") {
  Simulation sim;
  ParticleSpec p;
  p.radius = 1e-3, p.density = 2650, p.k_n = p.k_s = 1e6, p.mu = 0.5;
  std::vector<ParticleSpec> specs(3, p);
  for (std::size_t k = 0; k < specs.size(); ++k) specs[k].x = 0.0021 * static_cast<double>(k);
  sim.add_particles(specs);
  sim.add_plane({0, 0, -0.002}, {0, 0, 1}, 1e6, 1e6, 0.3, "floor");
  sim.run(3);
  OutArchive out;
  sim.save_state(out);
  std::vector<std::string> sections;
  bool has_x = false, has_wall_name = false, has_dt = false;
  for (const FieldInfo& f : list_fields(out.bytes())) {
    if (sections.empty() || sections.back() != f.section) sections.push_back(f.section);
    has_x = has_x || (f.section == "particles" && f.name == "x" && f.type == vector_of(FieldType::f64));
    has_wall_name = has_wall_name || (f.section == "walls" && f.name == "props[].name");
    has_dt = has_dt || (f.section == "simulation" && f.name == "dt" && f.type == FieldType::f64);
  }
  CHECK(sections == std::vector<std::string>{"simulation", "particles", "walls", "contacts", "counters"});
  CHECK(has_x);
  CHECK(has_wall_name);
  CHECK(has_dt);
  Simulation b;
  InArchive in(out.bytes(), "sim.bin");
  b.load_state(in);
  CHECK(in.at_end());
  CHECK(b.step_count() == 3);
  CHECK(b.wall_props(0).name == "floor");
  CHECK(b.particles().x == sim.particles().x);
}
