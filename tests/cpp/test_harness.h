// A tiny in-house test harness: TC_TEST registers a test, TC_CHECK* record
// failures and go on, TC_REQUIRE* stop the current test. The runner prints
// one line per test and a closing "N passed, N failed[, N skipped]" line,
// and exits 0 when nothing failed (77, ctest's skip code, when every test
// was skipped).
#pragma once

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tc_test {

using TestFunction = void (*)();

struct Registrar {
  Registrar(const char* name, TestFunction function);
};

/// Thrown by TC_SKIP: the test is counted as skipped.
struct SkipTest {
  std::string reason;
};

/// Thrown by TC_REQUIRE*: the current test stops (its failure is recorded).
struct AbortTest {};

void record_failure(const char* file, int line, const std::string& what);
int run_all_tests(int argc, char** argv);

}  // namespace tc_test

#define TC_CONCAT_INNER(a, b) a##b
#define TC_CONCAT(a, b) TC_CONCAT_INNER(a, b)

#define TC_TEST(name)                                                        \
  static void name();                                                        \
  static const ::tc_test::Registrar TC_CONCAT(name, _registrar)(#name, &name); \
  static void name()

#define TC_CHECK(cond)                                                  \
  do {                                                                  \
    if (!(cond)) ::tc_test::record_failure(__FILE__, __LINE__, "CHECK(" #cond ") failed"); \
  } while (0)

#define TC_REQUIRE(cond)                                                  \
  do {                                                                    \
    if (!(cond)) {                                                        \
      ::tc_test::record_failure(__FILE__, __LINE__, "REQUIRE(" #cond ") failed"); \
      throw ::tc_test::AbortTest{};                                       \
    }                                                                     \
  } while (0)

/// |a - b| <= tol.
#define TC_CHECK_NEAR(a, b, tol)                                                    \
  do {                                                                              \
    const double tc_a_ = (a), tc_b_ = (b), tc_tol_ = (tol);                         \
    if (!(std::abs(tc_a_ - tc_b_) <= tc_tol_)) {                                    \
      std::ostringstream tc_msg_;                                                   \
      tc_msg_.precision(17);                                                        \
      tc_msg_ << "CHECK_NEAR(" #a ", " #b ") failed: " << tc_a_ << " vs " << tc_b_ \
              << " (diff " << std::abs(tc_a_ - tc_b_) << " > " << tc_tol_ << ")";   \
      ::tc_test::record_failure(__FILE__, __LINE__, tc_msg_.str());                 \
    }                                                                               \
  } while (0)

/// `value <= limit`, printing both.
#define TC_CHECK_LE(value, limit)                                                 \
  do {                                                                            \
    const double tc_v_ = (value), tc_l_ = (limit);                                \
    if (!(tc_v_ <= tc_l_)) {                                                      \
      std::ostringstream tc_msg_;                                                 \
      tc_msg_.precision(6);                                                       \
      tc_msg_ << "CHECK_LE(" #value ", " #limit ") failed: " << tc_v_ << " > " << tc_l_; \
      ::tc_test::record_failure(__FILE__, __LINE__, tc_msg_.str());               \
    }                                                                             \
  } while (0)

/// `expr` throws `Exception` whose what() contains `substring`.
#define TC_CHECK_THROWS(expr, Exception, substring)                                      \
  do {                                                                                   \
    bool tc_thrown_ = false;                                                             \
    try {                                                                                \
      (void)(expr);                                                                      \
    } catch (const Exception& tc_error_) {                                               \
      tc_thrown_ = true;                                                                 \
      const std::string tc_what_ = tc_error_.what();                                     \
      if (tc_what_.find(substring) == std::string::npos) {                               \
        ::tc_test::record_failure(__FILE__, __LINE__,                                    \
                                  std::string(#expr " threw \"") + tc_what_ +            \
                                      "\", expected it to contain \"" + (substring) + "\""); \
      }                                                                                  \
    } catch (const std::exception& tc_error_) {                                          \
      tc_thrown_ = true;                                                                 \
      ::tc_test::record_failure(__FILE__, __LINE__,                                      \
                                std::string(#expr " threw the wrong type: ") + tc_error_.what()); \
    }                                                                                    \
    if (!tc_thrown_) {                                                                   \
      ::tc_test::record_failure(__FILE__, __LINE__, #expr " did not throw " #Exception); \
    }                                                                                    \
  } while (0)

#define TC_SKIP(reason) throw ::tc_test::SkipTest{reason}
