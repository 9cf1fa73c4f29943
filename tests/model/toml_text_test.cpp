// The TOML pre-scan (model/toml_text.hpp) that keeps non-ASCII code points outside strings and comments away
// from toml++ 3.3.0, which reaches __builtin_unreachable() on some of them (found by the building fuzz target).
#include <gtest/gtest.h>

#include "model/building.hpp"
#include "model/toml_text.hpp"

namespace {
using hil::model::find_non_ascii_outside_strings;

TEST(TomlText, NonAsciiInStringsAndCommentsIsAccepted) {
  const char* valid[] = {
      "# Stahl S355, E = 210 GPa, \xce\xbd = 0.3\na = 1\n",
      "name = \"Tr\xc3\xa4ger \\\" \xc6\xa1\"\n",
      "name = 'Tr\xc3\xa4ger \xc6\xa1'\n",
      "text = \"\"\"line one\n\xc6\xa1 line two \"\" still inside\"\"\"\nb = 2\n",
      "text = '''\n\xc6\xa1 ''' # after \xc6\xa1\n",
      "text = \"\"\"ends with quotes\"\"\"\"\"\nb = 2\n",
      "\"quoted \xc6\xa1 key\" = 3\n",
      "a.\"\xc6\xa1\".b = 1\n[t.\"\xc6\xa1\"]\nx = [\"\xc6\xa1\",\n  '\xc6\xa1', # \xc6\xa1\n]\ny = {k = \"\xc6\xa1\"}\n",
      "text = \"\"\"line-ending backslash \\\n  x \xc6\xa1\"\"\"\n",
  };
  for (const char* t : valid) {
    EXPECT_FALSE(find_non_ascii_outside_strings(t).has_value()) << t;
    EXPECT_NO_THROW(hil::model::parse_toml(t, "<test>")) << t;
  }
}

TEST(TomlText, NonAsciiOutsideStringsIsRejectedWithLineAndColumn) {
  // The fuzzer's crashing input: a bare key made of U+01A1 and brackets.
  auto p = find_non_ascii_outside_strings("d\xc6\xa1M]]]M]]");
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->line, 1);
  EXPECT_EQ(p->column, 2);
  p = find_non_ascii_outside_strings("a = \"x\" # ok \xc6\xa1\nb = [1, \xc6\xa1]\n");
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->line, 2);
  EXPECT_EQ(p->column, 9);
  // A quote glued to a value is not a string: toml++ reads through it to find the value's end.
  p = find_non_ascii_outside_strings("x = 2.1e--\"\xce\xa3\"\n");
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->column, 12);
  // Inside a multi-line basic string: right after a backslash, and first after a line-ending backslash
  // (both valid TOML in the second case, but toml++ 3.3.0 reaches __builtin_unreachable there).
  p = find_non_ascii_outside_strings("t = \"\"\"\\\xc6\xa1\"\"\"\n");
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->column, 9);
  p = find_non_ascii_outside_strings("t = \"\"\"x \\\n\n   \xc6\xa1\"\"\"\n");
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->line, 3);
  EXPECT_EQ(p->column, 4);
  // After a multi-line string closes, the scan is back outside strings.
  p = find_non_ascii_outside_strings("t = '''a\nb'''\n\xe3\x80\x81 = 1\n");
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->line, 3);
  EXPECT_EQ(p->column, 1);
}

TEST(TomlText, BuildingParserReportsTheScanError) {
  try {
    hil::model::parse_building_string("[[node]]\nid = 1\nx\xc6\xa1 = 2\n", "tower.toml");
    FAIL() << "expected a BuildingError";
  } catch (const hil::model::BuildingError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("tower.toml:3"), std::string::npos) << what;
    EXPECT_NE(what.find("column 2"), std::string::npos) << what;
    EXPECT_NE(what.find("non-ASCII"), std::string::npos) << what;
    EXPECT_EQ(e.line(), 3);
  }
}

TEST(TomlText, MissingBuildingFileNamesThePath) {
  try {
    hil::model::parse_building_file("/nonexistent/tower.toml");
    FAIL() << "expected a BuildingError";
  } catch (const hil::model::BuildingError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/tower.toml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("cannot read"), std::string::npos) << e.what();
  }
}

}  // namespace
