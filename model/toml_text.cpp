#include "model/toml_text.hpp"

namespace hil::model {

std::optional<TomlTextProblem> find_non_ascii_outside_strings(std::string_view s) {
  enum class State { kNormal, kComment, kBasic, kLiteral, kMultiBasic, kMultiLiteral };
  State st = State::kNormal;
  int line = 1;
  size_t line_start = 0;
  const auto starts = [&](size_t i, std::string_view what) { return s.substr(i, what.size()) == what; };
  // A quote opens a string only where TOML allows one: at the start of a line (a key) or after = [ { , .
  // A quote glued to another token (1.5e"...) is not a string to toml++, which reads on through the bytes
  // after it looking for the end of the value: those must be checked as outside a string.
  char prev = '\n';  // the last character outside strings that is not a space or a tab
  for (size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (c == '\n') {
      ++line;
      line_start = i + 1;
      // A newline ends a comment, and a single-line string (toml++ reports the unterminated string).
      if (st == State::kComment || st == State::kBasic || st == State::kLiteral) st = State::kNormal;
      if (st == State::kNormal) prev = '\n';
      continue;
    }
    switch (st) {
      case State::kNormal:
        if (static_cast<unsigned char>(c) >= 0x80)
          return TomlTextProblem{line, static_cast<int>(i - line_start) + 1,
                                 "non-ASCII character outside a string or a comment (TOML allows it only there)"};
        if (c == ' ' || c == '\t') break;
        if ((c == '"' || c == '\'') && std::string_view("\n=[{,.").find(prev) == std::string_view::npos) {
          prev = c;  // not a string: keep scanning as outside one
          break;
        }
        prev = c;
        if (c == '#') {
          st = State::kComment;
        } else if (starts(i, "\"\"\"")) {
          st = State::kMultiBasic;
          i += 2;
        } else if (starts(i, "'''")) {
          st = State::kMultiLiteral;
          i += 2;
        } else if (c == '"') {
          st = State::kBasic;
        } else if (c == '\'') {
          st = State::kLiteral;
        }
        break;
      case State::kComment:
        break;
      case State::kBasic:
        if (c == '\\' && i + 1 < s.size() && s[i + 1] != '\n') ++i;
        else if (c == '"') st = State::kNormal;
        break;
      case State::kLiteral:
        if (c == '\'') st = State::kNormal;
        break;
      case State::kMultiBasic:
      case State::kMultiLiteral: {
        const char q = st == State::kMultiBasic ? '"' : '\'';
        if (q == '"' && c == '\\' && i + 1 < s.size()) {
          // toml++ asks is_whitespace() of the character after the backslash and, after a line-ending
          // backslash, of the first character after the skipped whitespace: both must be ASCII.
          if (static_cast<unsigned char>(s[i + 1]) >= 0x80)
            return TomlTextProblem{line, static_cast<int>(i + 1 - line_start) + 1,
                                   "non-ASCII character right after a backslash in a multi-line string"};
          if (s[i + 1] == ' ' || s[i + 1] == '\t' || s[i + 1] == '\r' || s[i + 1] == '\n') {
            size_t j = i + 1;
            for (; j < s.size() && (s[j] == ' ' || s[j] == '\t' || s[j] == '\r' || s[j] == '\n'); ++j) {
              if (s[j] == '\n') {
                ++line;
                line_start = j + 1;
              }
            }
            if (j < s.size() && static_cast<unsigned char>(s[j]) >= 0x80)
              return TomlTextProblem{line, static_cast<int>(j - line_start) + 1,
                                     "non-ASCII character first after a line-ending backslash (toml++ 3.3.0 "
                                     "cannot parse it there; start the line with an ASCII character)"};
            i = j - 1;
          } else {
            ++i;  // the escaped character
          }
        } else if (c == q && i + 2 < s.size() && s[i + 1] == q && s[i + 2] == q) {
          // The closing delimiter, with up to two more quotes that belong to the content.
          size_t j = i;
          while (j < s.size() && s[j] == q && j - i < 5) ++j;
          i = j - 1;
          st = State::kNormal;
        }
        break;
      }
    }
  }
  return std::nullopt;
}

toml::table parse_toml(std::string_view text, const std::string& origin) {
  if (const auto p = find_non_ascii_outside_strings(text))
    throw TomlSyntaxError(p->line, "column " + std::to_string(p->column) + ": " + p->what);
  try {
    return toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    throw TomlSyntaxError(static_cast<int>(e.source().begin.line), std::string(e.description()));
  }
}

}  // namespace hil::model
