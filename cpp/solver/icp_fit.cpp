#include "solver/icp_fit.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <stdexcept>
#include <unordered_map>

#include "pointcloud/kd_tree.h"
#include "solver/hand_sides.h"
#include "solver/keypoint_plausibility.h"
#include "solver/result_check.h"
#include "solver/start_check.h"
#include "solver/vertex_signatures.h"

namespace tc {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// Area-weighted vertex normals of the first `n` unified vertices.
RowMatrixX3d vertex_normals(const RowMatrixX3d& v, const RowMatrixX3i& faces, int n) {
  RowMatrixX3d normals = RowMatrixX3d::Zero(v.rows(), 3);
  for (int f = 0; f < faces.rows(); ++f) {
    const int a = faces(f, 0), b = faces(f, 1), c = faces(f, 2);
    const Eigen::Vector3d cross = (v.row(b) - v.row(a)).transpose().cross((v.row(c) - v.row(a)).transpose());
    normals.row(a) += cross.transpose();
    normals.row(b) += cross.transpose();
    normals.row(c) += cross.transpose();
  }
  for (int i = 0; i < n; ++i) {
    const double len = normals.row(i).norm();
    if (len > 0) normals.row(i) /= len;
  }
  return normals;
}

/// The part each unified vertex mostly comes from (its largest blend weight).
std::vector<int> dominant_part(const FrankModel& m) {
  std::vector<int> part(m.num_unified(), 0);
  for (int u = 0; u < m.num_unified(); ++u) {
    double best = -1.0;
    for (int k = m.blend_indptr[u]; k < m.blend_indptr[u + 1]; ++k) {
      if (m.blend_weights[k] <= best) continue;
      best = m.blend_weights[k];
      int p = 0;
      while (p + 1 < FrankModel::kNumParts && m.blend_sources[k] >= m.source_offset(p + 1)) ++p;
      part[u] = p;
    }
  }
  return part;
}

/// One point per voxel of side `voxel`: the one nearest the voxel's centre. Chosen voxel by
/// voxel, so the person's points are the same whatever else the cloud holds (floor, clutter),
/// which an even stride over the whole cloud does not give.
std::vector<int> voxel_representatives(const RowMatrixX3d& points, double voxel) {
  std::unordered_map<std::uint64_t, std::pair<int, double>> best;
  best.reserve(static_cast<std::size_t>(points.rows() / 4 + 1));
  for (int i = 0; i < points.rows(); ++i) {
    std::uint64_t key = 0;
    double d2 = 0.0;
    for (int c = 0; c < 3; ++c) {
      const double q = points(i, c) / voxel;
      const double cell = std::floor(q);
      d2 += (q - cell - 0.5) * (q - cell - 0.5);
      key = key * 2097152u + static_cast<std::uint64_t>(static_cast<std::int64_t>(cell) + 1048576) % 2097152u;
    }
    auto it = best.find(key);
    if (it == best.end()) {
      best.emplace(key, std::make_pair(i, d2));
    } else if (d2 < it->second.second) {
      it->second = std::make_pair(i, d2);
    }
  }
  std::vector<int> out;
  out.reserve(best.size());
  for (const auto& kv : best) out.push_back(kv.second.first);
  std::sort(out.begin(), out.end());
  return out;
}

/// The frame's usable keypoints (rows, metres): the cloud is cropped to a box around them.
RowMatrixX3d usable_keypoints(const std::vector<FrankKeypointSet>& sets) {
  std::vector<double> kp;
  for (const FrankKeypointSet& s : sets) {
    for (int k = 0; k < s.targets.rows(); ++k) {
      if (k < s.confidences.size() && s.confidences[k] > 0 && s.targets.row(k).allFinite()) {
        for (int c = 0; c < 3; ++c) kp.push_back(s.targets(k, c));
      }
    }
  }
  return Eigen::Map<const RowMatrixX3d>(kp.data(), static_cast<Eigen::Index>(kp.size() / 3), 3);
}

/// Frank's ICP problem: the keypoint fit's cold final stage (every block the keypoints free, the
/// identities too: the surface tells girth), less what ICP holds, run for lm_iterations.
FrankProblem icp_problem(const std::shared_ptr<const FrankModel>& model, const std::vector<FrankKeypointSet>& sets,
                         const Eigen::VectorXd& initial, const FrankFitOptions& options) {
  FrankFitOptions cold = options;
  cold.warm_start = false;
  FrankProblem problem = build_frank_problem(model, sets, cold);
  as_icp_problem(options.icp, BodyBlocks{{"translation", "body_pose", "body_identity"}}, &problem);
  // Tracking with a cloud: the ICP stage keeps the warm start's pull to the previous frame.
  if (options.warm_start) add_temporal_priors(*model, initial, options, &problem.terms);
  return problem;
}

/// What the searches share: the cloud, its tree and normals, and per skin vertex its part and signature.
struct IcpScene {
  const FitModel& model;
  const IcpOptions& icp;
  const PointCloud& cloud;
  const KdTree& tree;
  CloudNormals& normals;
  bool oriented = false;
  int skin = 0;
  int threads = 1;
  double cos_max = 0.0;
  std::vector<int> part;
  std::vector<std::uint64_t> signature;
  std::vector<int> reverse_pool;  // cloud points that may pair towards the model (one per voxel)
};

/// The posed mesh and its skin normals at `params`.
struct PosedMesh {
  RowMatrixX3d vertices, normals;
};

PosedMesh pose_mesh(const IcpScene& scene, const Eigen::VectorXd& params) {
  PosedMesh m;
  m.vertices.resize(scene.model.num_mesh_vertices(), 3);
  std::vector<std::int32_t> all_ids(scene.model.num_mesh_vertices());
  for (int i = 0; i < scene.model.num_mesh_vertices(); ++i) all_ids[i] = i;
  scene.model.evaluate(params.data(), all_ids, m.vertices.data(), nullptr);
  m.normals = vertex_normals(m.vertices, scene.model.mesh_faces(), scene.skin);
  return m;
}

/// Skin vertices of weighted parts that face some sensor (all, without sensors), thinned by an
/// even stride to max_model_points. The eyeballs, teeth and tongue never face a sensor unseen.
std::vector<std::int32_t> visible_candidates(const IcpScene& scene, const PosedMesh& mesh) {
  std::vector<std::int32_t> candidates;
  for (int i = 0; i < scene.skin; ++i) {
    if (scene.icp.part_weights[scene.part[i]] == 0.0) continue;
    bool sees = scene.cloud.sensor_centres.empty();
    for (const Eigen::Vector3d& c : scene.cloud.sensor_centres) {
      if (mesh.normals.row(i).dot(c.transpose() - mesh.vertices.row(i)) > 0) {
        sees = true;
        break;
      }
    }
    if (sees) candidates.push_back(i);
  }
  if (static_cast<int>(candidates.size()) > scene.icp.max_model_points) {
    std::vector<std::int32_t> kept;
    const double stride = static_cast<double>(candidates.size()) / scene.icp.max_model_points;
    for (int k = 0; k < scene.icp.max_model_points; ++k) kept.push_back(candidates[static_cast<std::size_t>(k * stride)]);
    candidates.swap(kept);
  }
  return candidates;
}

/// One search's pairs, by vertex signature (one point-to-plane term each).
struct SearchPairs {
  std::map<std::uint64_t, std::vector<PlanePair>> by_signature;
  int kept = 0, reverse = 0;
};

/// A cloud point's normal agrees with the model's, and it is not on a boundary.
bool acceptable(IcpScene& scene, int y, const Eigen::Vector3d& model_normal) {
  if (scene.icp.reject_boundary && scene.normals.on_boundary(y)) return false;
  const double c = model_normal.dot(scene.normals.normal(y));
  return (scene.oriented ? c : std::abs(c)) >= scene.cos_max;
}

double pair_weight(const IcpScene& scene, int vertex) {
  return scene.icp.part_weights[scene.part[vertex]] / (scene.icp.sigma_m * scene.icp.sigma_m);
}

/// Model -> cloud: each candidate to its nearest cloud point within `threshold`.
void add_forward_pairs(IcpScene& scene, const PosedMesh& mesh, const std::vector<std::int32_t>& candidates,
                       double threshold, SearchPairs* out) {
  RowMatrixX3d queries(candidates.size(), 3);
  for (std::size_t k = 0; k < candidates.size(); ++k) queries.row(k) = mesh.vertices.row(candidates[k]);
  std::vector<int> nn;
  std::vector<double> d2;
  scene.tree.knn(queries.data(), static_cast<int>(candidates.size()), 1, &nn, &d2, scene.threads);
  std::vector<int> near;
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    if (nn[k] >= 0 && d2[k] <= threshold * threshold) near.push_back(nn[k]);
  }
  scene.normals.prepare(near, scene.threads);
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const int y = nn[k];
    if (y < 0 || d2[k] > threshold * threshold) continue;
    if (!acceptable(scene, y, mesh.normals.row(candidates[k]).transpose())) continue;
    out->by_signature[scene.signature[candidates[k]]].push_back(
        PlanePair{candidates[k], scene.cloud.points.row(y).transpose(), scene.normals.normal(y), pair_weight(scene, candidates[k])});
    ++out->kept;
  }
}

