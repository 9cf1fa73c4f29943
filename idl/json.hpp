#pragma once
// The JSON the executables print (summaries, --json last lines, bench results): built with nlohmann-json,
// never by string concatenation. hil::Json keeps the keys in the order they are set (ordered_json) and
// hil::json::dump() prints them compact ({"a":1,"b":2}), as before.
//
// Numbers: nlohmann prints a double as the shortest text that reads back to the same double (NaN and
// infinities as null, which a printf "%g" would have printed as the invalid nan/inf). Where an output had a
// fixed number of decimals or significant digits on purpose (a bench's milliseconds, a summary's "%.6g"),
// rounded() and significant() give the double that text denoted, so the value a consumer parses stays the
// one it was (the text may lose trailing zeros: 12.5000 is now 12.5). Consumers parse the line as JSON.
//
// Header-only: a target including it links hil_idl_headers and nlohmann_json::nlohmann_json.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <nlohmann/json.hpp>

namespace hil {

using Json = nlohmann::ordered_json;

namespace json {

// v as "%.{decimals}f" printed it, as a double (NaN and infinities unchanged: dump() prints them as null).
inline double rounded(double v, int decimals) {
  if (!std::isfinite(v)) return v;
  char b[512];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return std::strtod(b, nullptr);
}

// j as one compact line; a string that is not valid UTF-8 (a name from a MAT file) has its bad bytes
// replaced (U+FFFD) instead of throwing.
inline std::string dump(const Json& j) { return j.dump(-1, ' ', false, Json::error_handler_t::replace); }

// v as "%.{digits}g" printed it (std::ostream's default is 6 digits), as a double.
inline double significant(double v, int digits) {
  if (!std::isfinite(v)) return v;
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return std::strtod(b, nullptr);
}

}  // namespace json
}  // namespace hil
