// The pinhole camera dict the bindings take (cameras/pinhole.py makes it from a Camera):
// {R (3, 3), t (3,), fx, fy, cx, cy, skew (optional, 0), width, height}, world -> camera
// x = R p + t, pixels of the ideal (undistorted) full-resolution image. Errors name `where`.
#pragma once

#include <pybind11/pybind11.h>

#include <string>

#include "render/pinhole_camera.h"

namespace tc::bindings {

PinholeView pinhole_view(pybind11::handle camera, const std::string& where = "camera");

}  // namespace tc::bindings