/// Cloud -> model: one cloud point per voxel, each to its nearest weighted skin vertex that faces
/// the sensor which saw it. All are matched; only the pairs that pass are thinned (an even stride)
/// to reverse_points, so points far from the person never change which person points pair.
void add_reverse_pairs(IcpScene& scene, const PosedMesh& mesh, double threshold, SearchPairs* out) {
  std::vector<std::int32_t> allowed;
  for (int i = 0; i < scene.skin; ++i) {
    if (scene.icp.part_weights[scene.part[i]] > 0.0) allowed.push_back(i);
  }
  RowMatrixX3d model_points(allowed.size(), 3);
  for (std::size_t k = 0; k < allowed.size(); ++k) model_points.row(k) = mesh.vertices.row(allowed[k]);
  const KdTree model_tree(model_points);
  if (scene.reverse_pool.empty()) scene.reverse_pool = voxel_representatives(scene.cloud.points, scene.icp.reverse_voxel_m);
  // Only pool points within the threshold of the mesh's box can pair (1 mm more for rounding).
  const Eigen::RowVector3d lo = model_points.colwise().minCoeff().array() - (threshold + 1e-3);
  const Eigen::RowVector3d hi = model_points.colwise().maxCoeff().array() + (threshold + 1e-3);
  std::vector<int> pool;
  for (int y : scene.reverse_pool) {
    const Eigen::RowVector3d p = scene.cloud.points.row(y);
    if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all()) pool.push_back(y);
  }
  const int m = static_cast<int>(pool.size());
  RowMatrixX3d picks(m, 3);
  for (int k = 0; k < m; ++k) picks.row(k) = scene.cloud.points.row(pool[k]);
  std::vector<int> vn;
  std::vector<double> vd2;
  model_tree.knn(picks.data(), m, 1, &vn, &vd2, scene.threads);
  std::vector<int> near;
  for (int k = 0; k < m; ++k) {
    if (vn[k] >= 0 && vd2[k] <= threshold * threshold) near.push_back(pool[k]);
  }
  scene.normals.prepare(near, scene.threads);
  std::vector<std::pair<int, int>> passed;  // (cloud point, skin vertex)
  for (int k = 0; k < m; ++k) {
    if (vn[k] < 0 || vd2[k] > threshold * threshold) continue;
    const int y = pool[k];
    const int v = allowed[vn[k]];
    if (!acceptable(scene, y, mesh.normals.row(v).transpose())) continue;
    if (const Eigen::Vector3d* centre = scene.cloud.centre_of(y)) {
      if (mesh.normals.row(v).dot(*centre - mesh.vertices.row(v).transpose()) <= 0) continue;  // faces away
    }
    passed.emplace_back(y, v);
  }
  const std::size_t n = std::min(passed.size(), static_cast<std::size_t>(scene.icp.reverse_points));
  const double stride = n == 0 ? 1.0 : static_cast<double>(passed.size()) / static_cast<double>(n);
  for (std::size_t k = 0; k < n; ++k) {
    const auto [y, v] = passed[static_cast<std::size_t>(static_cast<double>(k) * stride)];
    out->by_signature[scene.signature[v]].push_back(
        PlanePair{v, scene.cloud.points.row(y).transpose(), scene.normals.normal(y), pair_weight(scene, v)});
    ++out->kept;
    ++out->reverse;
  }
}

