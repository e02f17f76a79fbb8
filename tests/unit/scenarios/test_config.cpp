// Scenario files and --set overrides (issue 5): defaults, round trip, and malformed input, each of
// which must raise a ConfigError naming the offending key (or the file position).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include "config.hpp"

using namespace dem::scenarios;
using Catch::Matchers::Contains;
using dem::membrane::AreaConvention;
using dem::membrane::ShearRotation;

namespace {

struct Caught {
  std::string message, key;
};

Caught parse_fail(const std::string& text) {
  try {
    (void)parse_scenario(text, "t.toml");
  } catch (const ConfigError& e) {
    return {e.what(), e.key()};
  }
  FAIL("no ConfigError for: " << text);
  return {};
}

Caught override_fail(const std::string& assignment) {
  Scenario s;
  try {
    apply_override(s, assignment);
    validate(s);
  } catch (const ConfigError& e) {
    return {e.what(), e.key()};
  }
  FAIL("no ConfigError for --set " << assignment);
  return {};
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

TEST_CASE("defaults are the reference scenario and valid", "[config]") {
  const Scenario s;
  REQUIRE_NOTHROW(validate(s));
  CHECK(s.sample.diameter == 0.05);
  CHECK(s.sample.n_particles == 7250);
  CHECK(s.bonds.kn == 3.183e12);
  CHECK(s.membrane.params.diameter_ratio == 2.0 / 3.0);
  CHECK(s.membrane.params.area_convention == AreaConvention::inner);  // revised D2 (issue 15): exactly p on the sample
  CHECK(s.membrane.params.latex_interrow);  // interrow_bonds = "latex" (issue 15: docs/membrane_fidelity.md)
  CHECK(s.membrane.params.interrow_shear_hoop_relief);
  CHECK(s.numerics.damping_frame == DampingFrame::affine);
  CHECK(s.sample.layers == SampleLayers::complete);
  CHECK(s.membrane.params.shear_rotation == ShearRotation::first_order);
  CHECK(s.loading.ramp_steps == 100000);
  CHECK(s.numerics.threads == 0);
}

TEST_CASE("scenarios/reference.toml gives exactly the built-in defaults and lists every key", "[config]") {
  const Scenario r = load_scenario(TRIAX_REFERENCE_TOML);
  CHECK(to_toml(r) == to_toml(Scenario{}));
  CHECK(r == Scenario{});
  // Every key appears literally (a missing key would silently parse as its default).
  std::set<std::string> found;
  std::istringstream in(read_text(TRIAX_REFERENCE_TOML));
  std::string line, section;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (line[0] == '[') {
      section = line.substr(1, line.find(']') - 1);
      continue;
    }
    const auto eq = line.find_first_of(" =");
    found.insert(section.empty() ? line.substr(0, eq) : section + "." + line.substr(0, eq));
  }
  const auto keys = scenario_keys();
  CHECK(found == std::set<std::string>(keys.begin(), keys.end()));
  CHECK(keys.size() == 90);  // the key table's size (a new key: reference.toml lists it too)
}

TEST_CASE("scenarios/reference.toml is the text the key table generates (triax keys)", "[config]") {
  const std::string committed = read_text(TRIAX_REFERENCE_TOML), generated = reference_toml();
  INFO(
      "scenarios/reference.toml differs from the key table's text: regenerate it with "
      "`build/test/triax keys > scenarios/reference.toml` and commit it");
  CHECK(committed == generated);
  // Readable: no line beyond ~130 characters but a key = value that is long itself.
  std::istringstream in(generated);
  std::string line;
  while (std::getline(in, line)) CHECK(line.size() <= 140);
}

TEST_CASE("the [membrane] keys are the engine's MembraneParams: one default for each", "[config]") {
  // The keys point into Scenario::Membrane::params, so a default scenario maps to a default
  // MembraneParams (the stages set k_n, k_s from membrane.kn, ks only).
  CHECK(Scenario{}.membrane.params == dem::membrane::MembraneParams{});
  Scenario s;
  apply_override(s, "membrane.interrow_bonds=linear");
  apply_override(s, "membrane.hoop_relief_mode=radius");
  apply_override(s, "membrane.hoop_trigger=gap");
  apply_override(s, "membrane.hoop_shrink_threshold=0.02");
  CHECK_FALSE(s.membrane.params.latex_interrow);
  CHECK(s.membrane.params.hoop_relief_mode == dem::membrane::MembraneParams::ReliefMode::radius);
  CHECK(s.membrane.params.hoop_trigger == dem::membrane::MembraneParams::HoopTrigger::gap);
  CHECK(s.membrane.params.hoop_shrink_threshold == 0.02);
  CHECK(scenario_differences(Scenario{}, s).size() == 4);
  CHECK_THAT(to_toml(s), Contains("interrow_bonds = \"linear\"") && Contains("hoop_relief_mode = \"radius\"") &&
                             Contains("hoop_trigger = \"gap\""));
}

TEST_CASE("empty file means all defaults", "[config]") {
  CHECK(parse_scenario("", "empty.toml") == Scenario{});
  CHECK(parse_scenario("# only a comment\n\n", "c.toml") == Scenario{});
}

TEST_CASE("to_toml round-trips, including non-default values", "[config]") {
  Scenario s;
  s.name = "sweep-4MPa.v2";
  s.seed = 123456789012345ULL;
  s.sample.n_particles = 0;
  s.sample.d_min = 0.0021;
  s.bonds.enabled = false;
  s.membrane.params.diameter_ratio = 0.1 + 0.2;
  s.membrane.params.area_convention = AreaConvention::inner;
  s.membrane.params.shear_rotation = ShearRotation::exact;
  s.membrane.params.latex_interrow = true;
  s.loading.confining_pressure = 4e6;
  s.numerics.threads = 2;
  s.output.snapshot_every_strain = 0;
  const std::string text = to_toml(s);
  CHECK(parse_scenario(text, "rt.toml") == s);
  CHECK_THAT(text, Contains("area_convention = \"inner\""));
  CHECK_THAT(text, Contains("shear_rotation = \"exact\""));
  CHECK_THAT(text, Contains("interrow_bonds = \"latex\""));
  CHECK(parse_scenario(to_toml(Scenario{}), "d.toml") == Scenario{});
}

TEST_CASE("real-valued keys accept integers; a partial file keeps the other defaults", "[config]") {
  const Scenario s =
      parse_scenario("name = \"x\"\n[sample]\nkn = 20000000\n[loading]\nconfining_pressure = 4e6\n", "p.toml");
  CHECK(s.sample.kn == 2e7);
  CHECK(s.loading.confining_pressure == 4e6);
  CHECK(s.sample.ks == 1e7);
  CHECK(s.name == "x");
}

TEST_CASE("overrides set any key, in order", "[config]") {
  Scenario s;
  apply_override(s, "loading.confining_pressure=4e6");
  apply_override(s, " bonds.enabled = false ");
  apply_override(s, "membrane.area_convention=inner");
  apply_override(s, "membrane.shear_rotation=exact");
  apply_override(s, "name=p4");
  apply_override(s, "name=\"p4b\"");
  apply_override(s, "seed=7");
  apply_override(s, "sample.n_particles=3000");
  apply_override(s, "sample.kn=20000000");
  CHECK(s.loading.confining_pressure == 4e6);
  CHECK_FALSE(s.bonds.enabled);
  CHECK(s.membrane.params.area_convention == AreaConvention::inner);
  CHECK(s.membrane.params.shear_rotation == ShearRotation::exact);
  CHECK(s.name == "p4b");
  CHECK(s.seed == 7);
  CHECK(s.sample.n_particles == 3000);
  CHECK(s.sample.kn == 2e7);
  // d_max raised first, then d_min: only the final state is cross-checked.
  apply_override(s, "sample.d_max=0.006");
  apply_override(s, "sample.d_min=0.005");
  CHECK_NOTHROW(validate(s));
}

// ---- malformed scenario files -----------------------------------------------------------------

TEST_CASE("malformed: missing file", "[config][malformed]") {
  try {
    (void)load_scenario("/nonexistent/dir/scenario.toml");
    FAIL("no error");
  } catch (const ConfigError& e) {
    CHECK_THAT(e.what(), Contains("cannot open") && Contains("/nonexistent/dir/scenario.toml"));
  }
}

TEST_CASE("malformed: a directory instead of a file", "[config][malformed]") {
  CHECK_THROWS_WITH(load_scenario(std::filesystem::temp_directory_path().string()), Contains("cannot open"));
}

TEST_CASE("malformed: unknown key, with the nearest key suggested", "[config][malformed]") {
  const auto c = parse_fail("[sample]\ndiamter = 0.05\n");
  CHECK_THAT(c.message, Contains("unknown key sample.diamter") && Contains("did you mean sample.diameter?"));
  CHECK_THAT(c.message, Contains("t.toml:2:"));
  CHECK(c.key == "sample.diamter");
}

TEST_CASE("malformed: key in the wrong section suggests the right section", "[config][malformed]") {
  const auto c = parse_fail("[sample]\nconfining_pressure = 1e6\n");
  CHECK_THAT(c.message, Contains("sample.confining_pressure") && Contains("loading.confining_pressure"));
}

TEST_CASE("malformed: unknown top-level key", "[config][malformed]") {
  const auto c = parse_fail("nmae = \"x\"\n");
  CHECK_THAT(c.message, Contains("unknown key nmae") && Contains("did you mean name?"));
}

TEST_CASE("malformed: unknown section", "[config][malformed]") {
  const auto c = parse_fail("[samples]\ndiameter = 0.05\n");
  CHECK_THAT(c.message, Contains("unknown section [samples]") && Contains("[sample]"));
}

TEST_CASE("malformed: wrong types", "[config][malformed]") {
  CHECK_THAT(parse_fail("[sample]\ndiameter = \"0.05\"\n").message,
             Contains("sample.diameter = \"0.05\"") && Contains("must be a number"));
  CHECK_THAT(parse_fail("[sample]\nn_particles = 7250.5\n").message,
             Contains("sample.n_particles") && Contains("integer"));
  CHECK_THAT(parse_fail("[bonds]\nenabled = 1\n").message, Contains("bonds.enabled") && Contains("true or false"));
  CHECK_THAT(parse_fail("name = 5\n").message, Contains("name = 5") && Contains("string"));
  CHECK_THAT(parse_fail("[loading]\nconfining_pressure = [1e6, 4e6]\n").message,
             Contains("loading.confining_pressure") && Contains("an array"));
  CHECK_THAT(parse_fail("[platens]\nkn = 1979-05-27\n").message, Contains("platens.kn"));
  CHECK_THAT(parse_fail("sample = 3\n").message, Contains("sample") && Contains("must be a table"));
  CHECK_THAT(parse_fail("[sample.diameter]\nx = 1\n").message, Contains("sample.diameter") && Contains("a table"));
}

TEST_CASE("malformed: negative and zero sizes", "[config][malformed]") {
  const auto c = parse_fail("[sample]\ndiameter = -0.05\n");
  CHECK_THAT(c.message, Contains("sample.diameter = -0.05 is invalid: must be > 0"));
  CHECK(c.key == "sample.diameter");
  CHECK_THAT(parse_fail("[sample]\nheight = 0\n").message, Contains("sample.height = 0") && Contains("> 0"));
  CHECK_THAT(parse_fail("[sample]\nd_min = 0.0\n").message, Contains("sample.d_min = 0"));
  CHECK_THAT(parse_fail("[bonds]\nradius = -1e-3\n").message, Contains("bonds.radius = -0.001"));
  CHECK_THAT(parse_fail("[sample]\nn_particles = -5\n").message,
             Contains("sample.n_particles = -5") && Contains("[0, 100000000]"));
  CHECK_THAT(parse_fail("[output]\nhistory_every = 0\n").message,
             Contains("output.history_every = 0") && Contains(">= 1"));
  CHECK_THAT(parse_fail("[loading]\nramp_steps = 0\n").message, Contains("loading.ramp_steps = 0"));
}

TEST_CASE("malformed: d_min > d_max and d_max too large for the cylinder", "[config][malformed]") {
  const auto c = parse_fail("[sample]\nd_min = 0.005\n");
  CHECK_THAT(c.message, Contains("sample.d_min = 0.005 is invalid: must be <= sample.d_max (0.004)"));
  CHECK(c.key == "sample.d_min");
  CHECK_THAT(parse_fail("[sample]\nd_max = 0.02\n").message,
             Contains("sample.d_max = 0.02") && Contains("sample.diameter / 4 (0.0125)"));
}

TEST_CASE("malformed: confining pressure <= 0", "[config][malformed]") {
  CHECK_THAT(parse_fail("[loading]\nconfining_pressure = 0\n").message,
             Contains("loading.confining_pressure = 0 is invalid: must be > 0"));
  CHECK_THAT(parse_fail("[loading]\nconfining_pressure = -1e6\n").message,
             Contains("loading.confining_pressure = -1e+06"));
}

TEST_CASE("malformed: NaN and infinities", "[config][malformed]") {
  CHECK_THAT(parse_fail("[sample]\nkn = nan\n").message, Contains("sample.kn = nan") && Contains("finite"));
  CHECK_THAT(parse_fail("[loading]\nplaten_velocity = inf\n").message,
             Contains("loading.platen_velocity = inf") && Contains("finite"));
  CHECK_THAT(parse_fail("[sample]\nd_min = -inf\n").message, Contains("sample.d_min = -inf"));
}

TEST_CASE("malformed: binary garbage gives a parse error with line and column", "[config][malformed]") {
  const std::string garbage(
      "\x7f"
      "ELF\x02\x01\x01\x00\x00\xff\xfe\x89PNG\r\n\x1a\n",
      18);
  const auto c = parse_fail(garbage);
  CHECK_THAT(c.message, Contains("t.toml:1:") && Contains("TOML syntax error"));
  CHECK_THAT(parse_fail(std::string("name = \"a\"\n\xff\xfe\xfd = 1\n")).message,
             Contains("t.toml:") && Contains("utf-8"));
}

TEST_CASE("malformed: TOML syntax errors name the position", "[config][malformed]") {
  CHECK_THAT(parse_fail("name = \"x\"\n[sample]\ndiameter = \"0.05\n").message, Contains("t.toml:3:"));
  CHECK_THAT(parse_fail("[sample]\ndiameter = 0.05\ndiameter = 0.06\n").message, Contains("t.toml:3:"));
  CHECK_THAT(parse_fail("[sample\n").message, Contains("t.toml:1:"));
}

TEST_CASE("malformed: bad enumerations and out-of-range fractions", "[config][malformed]") {
  CHECK_THAT(parse_fail("[membrane]\narea_convention = \"center\"\n").message,
             Contains("membrane.area_convention = \"center\"") && Contains("\"centre\", \"inner\""));
  CHECK_THAT(parse_fail("[membrane]\nshear_rotation = \"second_order\"\n").message,
             Contains("membrane.shear_rotation = \"second_order\"") && Contains("\"exact\", \"first_order\""));
  CHECK_THAT(parse_fail("[membrane]\nshear_rotation = 1\n").message, Contains("membrane.shear_rotation = 1"));
  CHECK_THAT(parse_fail("[sample]\ndamping = 1.0\n").message,
             Contains("sample.damping = 1 is invalid: must be in [0, 1)"));
  CHECK_THAT(parse_fail("[membrane]\ntension_ratio = 0\n").message,
             Contains("membrane.tension_ratio = 0 is invalid: must be in (0, 1]"));
  CHECK_THAT(parse_fail("[membrane]\ntension_ratio = 1.5\n").message,
             Contains("membrane.tension_ratio = 1.5 is invalid: must be in (0, 1]"));
  CHECK_THAT(parse_fail("[sample]\ndamping = -0.1\n").message, Contains("sample.damping = -0.1"));
  CHECK_THAT(parse_fail("[sample]\nporosity = 1\n").message, Contains("sample.porosity = 1") && Contains("(0, 1)"));
  CHECK_THAT(parse_fail("[sample]\nfriction = -0.5\n").message, Contains("sample.friction = -0.5") && Contains(">= 0"));
  CHECK_THAT(parse_fail("[numerics]\ntimestep_safety = 1.5\n").message,
             Contains("numerics.timestep_safety = 1.5") && Contains("(0, 1]"));
  CHECK_THAT(parse_fail("[numerics]\ndensity_scaling = 0.5\n").message, Contains("numerics.density_scaling = 0.5"));
  CHECK_THAT(parse_fail("[numerics]\nthreads = 2000\n").message,
             Contains("numerics.threads = 2000") && Contains("[0, 1024]"));
  CHECK_THAT(parse_fail("name = \"../etc\"\n").message, Contains("name = \"../etc\""));
  CHECK_THAT(parse_fail("name = \"\"\n").message, Contains("name"));
}

TEST_CASE("malformed: validate() rejects a bad programmatic scenario", "[config][malformed]") {
  Scenario s;
  s.loading.confining_pressure = std::nan("");
  CHECK_THROWS_WITH(validate(s), Contains("loading.confining_pressure = nan"));
  s = Scenario{};
  s.numerics.threads = -1;
  CHECK_THROWS_WITH(validate(s), Contains("numerics.threads = -1"));
}

// ---- malformed --set overrides --------------------------------------------------------------------

TEST_CASE("malformed override: no '='", "[config][malformed]") {
  CHECK_THAT(override_fail("loading.confining_pressure").message,
             Contains("--set loading.confining_pressure") && Contains("expected section.key=value"));
  CHECK_THAT(override_fail("=4e6").message, Contains("missing key"));
}

TEST_CASE("malformed override: unknown key and section, with suggestions", "[config][malformed]") {
  const auto c = override_fail("loading.confining_presure=4e6");
  CHECK_THAT(c.message,
             Contains("unknown key loading.confining_presure") && Contains("did you mean loading.confining_pressure?"));
  CHECK(c.key == "loading.confining_presure");
  CHECK_THAT(override_fail("sampel.kn=1e7").message, Contains("unknown section sampel") && Contains("sample.kn"));
  CHECK_THAT(override_fail("confining_pressure=4e6").message, Contains("loading.confining_pressure"));
  CHECK_THAT(override_fail("sample=1").message, Contains("unknown key sample"));
}

TEST_CASE("malformed override: wrong types and values", "[config][malformed]") {
  CHECK_THAT(override_fail("sample.kn=abc").message, Contains("sample.kn = abc is invalid: must be a number"));
  CHECK_THAT(override_fail("bonds.enabled=yes").message, Contains("bonds.enabled") && Contains("true or false"));
  CHECK_THAT(override_fail("loading.ramp_steps=1e5").message, Contains("loading.ramp_steps") && Contains("integer"));
  CHECK_THAT(override_fail("sample.kn=nan").message, Contains("sample.kn = nan") && Contains("finite"));
  CHECK_THAT(override_fail("loading.confining_pressure=-4e6").message, Contains("loading.confining_pressure = -4e+06"));
  CHECK_THAT(override_fail("loading.confining_pressure=").message, Contains("missing value"));
  CHECK_THAT(override_fail("membrane.area_convention=outer").message, Contains("membrane.area_convention = \"outer\""));
  CHECK_THAT(override_fail("sample.kn=1e7\nfoo=1").message, Contains("sample.kn"));
  CHECK_THAT(override_fail("sample.d_min=0.005").message, Contains("sample.d_min = 0.005") && Contains("sample.d_max"));
}

// ---- issue 16: sanity limits and derived sizes ---------------------------------------------------

TEST_CASE("issue 16: absurd magnitudes, denormals and dot-only names are refused with the key named",
          "[config][malformed]") {
  CHECK_THAT(parse_fail("[sample]\ndensity = 4.9e-324\n").message, Contains("sample.density") && Contains("denormal"));
  CHECK_THAT(parse_fail("[sample]\nks = 5e-324\n").message, Contains("sample.ks") && Contains("denormal"));
  CHECK_THAT(parse_fail("[sample]\nd_min = 5e-324\n").message, Contains("sample.d_min"));
  CHECK_THAT(parse_fail("[sample]\ndiameter = 1e308\n").message,
             Contains("sample.diameter = 1e+308") && Contains("<= 10"));
  CHECK_THAT(parse_fail("[loading]\nconfining_pressure = 1e12\n").message,
             Contains("loading.confining_pressure = 1e+12") && Contains("> 0 and <= 1e+09"));
  CHECK_THAT(parse_fail("[numerics]\ntimestep_safety = 1e-300\n").message,
             Contains("numerics.timestep_safety") && Contains(">= 0.001"));
  CHECK_THAT(parse_fail("[loading]\nplaten_velocity = 1e-300\n").message, Contains("loading.platen_velocity"));
  CHECK_THAT(parse_fail("name = \"..\"\n").message, Contains("name") && Contains("not only dots"));
  CHECK_THAT(parse_fail("name = \".\"\n").message, Contains("not only dots"));
  CHECK(parse_scenario("name = \"a.b..c\"\n[sample]\nks = 0\n", "t.toml").sample.ks == 0);  // 0 is not a denormal
}

TEST_CASE("issue 16: derived sizes are computed and checked before anything is allocated", "[config]") {
  const Scenario ref;
  const Derived d = check_feasible(ref, 64e9);
  CHECK(d.n_sample == 7250);
  CHECK_FALSE(d.n_from_porosity);
  CHECK(d.membrane_cols == 121);  // as the Membrane constructor sizes it (test_membrane_geometry)
  CHECK(d.membrane_rows == 105);
  CHECK(d.height_at_porosity == Approx(0.1).epsilon(0.01));
  CHECK(d.memory_bytes > 5e7);
  CHECK(d.memory_bytes < 2e8);
  CHECK(d.cells > 1000);
  CHECK(d.cells <= 8 * (d.n_sample + d.n_membrane) + 1000);
  // the memory estimate against a machine of 50 MB
  try {
    (void)check_feasible(ref, 5e7);
    FAIL("no ConfigError");
  } catch (const ConfigError& e) {
    CHECK_THAT(e.what(), Contains("memory") && Contains("this machine has 50 MB") && Contains("sample.n_particles"));
  }
  // N at odds with the height: 3000 spheres fill 41 mm of the 100 mm sample
  Scenario s;
  s.sample.n_particles = 3000;
  CHECK_THROWS_WITH(check_feasible(s, 64e9),
                    Contains("sample.n_particles = 3000") && Contains("sample.height") && Contains("about 7250"));
  s.sample.n_particles = 7000;  // 3.4 % short: within the tolerance
  CHECK_NOTHROW(check_feasible(s, 64e9));
  // N from the porosity: the 1e8 cap applies to it too
  s = Scenario{};
  s.sample.n_particles = 0;
  CHECK(check_feasible(s, 64e9).n_sample == 7250);  // as particle_count (0.42 porosity of 50 x 100 mm)
  CHECK(particle_count(s.sample) == 7250);
  s.sample.d_min = s.sample.d_max = 1e-5;
  CHECK_THROWS_WITH(check_feasible(s, 64e9), Contains("N = 2.1") && Contains("e+11 spheres") && Contains("[1, 1e8]"));
  // the membrane's ball count
  s = Scenario{};
  s.membrane.params.diameter_ratio = 1e-3;
  CHECK_THROWS_WITH(check_feasible(s, 64e9), Contains("membrane.diameter_ratio") && Contains("1e8"));
  s.membrane.params.diameter_ratio = 1e-7;
  CHECK_THROWS_WITH(check_feasible(s, 64e9), Contains("balls per ring"));
}

TEST_CASE("sample.contact_law and the Hertz-Mindlin and rolling-resistance keys", "[config]") {
  const Scenario s = parse_scenario(
      "[sample]\ncontact_law = \"hertz_mindlin\"\nyoungs_modulus = 5e9\npoisson_ratio = 0.25\nrestitution = 0.5\n"
      "rolling_friction = 0.1\nrolling_damping = 0\n",
      "h.toml");
  CHECK(s.sample.contact_law == ContactLawChoice::hertz_mindlin);
  CHECK(s.sample.youngs_modulus == 5e9);
  CHECK(s.sample.poisson_ratio == 0.25);
  CHECK(s.sample.restitution == 0.5);
  CHECK(s.sample.rolling_friction == 0.1);
  CHECK(s.sample.rolling_damping == 0);
  CHECK(parse_scenario(to_toml(s), "rt.toml") == s);
  CHECK_THAT(to_toml(s), Contains("contact_law = \"hertz_mindlin\""));
  Scenario o;
  apply_override(o, "sample.contact_law=hertz_mindlin");
  CHECK(o.sample.contact_law == ContactLawChoice::hertz_mindlin);
  CHECK_THAT(parse_fail("[sample]\ncontact_law = \"hertz\"\n").message,
             Contains("sample.contact_law = \"hertz\"") && Contains("\"linear\", \"hertz_mindlin\""));
  CHECK_THAT(parse_fail("[sample]\npoisson_ratio = 0.5\n").message, Contains("sample.poisson_ratio = 0.5"));
  CHECK_THAT(parse_fail("[sample]\nrestitution = 0\n").message, Contains("sample.restitution = 0"));
  CHECK_THAT(parse_fail("[sample]\nrolling_friction = -0.1\n").message, Contains("sample.rolling_friction = -0.1"));
}

TEST_CASE("scenario_differences: compared by value; a key missing from an older file is at its default",
          "[unit][config]") {
  const Scenario s = parse_scenario("", "defaults.toml");
  std::string text = to_toml(s);
  CHECK(scenario_differences(parse_scenario(text), s).empty());
  // The configuration stored in a checkpoint written before [sample] rolling_damping existed.
  const auto pos = text.find("\nrolling_damping = ");
  REQUIRE(pos != std::string::npos);
  std::string older = text;
  older.erase(pos, older.find('\n', pos + 1) - pos);
  REQUIRE(older.find("rolling_damping") == std::string::npos);
  CHECK(scenario_differences(parse_scenario(older, "older.toml"), s).empty());
  // A changed value is a different configuration, named by its key and both values.
  Scenario t = s;
  t.loading.confining_pressure = 2e6;
  const auto d = scenario_differences(s, t);
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0], Catch::StartsWith("loading.confining_pressure: "));
  CHECK_THAT(d[0], Catch::Contains(" vs "));
}

