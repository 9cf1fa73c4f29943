// A deliberate data race, built only in the ThreadSanitizer build (HIL_SANITIZE_THREAD): tsan_probe_test
// expects TSan to report it, so a TSan stage whose suppressions (tests/tsan.supp) or flags hide races in the
// project's code fails instead of passing silently.
#include <cstdio>
#include <thread>

int shared_counter = 0;  // written by two threads without synchronisation: the race

int main() {
  std::thread a([] {
    for (int i = 0; i < 100000; ++i) ++shared_counter;
  });
  std::thread b([] {
    for (int i = 0; i < 100000; ++i) ++shared_counter;
  });
  a.join();
  b.join();
  std::printf("%d\n", shared_counter);
  return 0;
}
