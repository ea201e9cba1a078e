#include "solver/track_frame.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>

#include "costs/parameter_prior.h"
#include "solver/vertex_signatures.h"

namespace tc {
namespace {

void check_parameters(const FrankModel& model, const Eigen::VectorXd& x, const char* name) {
  if (x.size() != model.num_params()) {
    throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(model.num_params()) +
                                " parameters, got " + std::to_string(x.size()));
  }
  if (!x.allFinite()) throw std::invalid_argument(std::string(name) + ": non-finite parameter");
}

void check_input(const FrankModel& model, const TrackInput& in) {
  check_parameters(model, in.previous, "previous");
  if (in.before_previous) check_parameters(model, *in.before_previous, "before_previous");
  if (!(in.seconds_since_previous > 0) || !(in.seconds_before_previous > 0) ||
      !std::isfinite(in.seconds_since_previous) || !std::isfinite(in.seconds_before_previous)) {
    throw std::invalid_argument("seconds_since_previous, seconds_before_previous: must be finite and > 0");
  }
}

}  // namespace

std::vector<double> flow_sigmas_px(const FrankModel& model, const FlowObservations& flow, const TrackOptions& o,
                                   const Eigen::VectorXd& seen_at) {
  const int views = static_cast<int>(flow.cameras.size());
  std::vector<double> sigma(views, o.flow_sigma_px);
  if (!(o.flow_sigma_mm > 0.0) || flow.pairs.empty()) return sigma;
  std::vector<std::int32_t> ids;
  for (const FlowPair& p : flow.pairs) ids.push_back(p.point);
  std::vector<double> positions(3 * ids.size());
  model.evaluate(seen_at.data(), ids, positions.data(), nullptr);
  std::vector<std::vector<double>> depths(views);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const PinholeCamera& c = flow.cameras[flow.pairs[i].camera];
    const double z = c.rotation.row(2).dot(Eigen::Map<const Eigen::Vector3d>(positions.data() + 3 * i)) + c.translation.z();
    if (z > 0.0) depths[flow.pairs[i].camera].push_back(z);
  }
  for (int v = 0; v < views; ++v) {
    if (depths[v].empty()) continue;
    std::nth_element(depths[v].begin(), depths[v].begin() + depths[v].size() / 2, depths[v].end());
    const double metric_px = 0.5 * (flow.cameras[v].fx + flow.cameras[v].fy) * 1e-3 * o.flow_sigma_mm / depths[v][depths[v].size() / 2];
    sigma[v] = std::hypot(o.flow_sigma_px, metric_px);
  }
  return sigma;
}

std::vector<std::shared_ptr<FlowErrorFunction>> add_flow_terms(const std::shared_ptr<const FrankModel>& model,
                                                                const FlowObservations& flow, const TrackOptions& o,
                                                                const Eigen::VectorXd& seen_at, FrameTerms* terms) {
  std::vector<int> per_view(flow.cameras.size(), 0);
  for (const FlowPair& p : flow.pairs) {
    if (p.point < 0 || p.point >= model->num_unified()) {
      throw std::invalid_argument("flow.pairs: vertex " + std::to_string(p.point) + " is not a vertex of the mesh");
    }
    if (p.camera < 0 || p.camera >= static_cast<int>(per_view.size())) {
      throw std::invalid_argument("flow.pairs: camera " + std::to_string(p.camera) + " out of range");
    }
    ++per_view[p.camera];
  }
  const std::vector<std::uint64_t> signature = vertex_signatures(*model, model->num_unified());
  std::map<std::uint64_t, std::vector<FlowPair>> groups;
  const std::vector<double> sigma = flow_sigmas_px(*model, flow, o, seen_at);
  for (FlowPair p : flow.pairs) {
    p.weight = o.flow_points_per_view / (per_view[p.camera] * sigma[p.camera] * sigma[p.camera]);
    groups[signature[p.point]].push_back(p);
  }
  std::vector<std::shared_ptr<FlowErrorFunction>> costs;
  for (auto& kv : groups) {
    auto cost = std::make_shared<FlowErrorFunction>(model, flow.cameras, std::move(kv.second), o.flow_loss,
                                                    o.flow_loss_scale_sigmas * o.flow_sigma_px);
    terms->skinned.push_back({"flow_" + std::to_string(kv.first), cost});
    costs.push_back(cost);
  }
  return costs;
}

