#include "check.h"

#include <cstring>

namespace check {

namespace {
int failures_in_case = 0;
}

std::vector<Case>& registry() {
  static std::vector<Case> cases;
  return cases;
}

void fail(const char* file, int line, const std::string& message) {
  ++failures_in_case;
  std::printf("  %s:%d: %s\n", file, line, message.c_str());
}

int runAllTests(const char* filter) {
  int failed = 0;
  int ran = 0;
  for (const Case& test : registry()) {
    if (filter != nullptr && std::strstr(test.name, filter) == nullptr) continue;
    failures_in_case = 0;
    test.body();
    ++ran;
    if (failures_in_case > 0) {
      ++failed;
      std::printf("FAIL %s\n", test.name);
    } else {
      std::printf("ok   %s\n", test.name);
    }
  }
  std::printf("%d of %d tests passed\n", ran - failed, ran);
  return failed == 0 && ran > 0 ? 0 : 1;
}

}  // namespace check
