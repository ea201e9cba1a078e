#include "solver/model_fit.h"

#include <stdexcept>

#include "solver/adam_fit.h"
#include "solver/frank_fit.h"

namespace tc {

FrameResult fit_model(const std::shared_ptr<const FitModel>& model, const std::vector<KeypointSet>& sets,
                      const Eigen::VectorXd& initial, const FrankFitOptions& options, const PointCloud* cloud,
                      IcpReport* report) {
  if (auto frank = std::dynamic_pointer_cast<const FrankModel>(model)) {
    return cloud ? fit_frank_icp(frank, sets, initial, options, *cloud, report) : fit_frank(frank, sets, initial, options);
  }
  if (auto adam = std::dynamic_pointer_cast<const AdamModel>(model)) {
    return cloud ? fit_adam_icp(adam, sets, initial, options, *cloud, report) : fit_adam(adam, sets, initial, options);
  }
  throw std::invalid_argument("model: neither Frank nor Adam");
}

}  // namespace tc