namespace {

/// Each joint angle, the translation and the expressions pulled to the constant-velocity
/// prediction from the two previous frames, with the per-second spreads turned per frame.
void add_acceleration_priors(const FrankModel& model, const TrackInput& in, const TrackOptions& o, FrameTerms* terms) {
  if (!in.before_previous) return;
  const double dt = in.seconds_since_previous;
  const double ratio = dt / in.seconds_before_previous;
  for (const ParameterBlock& b : model.blocks()) {
    const bool pose = b.name.size() > 5 && b.name.compare(b.name.size() - 5, 5, "_pose") == 0;
    const double per_second = pose ? o.acceleration_pose_sigma
                              : b.name == "translation" ? o.acceleration_translation_sigma
                              : b.name == "expression" ? o.acceleration_expression_sigma
                                                       : 0.0;
    if (!(per_second > 0.0)) continue;
    const double sigma = per_second * dt * dt;
    std::vector<ComponentPrior> components(static_cast<std::size_t>(b.size));
    for (int i = 0; i < b.size; ++i) {
      const double x1 = in.previous[b.offset + i], x0 = (*in.before_previous)[b.offset + i];
      components[i].target = x1 + (x1 - x0) * ratio;
      components[i].pull_weight = 1.0 / sigma;
    }
    terms->priors.push_back({"acceleration_" + b.name, b.name, std::make_shared<ParameterPriorErrorFunction>(components)});
  }
}

/// Mean flow distance per view at `params`.
std::vector<double> mean_flow_px(const std::vector<std::shared_ptr<FlowErrorFunction>>& costs, int views,
                                 const Eigen::VectorXd& params) {
  std::vector<double> sum(views, 0.0);
  std::vector<int> n(views, 0);
  for (const auto& cost : costs) {
    const std::vector<double> d = cost->distances(params.data());
    for (std::size_t i = 0; i < d.size(); ++i) {
      if (!std::isfinite(d[i])) continue;
      sum[cost->pairs()[i].camera] += d[i];
      ++n[cost->pairs()[i].camera];
    }
  }
  for (int v = 0; v < views; ++v) sum[v] = n[v] > 0 ? sum[v] / n[v] : std::nan("");
  return sum;
}

/// The flow terms' costs reported as one "flow" term.
void merge_flow_costs(FrameResult* result) {
  double total = 0.0;
  bool any = false;
  for (auto it = result->term_costs.begin(); it != result->term_costs.end();) {
    if (it->first.rfind("flow_", 0) == 0) {
      total += it->second;
      any = true;
      it = result->term_costs.erase(it);
    } else {
      ++it;
    }
  }
  if (any) result->term_costs["flow"] = total;
}

}  // namespace

FrameResult track_frame(const std::shared_ptr<const FrankModel>& model, const std::vector<FrankKeypointSet>& sets,
                        const TrackInput& input, const FrankFitOptions& fit, const TrackOptions& track,
                        const PointCloud* cloud, IcpReport* icp_report, FlowReport* flow_report) {
  check_track_options(track);
  check_input(*model, input);
  FrankFitOptions o = fit;
  o.warm_start = true;
  o.warm_start_hold_identity = input.hold_identity;
  FrameTerms extra;
  const auto flow = add_flow_terms(model, input.flow, track, input.previous, &extra);
  add_acceleration_priors(*model, input, track, &extra);
  const int views = static_cast<int>(input.flow.cameras.size());
  if (flow_report != nullptr) {
    *flow_report = FlowReport{};
    flow_report->pairs.assign(views, 0);
    for (const FlowPair& p : input.flow.pairs) ++flow_report->pairs[p.camera];
    flow_report->start_px = mean_flow_px(flow, views, input.previous);
  }
  FrameResult result = cloud != nullptr ? fit_frank_icp(model, sets, input.previous, o, *cloud, icp_report, extra)
                                        : fit_frank(model, sets, input.previous, o, extra);
  if (flow_report != nullptr) flow_report->final_px = mean_flow_px(flow, views, result.params);
  merge_flow_costs(&result);
  return result;
}

}  // namespace tc
