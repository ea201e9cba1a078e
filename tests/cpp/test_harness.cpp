#include "test_harness.h"

#include <chrono>
#include <cstring>
#include <exception>
#include <iostream>
#include <vector>

namespace tc_test {
namespace {

struct TestCase {
  const char* name;
  TestFunction function;
};

std::vector<TestCase>& registry() {
  static std::vector<TestCase> tests;
  return tests;
}

int g_failures_in_test = 0;

}  // namespace

Registrar::Registrar(const char* name, TestFunction function) {
  registry().push_back({name, function});
}

void record_failure(const char* file, int line, const std::string& what) {
  ++g_failures_in_test;
  std::cout << "    " << file << ":" << line << ": " << what << "\n";
}

int run_all_tests(int argc, char** argv) {
  const char* filter = argc > 1 ? argv[1] : nullptr;
  int passed = 0, failed = 0, skipped = 0;
  for (const TestCase& test : registry()) {
    if (filter != nullptr && std::strstr(test.name, filter) == nullptr) continue;
    g_failures_in_test = 0;
    std::string note;
    bool skip = false;
    const auto start = std::chrono::steady_clock::now();
    try {
      test.function();
    } catch (const SkipTest& s) {
      skip = true;
      note = s.reason;
    } catch (const AbortTest&) {
      // failure already recorded
    } catch (const std::exception& e) {
      record_failure(test.name, 0, std::string("uncaught exception: ") + e.what());
    } catch (...) {
      record_failure(test.name, 0, "uncaught non-standard exception");
    }
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    const char* status = skip ? "SKIP" : (g_failures_in_test == 0 ? "PASS" : "FAIL");
    std::cout << "[ " << status << " ] " << test.name << " (" << ms << " ms)";
    if (!note.empty()) std::cout << ": " << note;
    std::cout << std::endl;
    if (skip) {
      ++skipped;
    } else if (g_failures_in_test == 0) {
      ++passed;
    } else {
      ++failed;
    }
  }
  std::cout << passed << " passed, " << failed << " failed";
  if (skipped > 0) std::cout << ", " << skipped << " skipped";
  std::cout << std::endl;
  if (failed > 0) return 1;
  if (passed == 0 && skipped > 0) return 77;
  return 0;
}

}  // namespace tc_test

int main(int argc, char** argv) { return tc_test::run_all_tests(argc, argv); }