/// One robust point-to-plane term per vertex signature.
std::vector<std::shared_ptr<PointToPlaneErrorFunction>> plane_terms(const std::shared_ptr<const SkinnedPoints>& model,
                                                                    const IcpOptions& icp, SearchPairs* pairs,
                                                                    FrameTerms* terms) {
  std::vector<std::shared_ptr<PointToPlaneErrorFunction>> costs;
  for (auto& kv : pairs->by_signature) {
    auto cost = std::make_shared<PointToPlaneErrorFunction>(model, std::move(kv.second), icp.loss,
                                                            icp.loss_scale_sigmas * icp.sigma_m);
    terms->skinned.push_back({"icp_" + std::to_string(kv.first), cost});
    costs.push_back(cost);
  }
  return costs;
}

/// The keypoint fit the searches start from; `sets` get their hands' sides settled once, for the
/// keypoint fit and the ICP stages alike.
FrameResult keypoint_fit(const std::shared_ptr<const FrankModel>& model, std::vector<FrankKeypointSet>* sets,
                         const Eigen::VectorXd& initial, FrankFitOptions* options, HandSideChanges* changes,
                         const FrameTerms& extra) {
  if (options->fix_hand_sides) *changes = fix_hand_sides(*model, sets);
  options->fix_hand_sides = false;
  return fit_frank(model, *sets, initial, *options, extra);
}

}  // namespace

