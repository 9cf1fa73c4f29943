// Replays every file of the fuzz corpus (tests/actuator_gw/fuzz/corpus, or the directories given as
// arguments) through the fuzz target's entry point, so that the properties of can_codec_fuzz.cpp are
// checked in every ctest run with the normal compiler. A violated property aborts with a message.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size);

int main(int argc, char** argv) {
  std::vector<std::filesystem::path> dirs;
  for (int i = 1; i < argc; ++i) dirs.emplace_back(argv[i]);
  if (dirs.empty()) {
    const char* src = std::getenv("HIL_SOURCE_DIR");
    dirs.emplace_back(std::filesystem::path(src ? src : ".") / "tests/actuator_gw/fuzz/corpus");
  }
  std::size_t count = 0;
  for (const auto& dir : dirs) {
    if (!std::filesystem::is_directory(dir)) {
      std::fprintf(stderr, "corpus directory %s not found (pass it as argument or set HIL_SOURCE_DIR)\n",
                   dir.c_str());
      return 2;
    }
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      if (!entry.is_regular_file()) continue;
      std::ifstream in(entry.path(), std::ios::binary);
      const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
      ++count;
    }
  }
  std::printf("replayed %zu corpus inputs without a violated property\n", count);
  return count > 0 ? 0 : 1;
}
