// The sparse Cholesky the solvers use (docs/solver.md): CXSparse's single-threaded one where this
// Ceres has it (CHOLMOD's OpenMP threads cost more than they gain on these small systems), then
// Eigen's, whichever is compiled in.
#pragma once

#include <ceres/types.h>

namespace tc {

ceres::SparseLinearAlgebraLibraryType sparse_library();

}  // namespace tc
