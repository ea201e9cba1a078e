#include "solver/icp_fit.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <map>
#include <unordered_map>
#include <cmath>
#include <stdexcept>

#include "pointcloud/kd_tree.h"
#include "solver/hand_sides.h"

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

}  // namespace

FrameResult fit_frank_icp(std::shared_ptr<const FrankModel> model, const std::vector<FrankKeypointSet>& given,
                          const Eigen::VectorXd& initial, const FrankFitOptions& given_options,
                          const PointCloud& input_cloud, IcpReport* report) {
  const IcpOptions& icp = given_options.icp;
  check_icp_options(icp);
  input_cloud.check();
  IcpReport local_report;
  IcpReport& rep = report != nullptr ? *report : local_report;
  rep = IcpReport{};
  // The hands' sides are settled once, for the keypoint fit and the ICP stages alike.
  std::vector<FrankKeypointSet> sets = given;
  HandSideChanges changes;
  if (given_options.fix_hand_sides) changes = fix_hand_sides(*model, &sets);
  FrankFitOptions options = given_options;
  options.fix_hand_sides = false;
  FrameResult result = fit_frank(model, sets, initial, options);
  std::vector<double> kp;
  for (const FrankKeypointSet& s : sets) {
    for (int k = 0; k < s.targets.rows(); ++k) {
      if (k < s.confidences.size() && s.confidences[k] > 0 && s.targets.row(k).allFinite()) {
        for (int c = 0; c < 3; ++c) kp.push_back(s.targets(k, c));
      }
    }
  }
  const RowMatrixX3d keypoints = Eigen::Map<const RowMatrixX3d>(kp.data(), static_cast<Eigen::Index>(kp.size() / 3), 3);
  const PreparedCloud prepared = prepare_cloud(input_cloud, keypoints, icp.preparation());
  rep.warnings = prepared.warnings;
  rep.points_in = prepared.points_in;
  rep.points_used = prepared.cloud.size();
  const PointCloud& cloud = prepared.cloud;
  if (cloud.size() == 0) {
    rep.skipped_reason = prepared.warnings.empty() ? "empty cloud" : prepared.warnings.back();
    report_as_given(changes, &result);
    return result;
  }
  const Clock::time_point t_tree = Clock::now();
  const KdTree tree(cloud.points);
  rep.kd_tree_seconds = since(t_tree);
  CloudNormals cloud_normals(cloud, tree, icp.normals());
  const bool oriented = cloud.has_normals() || !cloud.sensor_centres.empty();

  // Skin vertices only: the eyeballs, teeth and tongue after them never face a sensor unseen.
  const int skin = model->parts[FrankModel::kBody].num_vertices();
  std::vector<std::int32_t> skin_ids(skin);
  for (int i = 0; i < skin; ++i) skin_ids[i] = i;
  const std::vector<int> part = dominant_part(*model);
  // ICP terms group their pairs by which blocks move the vertex (a bit set; it follows from
  // the parts a vertex blends, so blocks_moving runs once per part set) and by the body joint
  // that moves it most: a term then spans one limb's chain of joints, not the whole body, and
  // its share of the normal equations shrinks with the square of that.
  std::vector<std::uint64_t> signature(skin, 0);
  const LbsModel& body_part = model->parts[FrankModel::kBody];
  {
    std::map<int, std::uint32_t> of_parts;
    for (int i = 0; i < skin; ++i) {
      int parts = 0;
      for (int k = model->blend_indptr[i]; k < model->blend_indptr[i + 1]; ++k) {
        int p = 0;
        while (p + 1 < FrankModel::kNumParts && model->blend_sources[k] >= model->source_offset(p + 1)) ++p;
        parts |= 1 << p;
      }
      auto it = of_parts.find(parts);
      if (it == of_parts.end()) {
        std::uint32_t bits = 0;
        for (int b : model->blocks_moving({i})) bits |= 1u << b;
        it = of_parts.emplace(parts, bits).first;
      }
      // The body source with the largest blend weight, and its strongest skinning joint.
      int body_vertex = -1;
      double best = 0.0;
      for (int k = model->blend_indptr[i]; k < model->blend_indptr[i + 1]; ++k) {
        const int src = model->blend_sources[k];
        if (src < model->source_offset(1) && model->blend_weights[k] > best) {
          best = model->blend_weights[k];
          body_vertex = src - model->source_offset(FrankModel::kBody);
        }
      }
      int joint = -1;
      if (body_vertex >= 0) {
        double w = 0.0;
        for (int e = body_part.skin_indptr[body_vertex]; e < body_part.skin_indptr[body_vertex + 1]; ++e) {
          if (body_part.skin_weights[e] > w) {
            w = body_part.skin_weights[e];
            joint = body_part.skin_joints[e];
          }
        }
      }
      signature[i] = static_cast<std::uint64_t>(it->second) | (static_cast<std::uint64_t>(joint + 1) << 32);
    }
  }
  const double cos_max = std::cos(icp.max_normal_angle_deg * M_PI / 180.0);

  // The final stage of a cold fit: every block the keypoints free, the identities too (the
  // surface is what tells girth, unlike a tracking warm start), from the keypoint fit's result.
  FrankFitOptions cold = options;
  cold.warm_start = false;
  FrankProblem problem = build_frank_problem(model, sets, cold);
  SolverStage stage = problem.solver.stages.back();
  if (icp.body_only) {
    stage.free = {BlockRange{"translation"}, BlockRange{"body_pose"}, BlockRange{"body_identity"}};
    stage.all_free = false;
  } else if (icp.hold_hands) {
    std::vector<BlockRange> kept;
    for (const BlockRange& r : stage.free) {
      if (r.block != "left_hand_pose" && r.block != "right_hand_pose" && r.block != "hand_identity") kept.push_back(r);
    }
    stage.free = kept;
  }
  stage.name = "icp";
  // Inherits the cold final stage's DENSE_SCHUR: LM solves 8 % faster than sparse here too
  // (bench_icp, 3 frames, alternating runs).
  stage.max_iterations = icp.lm_iterations;
  stage.cold_start_only = false;
  problem.solver.stages = {stage};
  problem.solver.rigid_init.enabled = false;
  // Tracking with a cloud: the ICP stage keeps the warm start's pull to the previous frame.
  if (options.warm_start) add_temporal_priors(*model, initial, options, &problem.terms);
  FrameSolver solver(model);

  Eigen::VectorXd params = result.params;
  std::vector<StageReport> stages = result.stages;
  std::vector<int> reverse_pool;  // cloud points that may pair towards the model
  RowMatrixX3d posed(model->num_unified(), 3);
  for (int s = 0; s < icp.searches; ++s) {
    const double t = icp.searches == 1 ? 1.0 : static_cast<double>(s) / (icp.searches - 1);
    const double threshold = icp.start_distance_m * std::pow(icp.end_distance_m / icp.start_distance_m, t);
    IcpSearchReport sr;
    sr.threshold_m = threshold;
    const Clock::time_point t_q = Clock::now();
    std::vector<std::int32_t> all_ids(model->num_unified());
    for (int i = 0; i < model->num_unified(); ++i) all_ids[i] = i;
    model->evaluate(params.data(), all_ids, posed.data(), nullptr);
    const RowMatrixX3d normals = vertex_normals(posed, model->faces, skin);
    std::vector<std::int32_t> candidates;
    for (int i = 0; i < skin; ++i) {
      if (icp.part_weights[part[i]] == 0.0) continue;
      bool sees = cloud.sensor_centres.empty();
      for (const Eigen::Vector3d& c : cloud.sensor_centres) {
        if (normals.row(i).dot(c.transpose() - posed.row(i)) > 0) {
          sees = true;
          break;
        }
      }
      if (sees) candidates.push_back(i);
    }
    if (static_cast<int>(candidates.size()) > icp.max_model_points) {
      std::vector<std::int32_t> kept;
      const double stride = static_cast<double>(candidates.size()) / icp.max_model_points;
      for (int k = 0; k < icp.max_model_points; ++k) kept.push_back(candidates[static_cast<std::size_t>(k * stride)]);
      candidates.swap(kept);
    }
    sr.candidates = static_cast<int>(candidates.size());
    RowMatrixX3d queries(candidates.size(), 3);
    for (std::size_t k = 0; k < candidates.size(); ++k) queries.row(k) = posed.row(candidates[k]);
    std::vector<int> nn;
    std::vector<double> d2;
    tree.knn(queries.data(), static_cast<int>(candidates.size()), 1, &nn, &d2, options.num_threads);
    // One term per set of blocks that move its vertices, so that the problem stays block
    // sparse (torso points do not couple the face identity with the fingers).
    std::map<std::uint64_t, PlaneTerm> terms;
    int kept = 0;
    for (std::size_t k = 0; k < candidates.size(); ++k) {
      const int y = nn[k];
      if (y < 0 || d2[k] > threshold * threshold) continue;
      if (icp.reject_boundary && cloud_normals.on_boundary(y)) continue;
      const Eigen::Vector3d ny = cloud_normals.normal(y);
      const double c = normals.row(candidates[k]).dot(ny.transpose());
      if ((oriented ? c : std::abs(c)) < cos_max) continue;
      const double w = icp.part_weights[part[candidates[k]]] / (icp.sigma_m * icp.sigma_m);
      PlaneTerm& term = terms[signature[candidates[k]]];
      term.pairs.push_back(PlanePair{candidates[k], cloud.points.row(y).transpose(), ny, w});
      ++kept;
    }
    // Cloud -> model: one cloud point per voxel, each to its nearest allowed skin vertex that
    // faces the sensor which saw it. All of them are matched; only the pairs that pass are thinned
    // (an even stride) to at most reverse_points, so points far from the person (floor, clutter)
    // never change which person points pair.
    if (icp.reverse_points > 0) {
      std::vector<std::int32_t> allowed;
      for (int i = 0; i < skin; ++i) {
        if (icp.part_weights[part[i]] > 0.0) allowed.push_back(i);
      }
      RowMatrixX3d model_points(allowed.size(), 3);
      for (std::size_t k = 0; k < allowed.size(); ++k) model_points.row(k) = posed.row(allowed[k]);
      const KdTree model_tree(model_points);
      if (reverse_pool.empty()) reverse_pool = voxel_representatives(cloud.points, icp.reverse_voxel_m);
      const int m = static_cast<int>(reverse_pool.size());
      RowMatrixX3d picks(m, 3);
      for (int k = 0; k < m; ++k) picks.row(k) = cloud.points.row(reverse_pool[k]);
      std::vector<int> vn;
      std::vector<double> vd2;
      model_tree.knn(picks.data(), m, 1, &vn, &vd2, options.num_threads);
      std::vector<std::pair<int, int>> passed;  // (cloud point, skin vertex)
      for (int k = 0; k < m; ++k) {
        if (vn[k] < 0 || vd2[k] > threshold * threshold) continue;
        const int y = reverse_pool[k];
        const int v = allowed[vn[k]];
        if (icp.reject_boundary && cloud_normals.on_boundary(y)) continue;
        const Eigen::Vector3d ny = cloud_normals.normal(y);
        const double c = normals.row(v).dot(ny.transpose());
        if ((oriented ? c : std::abs(c)) < cos_max) continue;
        if (const Eigen::Vector3d* centre = cloud.centre_of(y)) {
          if (normals.row(v).dot(*centre - posed.row(v).transpose()) <= 0) continue;  // faces away
        }
        passed.emplace_back(y, v);
      }
      const std::size_t n = std::min(passed.size(), static_cast<std::size_t>(icp.reverse_points));
      const double stride = n == 0 ? 1.0 : static_cast<double>(passed.size()) / static_cast<double>(n);
      for (std::size_t k = 0; k < n; ++k) {
        const auto [y, v] = passed[static_cast<std::size_t>(static_cast<double>(k) * stride)];
        const double w = icp.part_weights[part[v]] / (icp.sigma_m * icp.sigma_m);
        terms[signature[v]].pairs.push_back(PlanePair{v, cloud.points.row(y).transpose(), cloud_normals.normal(y), w});
        ++kept;
        ++sr.reverse_pairs;
      }
    }
    problem.terms.planes.clear();
    for (auto& kv : terms) {
      kv.second.name = "icp_" + std::to_string(kv.first);
      kv.second.loss = icp.loss;
      kv.second.loss_scale = icp.loss_scale_sigmas * icp.sigma_m;
      problem.terms.planes.push_back(std::move(kv.second));
    }
    rep.query_seconds += since(t_q);
    sr.pairs = kept;
    if (kept == 0) {
      rep.searches.push_back(sr);
      continue;
    }
    const Clock::time_point t_s = Clock::now();
    FrameResult r = solver.solve(problem.terms, params, problem.solver);
    rep.solve_seconds += since(t_s);
    const double moved = (r.params - params).cwiseAbs().maxCoeff();
    params = r.params;
    for (StageReport st : r.stages) {
      st.name = "icp" + std::to_string(s);
      stages.push_back(st);
      sr.iterations += st.iterations;
    }
    double sum = 0.0;
    for (const PlaneTerm& term : problem.terms.planes) {
      const PointToPlaneErrorFunction check_cost(model, term.pairs);
      for (double d : check_cost.distances(params.data())) sum += d;
    }
    sr.mean_distance_m = sum / kept;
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
  report_as_given(changes, &result);
  return result;
}

}  // namespace tc
