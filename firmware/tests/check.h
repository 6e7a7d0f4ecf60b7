// A tiny self-contained test runner: TEST(name) registers a case, CHECK/CHECK_EQ record
// failures with file and line, runAllTests() runs every case and reports.
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

namespace check {

struct Case {
  const char* name;
  std::function<void()> body;
};

std::vector<Case>& registry();
void fail(const char* file, int line, const std::string& message);
int runAllTests(const char* filter);

struct Registrar {
  Registrar(const char* name, std::function<void()> body) {
    registry().push_back(Case{name, std::move(body)});
  }
};

// Small integer types print as numbers, everything else as itself.
template <typename T>
const T& printable(const T& value) { return value; }
inline int printable(std::uint8_t value) { return value; }
inline int printable(std::int8_t value) { return value; }
inline int printable(char value) { return value; }
inline unsigned printable(std::uint16_t value) { return value; }

template <typename A, typename B>
void checkEqual(const A& actual, const B& expected, const char* actual_text,
                const char* expected_text, const char* file, int line) {
  if (!(actual == expected)) {
    std::ostringstream message;
    message << actual_text << " == " << expected_text << " failed: got " << printable(actual)
            << ", expected " << printable(expected);
    fail(file, line, message.str());
  }
}

}  // namespace check

#define CHECK_CONCAT_INNER(a, b) a##b
#define CHECK_CONCAT(a, b) CHECK_CONCAT_INNER(a, b)
#define TEST(name)                                                              \
  static void name();                                                           \
  static const check::Registrar CHECK_CONCAT(registrar_, name)(#name, &name);   \
  static void name()
#define CHECK(condition) \
  do {                                                                 \
    if (!(condition)) check::fail(__FILE__, __LINE__, "CHECK(" #condition ") failed"); \
  } while (0)
#define CHECK_EQ(actual, expected) \
  check::checkEqual((actual), (expected), #actual, #expected, __FILE__, __LINE__)