void as_icp_problem(const IcpOptions& icp, const BodyBlocks& body, FitProblem* problem) {
  SolverStage stage = problem->solver.stages.back();
  if (icp.body_only) {
    stage.free.clear();
    for (const std::string& b : body.names) stage.free.push_back(BlockRange{b});
    stage.all_free = false;
  } else if (icp.hold_hands) {
    std::vector<BlockRange> kept;
    for (const BlockRange& r : stage.free) {
      if (r.block != "left_hand_pose" && r.block != "right_hand_pose" && r.block != "hand_identity") kept.push_back(r);
    }
    stage.free = kept;
  }
  stage.name = "icp";
  stage.max_iterations = icp.lm_iterations;  // keeps the cold final stage's linear solver
  stage.cold_start_only = false;
  problem->solver.stages = {stage};
  problem->solver.rigid_init.enabled = false;
}

FrameResult refine_with_icp(const IcpModel& m, const FitProblem& problem, const std::vector<KeypointSet>& sets,
                            const FrankFitOptions& options, const PointCloud& input_cloud, FrameResult result,
                            IcpReport* report) {
  const IcpOptions& icp = options.icp;
  IcpReport& rep = *report;
  const PreparedCloud prepared = prepare_cloud(input_cloud, usable_keypoints(sets), icp.preparation());
  rep.warnings = prepared.warnings;
  rep.points_in = prepared.points_in;
  rep.points_used = prepared.cloud.size();
  const PointCloud& cloud = prepared.cloud;
  if (cloud.size() == 0) {
    rep.skipped_reason = prepared.warnings.empty() ? "empty cloud" : prepared.warnings.back();
    return result;
  }
  const Clock::time_point t_tree = Clock::now();
  const KdTree tree(cloud.points);
  rep.kd_tree_seconds = since(t_tree);
  CloudNormals cloud_normals(cloud, tree, icp.normals());
  IcpScene scene{*m.model, icp, cloud, tree, cloud_normals, cloud.has_normals() || !cloud.sensor_centres.empty(),
                 m.skin, options.num_threads, std::cos(icp.max_normal_angle_deg * M_PI / 180.0),
                 m.part, m.signature, {}};
  FrameSolver solver(m.model);
  Eigen::VectorXd params = result.params;
  std::vector<StageReport> stages = result.stages;
  for (int s = 0; s < icp.searches; ++s) {
    const double t = icp.searches == 1 ? 1.0 : static_cast<double>(s) / (icp.searches - 1);
    IcpSearchReport sr;
    sr.threshold_m = icp.start_distance_m * std::pow(icp.end_distance_m / icp.start_distance_m, t);
    const Clock::time_point t_q = Clock::now();
    const PosedMesh mesh = pose_mesh(scene, params);
    const std::vector<std::int32_t> candidates = visible_candidates(scene, mesh);
    sr.candidates = static_cast<int>(candidates.size());
    SearchPairs pairs;
    add_forward_pairs(scene, mesh, candidates, sr.threshold_m, &pairs);
    if (icp.reverse_points > 0) add_reverse_pairs(scene, mesh, sr.threshold_m, &pairs);
    sr.reverse_pairs = pairs.reverse;
    FrameTerms terms = problem.terms;
    const auto costs = plane_terms(m.model, icp, &pairs, &terms);
    rep.query_seconds += since(t_q);
    sr.pairs = pairs.kept;
    if (pairs.kept == 0) {
      rep.searches.push_back(sr);
      continue;
    }
    const Clock::time_point t_s = Clock::now();
    FrameResult r = solver.solve(terms, params, problem.solver);
    require_finite_result(r);
    rep.solve_seconds += since(t_s);
    const double moved = (r.params - params).cwiseAbs().maxCoeff();
    params = r.params;
    for (StageReport st : r.stages) {
      st.name = "icp" + std::to_string(s);
      stages.push_back(st);
      sr.iterations += st.iterations;
    }
    double sum = 0.0;
    for (const auto& cost : costs) {
      for (double d : cost->distances(params.data())) sum += d;
    }
    sr.mean_distance_m = sum / pairs.kept;
    rep.searches.push_back(sr);
    rep.applied = true;
    rep.normals_computed = cloud_normals.computed();
    result = std::move(r);
    if (t >= 1.0 && moved < icp.stop_parameter_change) break;
  }
  if (!rep.applied && rep.skipped_reason.empty()) {
    rep.skipped_reason = "no model vertex found a cloud point within the distance thresholds";
  }
  result.stages = stages;
  return result;
}

