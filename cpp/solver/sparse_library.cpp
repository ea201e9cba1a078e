#include "solver/sparse_library.h"

#include <ceres/types.h>
#include <ceres/version.h>

namespace tc {

ceres::SparseLinearAlgebraLibraryType sparse_library() {
  for (const ceres::SparseLinearAlgebraLibraryType t : {
#if CERES_VERSION_MAJOR == 2 && CERES_VERSION_MINOR < 2
           ceres::CX_SPARSE,
#endif
           ceres::EIGEN_SPARSE, ceres::SUITE_SPARSE}) {
    if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(t)) return t;
  }
  return ceres::SUITE_SPARSE;  // none compiled in: Ceres names the problem when it solves
}

}  // namespace tc