TEST_CASE("inert settings: a key that the rest of the scenario makes inert is named, with the key it needs",
          "[config]") {
  CHECK(inert_settings(Scenario{}).empty());  // the defaults
  CHECK(inert_settings(parse_scenario(read_text(TRIAX_REFERENCE_TOML), "reference.toml")).empty());
  Scenario s;
  s.membrane.params.latex_interrow = false;      // the paper's linear bonds between rows
  CHECK(inert_settings(s).empty());              // the latex keys at their defaults: nothing to say
  s.membrane.params.interrow_shear_ratio = 0.3;  // linear bonds between rows: inert
  s.membrane.params.interrow_shear_hoop_relief = false;
  auto n = inert_settings(s);
  REQUIRE(n.size() == 2);
  CHECK(n[0] == "membrane.interrow_shear_hoop_relief = false has no effect unless membrane.interrow_bonds = \"latex\"");
  CHECK(n[1].find("membrane.interrow_shear_ratio = 0.3 has no effect unless membrane.interrow_bonds = \"latex\" and "
                  "membrane.interrow_shear_elastic = true") == 0);
  s.membrane.params.latex_interrow = true;  // latex, but the compressed shear spring is not elastic
  s.membrane.params.interrow_shear_elastic = false;
  n = inert_settings(s);
  REQUIRE(n.size() == 1);
  CHECK(n[0] == "membrane.interrow_shear_ratio = 0.3 has no effect unless membrane.interrow_shear_elastic = true");
  s.membrane.params.interrow_shear_elastic = true;  // now every key acts
  CHECK(inert_settings(s).empty());
  s.membrane.params.hoop_trigger = dem::membrane::MembraneParams::HoopTrigger::gap;
  s.membrane.params.hoop_force_fraction = 0.01;
  n = inert_settings(s);
  REQUIRE(n.size() == 1);
  CHECK(n[0] == "membrane.hoop_force_fraction = 0.01 has no effect unless membrane.hoop_trigger = \"force\"");
}