FrameResult fit_frank_icp(std::shared_ptr<const FrankModel> model, const std::vector<FrankKeypointSet>& given,
                          const Eigen::VectorXd& given_initial, const FrankFitOptions& given_options,
                          const PointCloud& input_cloud, IcpReport* report, const FrameTerms& extra) {
  check_icp_options(given_options.icp);
  input_cloud.check();
  IcpReport local_report;
  IcpReport& rep = report != nullptr ? *report : local_report;
  rep = IcpReport{};
  std::vector<FrankKeypointSet> sets = given;
  const FitStart start = checked_start(*model, given, given_initial, given_options);
  const Eigen::VectorXd& initial = start.initial;
  FrankFitOptions options = start.options;
  std::vector<std::string> warnings = start.warnings;
  for (const std::string& w : check_keypoint_sets(*model, &sets)) warnings.push_back(w);
  HandSideChanges changes;
  FrameResult result = keypoint_fit(model, &sets, initial, &options, &changes, extra);
  const int skin = model->parts[FrankModel::kBody].num_vertices();  // skin vertices only
  const IcpModel view{model, skin, dominant_part(*model), vertex_signatures(*model, skin)};
  FrankProblem problem = icp_problem(model, sets, initial, options);
  append_terms(extra, &problem.terms);
  result = refine_with_icp(view, problem, sets, options, input_cloud, std::move(result), &rep);
  result.warnings = warnings;
  result.checks.clear();
  check_result(*model, sets, options, &result);
  report_as_given(changes, &result);
  return result;
}

}  // namespace tc
