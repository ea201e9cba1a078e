// The error of a frame that cannot be fitted (e.g. too few keypoints to place the body).
#pragma once

#include <stdexcept>

namespace tc {

class FitError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace tc
