// Fuzz target: the geometry TOML loader (tau::kin::parse_geometry). Any text gives either
// GeometryError "SOURCE:LINE: reason" / "SOURCE: reason" or a geometry; then that geometry
// passes validate(), and to_toml() of it parses back to the same geometry (same hash, same
// name): nothing read was silently dropped or changed on the way.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_input.hpp"
#include "loader_check.hpp"
#include "tau/kin/geometry.hpp"

namespace {
constexpr std::string_view kSource = "fuzz.toml";
}  // namespace

// NOLINTNEXTLINE(readability-identifier-naming): the name libFuzzer calls
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  tau::kin::Geometry g;
  try {
    g = tau::kin::parse_geometry(text, std::string(kSource));
  } catch (const tau::kin::GeometryError& e) {
    TAU_FUZZ_CHECK(tau::fuzz::names_source(e.what(), kSource, false),
                   "GeometryError names the source");
    return 0;
  }
  try {
    tau::kin::validate(g);
  } catch (const tau::kin::GeometryError&) {
    TAU_FUZZ_CHECK(false, "a loaded geometry passes validate()");
  }
  const std::string again_text = tau::kin::to_toml(g);
  tau::kin::Geometry again;
  try {
    again = tau::kin::parse_geometry(again_text, "round trip");
  } catch (const tau::kin::GeometryError& e) {
    std::fprintf(stderr, "round trip: %s\n", e.what());
    TAU_FUZZ_CHECK(false, "to_toml() of a loaded geometry loads again");
  }
  TAU_FUZZ_CHECK(
      tau::kin::geometry_hash(again) == tau::kin::geometry_hash(g) && again.name == g.name,
      "to_toml() round trip gives the same geometry");
  return 0;
}
