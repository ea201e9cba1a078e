// Refusing an option value with a message that names the option, its expected range and the
// value given ("FitOptions.x: expected a finite number > 0, got -1"): the checks every options
// struct's check_*_options share.
#pragma once

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tc {

class OptionCheck {
 public:
  /// `owner`: the options class as Python sees it (FitOptions, IcpOptions, TrackOptions, ...).
  explicit OptionCheck(const char* owner) : owner_(owner) {}

  static std::string text(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
  }

  [[noreturn]] void refuse(const char* name, const std::string& range, const std::string& value) const {
    throw std::invalid_argument(std::string(owner_) + "." + name + ": expected " + range + ", got " + value);
  }

  void positive(double v, const char* name) const {
    if (!(v > 0) || !std::isfinite(v)) refuse(name, "a finite number > 0", text(v));
  }

  void non_negative(double v, const char* name) const {
    if (!(v >= 0) || !std::isfinite(v)) refuse(name, "a finite number >= 0", text(v));
  }

 private:
  const char* owner_;
};

}  // namespace tc
