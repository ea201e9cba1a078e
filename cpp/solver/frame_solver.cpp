#include "solver/frame_solver.h"

#include "solver/rigid_fit.h"
#include "solver/sub_block_cost.h"
#include "costs/row_support.h"

#include <ceres/evaluation_callback.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <ceres/version.h>

#include <Eigen/Geometry>
#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <set>
#include <sstream>

namespace tc {
namespace {

using Clock = std::chrono::steady_clock;

// Stages with at most this many free parameters use dense normal Cholesky
// (measured: 2x faster than sparse at 89 unknowns, slower at ~300).
constexpr int kDenseBelow = 128;

// The sparse Cholesky behind the larger stages. Not SuiteSparse: CHOLMOD's supernodal
// factorisation opens OpenMP parallel regions with its own thread count (OMP_NUM_THREADS=1 does
// not stop it), and waking those threads for a 300-unknown system cost a fifth of every fit in
// kernel futex calls on two cores. CXSparse's plain Cholesky is single-threaded and 35% faster per
// iteration here (bench_fit). Ceres 2.2 dropped CXSparse; then Eigen's, whichever is compiled in.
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

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

const ParameterBlock& find_block(const SkinnedPoints& model, const std::string& name) {
  for (const ParameterBlock& b : model.blocks()) {
    if (b.name == name) return b;
  }
  std::ostringstream msg;
  msg << "unknown parameter block '" << name << "' (model blocks:";
  for (const ParameterBlock& b : model.blocks()) msg << " " << b.name;
  msg << ")";
  throw std::invalid_argument(msg.str());
}

/// [begin, end) inside the block, checked.
std::pair<int, int> resolve_range(const SkinnedPoints& model, const BlockRange& r) {
  const ParameterBlock& b = find_block(model, r.block);
  const int end = r.end < 0 ? b.size : r.end;
  if (r.begin < 0 || r.begin >= end || end > b.size) {
    throw std::invalid_argument("range of block '" + r.block + "': [" + std::to_string(r.begin) +
                                ", " + std::to_string(end) + ") is not inside [0, " +
                                std::to_string(b.size) + ")");
  }
  return {r.begin, end};
}

/// One cost of the frame, with what the stages need to know about it.
struct Term {
  std::string name;
  std::shared_ptr<ceres::CostFunction> cost;
  std::vector<int> blocks;  // model block indices, in the cost's parameter order
  std::vector<int> rows;    // the rows of `cost` this term shows Ceres (empty: all)
  // What Ceres sees: the cost over the pieces it depends on (indices into the pieces list).
  std::unique_ptr<SubBlockCost> ceres_cost;
  std::vector<int> pieces;
  KeypointErrorFunction* keypoints = nullptr;  // `cost`, for a keypoint term (stage loss scales)
};

/// Components [begin, begin + size) of model block `block`: one Ceres parameter block.
struct Piece {
  int block = 0;
  int begin = 0;
  int size = 0;
};

double multiplier(const SolverStage& stage, const std::string& name) {
  const auto it = stage.weight_multipliers.find(name);
  return it == stage.weight_multipliers.end() ? 1.0 : it->second;
}

/// 1/2 |r|^2 of `term` at the full parameter vector.
double term_cost(const SkinnedPoints& model, const Term& term, const Eigen::VectorXd& params) {
  std::vector<const double*> blocks;
  for (int b : term.blocks) blocks.push_back(params.data() + model.blocks()[b].offset);
  std::vector<double> residuals(term.cost->num_residuals());
  if (!term.cost->Evaluate(blocks.data(), residuals.data(), nullptr)) return std::nan("");
  double sum = 0.0;
  if (term.rows.empty()) {
    for (double r : residuals) sum += r * r;
  } else {
    for (int r : term.rows) sum += residuals[r] * residuals[r];
  }
  return 0.5 * sum;
}

Eigen::Matrix3d rotation_from_vector(const Eigen::Vector3d& r) {
  const double angle = r.norm();
  if (angle == 0.0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, r / angle).toRotationMatrix();
}

Eigen::Vector3d vector_from_rotation(const Eigen::Matrix3d& m) {
  const Eigen::AngleAxisd aa(m);
  return aa.angle() * aa.axis();
}


/// Which columns of each of its blocks can move `term` (all, for a prior).
std::vector<std::vector<char>> columns_used(const SkinnedPoints& model, const Term& term) {
  if (const auto* skinned = dynamic_cast<const SkinnedErrorFunction*>(term.cost.get())) {
    return skinned->columns_moving();
  }
  std::vector<std::vector<char>> used;
  for (int b : term.blocks) used.emplace_back(model.blocks()[b].size, 1);
  return used;
}

/// Cuts the model blocks into Ceres parameter blocks and wraps every term over the pieces it
/// depends on. Blocks are cut at each edge of a range that a stage frees (or the rigid start
/// rotates), so that every piece is wholly free or wholly held in each stage (no subset
/// manifolds; held pieces get no Jacobian columns), and between any two columns that different
/// terms depend on. A face landmark then spans the spine and neck, not the legs, and the face
/// seam only the four expressions that reach the neck, not all 52: the normal equations stay small.
std::vector<Piece> make_pieces(const SkinnedPoints& model, const SolverOptions& options, std::vector<Term>* terms) {
  const std::vector<ParameterBlock>& blocks = model.blocks();
  std::vector<std::set<int>> hard(blocks.size()), soft(blocks.size());
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    hard[b] = {0, blocks[b].size};
    for (int c = 1; c < blocks[b].size; ++c) soft[b].insert(c);
  }
  auto add_range = [&](const BlockRange& r) {
    const auto range = resolve_range(model, r);
    const std::size_t b = static_cast<std::size_t>(&find_block(model, r.block) - blocks.data());
    hard[b].insert(range.first);
    hard[b].insert(range.second);
  };
  for (const SolverStage& stage : options.stages) {
    if (stage.all_free) continue;
    for (const BlockRange& r : stage.free) add_range(r);
  }
  if (options.rigid_init.enabled) add_range(options.rigid_init.rotation);

  // Per column of the parameter vector: the terms that depend on it.
  std::vector<std::vector<int>> users(model.num_params());
  for (std::size_t t = 0; t < terms->size(); ++t) {
    const Term& term = (*terms)[t];
    const std::vector<std::vector<char>> used = columns_used(model, term);
    for (std::size_t i = 0; i < term.blocks.size(); ++i) {
      const ParameterBlock& blk = blocks[term.blocks[i]];
      for (int c = 0; c < blk.size; ++c) {
        if (used[i][c]) users[blk.offset + c].push_back(static_cast<int>(t));
      }
    }
  }
  // Runs of columns that the same terms use, each one piece.
  std::vector<Piece> pieces;
  std::vector<std::vector<int>> piece_users;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    std::set<int> all = hard[b];
    all.insert(soft[b].begin(), soft[b].end());
    int begin = 0;
    for (int c : all) {
      if (c == 0) continue;
      std::vector<int> who;  // terms that use any column of [begin, c)
      for (int k = begin; k < c; ++k) who.insert(who.end(), users[blocks[b].offset + k].begin(), users[blocks[b].offset + k].end());
      std::sort(who.begin(), who.end());
      who.erase(std::unique(who.begin(), who.end()), who.end());
      const bool joins = !pieces.empty() && pieces.back().block == static_cast<int>(b) && !hard[b].count(begin) &&
                         piece_users.back() == who;
      if (joins) {
        pieces.back().size += c - begin;
      } else {
        pieces.push_back(Piece{static_cast<int>(b), begin, c - begin});
        piece_users.push_back(who);
      }
      begin = c;
    }
  }
  // Each term over the pieces it uses, in its own block order (piece ids alongside).
  std::vector<std::vector<std::vector<BlockPiece>>> shown(terms->size());
  std::vector<std::vector<std::vector<int>>> shown_ids(terms->size());
  for (std::size_t t = 0; t < terms->size(); ++t) {
    shown[t].resize((*terms)[t].blocks.size());
    shown_ids[t].resize((*terms)[t].blocks.size());
  }
  for (std::size_t id = 0; id < pieces.size(); ++id) {
    for (int t : piece_users[id]) {
      const Term& term = (*terms)[t];
      for (std::size_t i = 0; i < term.blocks.size(); ++i) {
        if (term.blocks[i] != pieces[id].block) continue;
        shown[t][i].push_back(BlockPiece{pieces[id].begin, pieces[id].size});
        shown_ids[t][i].push_back(static_cast<int>(id));
      }
    }
  }
  for (std::size_t t = 0; t < terms->size(); ++t) {
    Term& term = (*terms)[t];
    term.pieces.clear();
    for (const std::vector<int>& ids : shown_ids[t]) term.pieces.insert(term.pieces.end(), ids.begin(), ids.end());
    // A term that no column moves (possible for a cost on points no block moves) has nothing
    // to show Ceres: it stays out of every stage (its pieces are empty).
    if (term.pieces.empty()) continue;
    term.ceres_cost = std::make_unique<SubBlockCost>(term.cost.get(), std::move(shown[t]));
  }
  return pieces;
}

/// Priors (one-block costs not on model points) shown to Ceres as one residual block per group of
/// rows that constrain the same pieces. The body pose's joint limits are 66 rows, three per joint,
/// but as one residual block Ceres multiplies all its pieces out against each other, through its
/// slow kernels for 3-wide blocks. Which pieces a row depends on, a prior that implements
/// RowSupport says; for any other, its Jacobian at three probes tells: a generic point and two
/// points with every component far from 0 (+-30..50 rad), so that soft-limit rows (zero inside
/// their bounds) usually show theirs. A row that shows none keeps every piece (always correct,
/// only slower).
void split_prior_rows(const SkinnedPoints& model, const std::vector<Piece>& pieces, std::vector<Term>* terms) {
  std::vector<Term> out;
  for (Term& term : *terms) {
    const bool prior = dynamic_cast<const SkinnedErrorFunction*>(term.cost.get()) == nullptr && term.blocks.size() == 1;
    if (!prior || term.pieces.size() < 2 || !term.rows.empty()) {
      out.push_back(std::move(term));
      continue;
    }
    const ParameterBlock& blk = model.blocks()[term.blocks[0]];
    const int rows = term.cost->num_residuals();
    const std::size_t np = term.pieces.size();
    std::vector<std::vector<char>> dep(rows, std::vector<char>(np, 0));
    if (const auto* support = dynamic_cast<const RowSupport*>(term.cost.get())) {
      // The prior says which components each row reads.
      std::vector<int> piece_of(blk.size, -1);  // block component -> index into term.pieces
      for (std::size_t q = 0; q < np; ++q) {
        const Piece& p = pieces[term.pieces[q]];
        for (int c = p.begin; c < p.begin + p.size; ++c) piece_of[c] = static_cast<int>(q);
      }
      std::vector<int> components;
      for (int row = 0; row < rows; ++row) {
        components.clear();
        support->row_components(row, &components);
        for (int c : components) {
          if (c >= 0 && c < blk.size && piece_of[c] >= 0) dep[row][piece_of[c]] = 1;
        }
      }
    } else {
      // Otherwise its Jacobian's non-zeros at three generic points tell.
      std::vector<double> x(blk.size), r(rows), jac(static_cast<std::size_t>(rows) * blk.size);
      for (int probe = 0; probe < 3; ++probe) {
        for (int k = 0; k < blk.size; ++k) {
          const double s = std::sin(1.7 * k + 0.5);
          x[k] = probe == 0 ? 0.3 * s : (probe == 1 ? 1.0 : -1.0) * (40.0 + 10.0 * s);
        }
        const double* params[] = {x.data()};
        double* jacobians[] = {jac.data()};
        if (!term.cost->Evaluate(params, r.data(), jacobians)) continue;
        for (int row = 0; row < rows; ++row) {
          for (std::size_t q = 0; q < np; ++q) {
            const Piece& p = pieces[term.pieces[q]];
            for (int c = p.begin; c < p.begin + p.size; ++c) {
              if (jac[static_cast<std::size_t>(row) * blk.size + c] != 0.0) dep[row][q] = 1;
            }
          }
        }
      }
    }
    std::map<std::vector<char>, std::vector<int>> groups;
    for (int row = 0; row < rows; ++row) {
      if (std::find(dep[row].begin(), dep[row].end(), 1) == dep[row].end()) dep[row].assign(np, 1);
      groups[dep[row]].push_back(row);
    }
    if (groups.size() < 2) {
      out.push_back(std::move(term));
      continue;
    }
    const std::uint64_t group_id = SubBlockCost::next_row_group_id();
    for (auto& g : groups) {
      Term part{term.name, term.cost, term.blocks, g.second, nullptr, {}};
      std::vector<std::vector<BlockPiece>> shown(1);
      for (std::size_t q = 0; q < np; ++q) {
        if (!g.first[q]) continue;
        part.pieces.push_back(term.pieces[q]);
        shown[0].push_back(BlockPiece{pieces[term.pieces[q]].begin, pieces[term.pieces[q]].size});
      }
      part.ceres_cost = std::make_unique<SubBlockCost>(term.cost.get(), std::move(shown), g.second, group_id);
      out.push_back(std::move(part));
    }
  }
  *terms = std::move(out);
}

/// The used keypoints of `cost` in groups that each become one residual block. Ceres forms the
/// normal equations block by block at a price of about rows x columns^2 / 2 per block, so one
/// block over a whole convention pays for every column any of its keypoints depends on: BODY_25's
/// nose, eyes and ears move with the face's shape and expression columns, so all 25 points did,
/// and every finger of a hand paid for the other four. Keypoints with the same columns share a
/// group; groups merge while that is cheaper, counting each block's own model evaluation as
/// `kGroupOverhead` multiply-adds.
constexpr double kGroupOverhead = 2e4;

/// The greedy grouping below of keypoints `used` (sorted keypoint indices) whose columns are
/// `bits` (one mask of `words` words each).
std::vector<std::vector<int>> merge_keypoint_groups(const std::vector<int>& used,
                                                    const std::vector<SkinnedPoints::ColumnMask>& keypoint_bits,
                                                    std::size_t words) {
  using Bits = SkinnedPoints::ColumnMask;
  struct Group {
    Bits bits;
    int columns = 0;
    int rows = 0;
    std::vector<int> keypoints;
  };
  auto price = [](int columns, int rows) { return 0.5 * rows * columns * columns + kGroupOverhead; };
  auto union_count = [words](const Bits& a, const Bits& b) {
    int n = 0;
    for (std::size_t w = 0; w < words; ++w) n += __builtin_popcountll(a[w] | b[w]);
    return n;
  };
  std::map<Bits, Group> same;
  for (std::size_t a = 0; a < used.size(); ++a) {
    const Bits& bits = keypoint_bits[a];
    Group& g = same[bits];
    g.bits = bits;
    g.rows += 3;
    g.keypoints.push_back(used[a]);
  }
  std::vector<Group> groups;
  for (auto& entry : same) groups.push_back(std::move(entry.second));
  for (Group& g : groups) g.columns = union_count(g.bits, g.bits);
  // Greedy: merge the pair that saves most until no merge saves anything. The gain of every pair
  // is kept and only the merged group's pairs are recomputed (the face's 70 points form ~60
  // groups; recounting every pair after every merge took milliseconds per frame).
  const std::size_t g = groups.size();
  std::vector<char> alive(g, 1);
  std::vector<double> gain(g * g, 0.0);
  auto pair_gain = [&](std::size_t i, std::size_t j) {
    const double merged = price(union_count(groups[i].bits, groups[j].bits), groups[i].rows + groups[j].rows);
    return price(groups[i].columns, groups[i].rows) + price(groups[j].columns, groups[j].rows) - merged;
  };
  for (std::size_t i = 0; i < g; ++i) {
    for (std::size_t j = i + 1; j < g; ++j) gain[i * g + j] = pair_gain(i, j);
  }
  for (;;) {
    double best = 0.0;
    std::size_t bi = 0, bj = 0;
    for (std::size_t i = 0; i < g; ++i) {
      if (!alive[i]) continue;
      for (std::size_t j = i + 1; j < g; ++j) {
        if (alive[j] && gain[i * g + j] > best) {
          best = gain[i * g + j];
          bi = i;
          bj = j;
        }
      }
    }
    if (best <= 0.0) break;
    for (std::size_t w = 0; w < words; ++w) groups[bi].bits[w] |= groups[bj].bits[w];
    groups[bi].columns = union_count(groups[bi].bits, groups[bi].bits);
    groups[bi].rows += groups[bj].rows;
    groups[bi].keypoints.insert(groups[bi].keypoints.end(), groups[bj].keypoints.begin(), groups[bj].keypoints.end());
    alive[bj] = 0;
    for (std::size_t k = 0; k < g; ++k) {
      if (!alive[k] || k == bi) continue;
      gain[std::min(k, bi) * g + std::max(k, bi)] = pair_gain(std::min(k, bi), std::max(k, bi));
    }
  }
  std::vector<std::vector<int>> out;
  for (std::size_t i = 0; i < g; ++i) {
    if (!alive[i]) continue;
    std::sort(groups[i].keypoints.begin(), groups[i].keypoints.end());
    out.push_back(std::move(groups[i].keypoints));
  }
  std::sort(out.begin(), out.end());  // deterministic order
  return out;
}

/// The groups depend only on which keypoints are present and on the columns that move each, so a
/// sequence of frames with the same keypoints present regroups from a cache (the face's 70
/// points took 0.16 ms a frame). Keyed by those exactly; per thread, and cleared when it fills.
std::vector<std::vector<int>> group_keypoints(const KeypointErrorFunction& cost) {
  using Bits = SkinnedPoints::ColumnMask;
  const std::vector<const Bits*> point_masks = cost.model().column_masks(cost.points());
  const std::vector<int>& used = cost.used_keypoints();
  const std::size_t words = (static_cast<std::size_t>(cost.model().num_params()) + 63) / 64;
  std::vector<Bits> keypoint_bits(used.size(), Bits(words, 0));
  std::vector<std::uint64_t> key;
  key.reserve(used.size() * (words + 1) + 1);
  key.push_back(words);
  for (std::size_t a = 0; a < used.size(); ++a) {
    for (int p : cost.local_points(static_cast<int>(a))) {
      for (std::size_t w = 0; w < words; ++w) keypoint_bits[a][w] |= (*point_masks[p])[w];
    }
    key.push_back(static_cast<std::uint64_t>(used[a]));
    key.insert(key.end(), keypoint_bits[a].begin(), keypoint_bits[a].end());
  }
  thread_local std::map<std::vector<std::uint64_t>, std::vector<std::vector<int>>> cache;
  const auto hit = cache.find(key);
  if (hit != cache.end()) return hit->second;
  std::vector<std::vector<int>> groups = merge_keypoint_groups(used, keypoint_bits, words);
  if (cache.size() >= 256) cache.clear();
  cache.emplace(std::move(key), groups);
  return groups;
}

/// Stops the stage when an accepted step lowers the cost by less than `tolerance` of it. Ceres'
/// own function tolerance also fires on a rejected step whose trial cost happens to lie close:
/// hard frames (the first trust region far too large) then ended at their start, every step
/// rejected, with fingertips 90 mm off.
class RelativeDecreaseStop final : public ceres::IterationCallback {
 public:
  static constexpr double kForeseenRatio = 0.25;  // LM's own bar for a step the model predicted well
  RelativeDecreaseStop(double tolerance, double min_change) : tolerance_(tolerance), min_change_(min_change) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (s.iteration == 0 || !s.step_is_successful) return ceres::SOLVER_CONTINUE;
    const double before = s.cost + s.cost_change;   // cost_change = cost before - cost after
    // A small gain means convergence only if the step's model foresaw it: a step that gained 0.4
    // where the model promised 30 (relative_decrease 0.014) says the model is poor here, not that
    // the minimum is near (a finger against its limit stopped 140 cost units short of it).
    const bool foreseen = !(s.relative_decrease < kForeseenRatio);
    if (s.cost_change >= 0.0 && foreseen && (s.cost_change <= tolerance_ * before || s.cost_change <= min_change_)) {
      stopped_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  bool stopped() const { return stopped_; }

 private:
  double tolerance_;
  double min_change_;
  bool stopped_ = false;
};

}  // namespace

std::vector<SolverStage> default_stages(const BlockRange& root_rotation,
                                        const std::string& translation_block,
                                        const std::vector<BlockRange>& body) {
  SolverStage rigid;
  rigid.name = "rigid";
  rigid.free = {root_rotation, BlockRange{translation_block}};
  rigid.max_iterations = 20;
  rigid.function_tolerance = 1e-6;
  rigid.cold_start_only = true;

  SolverStage body_stage;
  body_stage.name = "body";
  body_stage.free = body;
  body_stage.free.push_back(BlockRange{translation_block});
  body_stage.max_iterations = 30;
  body_stage.function_tolerance = 1e-6;

  SolverStage all;
  all.name = "all";
  all.all_free = true;
  all.max_iterations = 50;
  all.function_tolerance = 1e-7;
  return {rigid, body_stage, all};
}

FrameSolver::FrameSolver(std::shared_ptr<const SkinnedPoints> model) : model_(std::move(model)) {
  if (!model_) throw std::invalid_argument("model: null");
}

int FrameSolver::block_index(const std::string& name) const {
  const ParameterBlock& b = find_block(*model_, name);
  return static_cast<int>(&b - model_->blocks().data());
}

int rigid_align(const SkinnedPoints& model, const KeypointErrorFunction& term,
                const std::vector<int>& keypoints, const BlockRange& rotation,
                const std::string& translation_block, int min_keypoints,
                Eigen::VectorXd* params) {
  const auto rot = resolve_range(model, rotation);
  if (rot.second - rot.first != 3) throw std::invalid_argument("rigid init: rotation range must have 3 components");
  const ParameterBlock& rot_block = find_block(model, rotation.block);
  const ParameterBlock& t_block = find_block(model, translation_block);
  if (t_block.size != 3) throw std::invalid_argument("rigid init: translation block must have 3 components");

  std::vector<int> chosen;
  const std::vector<int>& used = term.used_keypoints();
  const std::set<int> usable(used.begin(), used.end());
  if (keypoints.empty()) {
    chosen = used;
  } else {
    for (int k : keypoints) {
      if (k < 0 || k >= term.num_keypoints()) {
        throw std::invalid_argument("rigid init: keypoint " + std::to_string(k) + " out of range");
      }
      if (usable.count(k)) chosen.push_back(k);
    }
    // Too few of the chosen (torso) keypoints seen: every seen keypoint of the term places the
    // body instead (rougher, as the limbs are still at rest, but the stages that follow fix that).
    if (static_cast<int>(chosen.size()) < min_keypoints) chosen = used;
  }
  if (static_cast<int>(chosen.size()) < min_keypoints) {
    throw FitError("too few keypoints to place the body: " + std::to_string(chosen.size()) +
                   " usable, need " + std::to_string(min_keypoints));
  }

  auto model_kp = term.model_keypoints(params->data());
  std::vector<Eigen::Vector3d> source, target;
  std::vector<double> weights;
  for (int k : chosen) {
    source.push_back(model_kp.row(k).transpose());
    target.push_back(term.targets().row(k).transpose());
    weights.push_back(term.confidences()[k]);
  }
  const RigidFit fit = fit_rigid(source, target, weights);
  const Eigen::Matrix3d& r = fit.rotation;
  const Eigen::Vector3d& my = fit.target_centroid;
  double wsum = 0.0;
  for (double w : weights) wsum += w;

  // Compose onto the global rotation, then fix the centroid with the
  // translation (rotating about any centre and re-centring gives R x + d).
  double* theta = params->data() + rot_block.offset + rot.first;
  const Eigen::Vector3d updated =
      vector_from_rotation(r * rotation_from_vector(Eigen::Map<Eigen::Vector3d>(theta)));
  for (int c = 0; c < 3; ++c) theta[c] = updated[c];
  model_kp = term.model_keypoints(params->data());
  Eigen::Vector3d mx2 = Eigen::Vector3d::Zero();
  for (int k : chosen) mx2 += term.confidences()[k] * model_kp.row(k).transpose();
  mx2 /= wsum;
  for (int c = 0; c < 3; ++c) (*params)[t_block.offset + c] += my[c] - mx2[c];
  return static_cast<int>(chosen.size());
}

FrameResult FrameSolver::solve(const FrameTerms& frame, const Eigen::VectorXd& initial,
                               const SolverOptions& options) const {
  const Clock::time_point start = Clock::now();
  const SkinnedPoints& model = *model_;
  const std::vector<ParameterBlock>& blocks = model.blocks();
  const int num_blocks = static_cast<int>(blocks.size());
  if (initial.size() != model.num_params()) {
    throw std::invalid_argument("initial: expected " + std::to_string(model.num_params()) +
                                " parameters, got " + std::to_string(initial.size()));
  }
  if (!initial.allFinite()) throw std::invalid_argument("initial: non-finite parameter");
  if (options.num_threads < 1) throw std::invalid_argument("options.num_threads: must be >= 1");

  // ---------------------------------------------------------------- terms
  FrameResult result;
  std::vector<Term> terms;
  std::set<std::string> names;
  auto claim = [&names](const std::string& name) {
    if (name.empty()) throw std::invalid_argument("terms: every term needs a name");
    if (!names.insert(name).second) throw std::invalid_argument("terms: duplicate name '" + name + "'");
  };
  std::vector<int> all_blocks(num_blocks);
  for (int b = 0; b < num_blocks; ++b) all_blocks[b] = b;
  std::vector<std::shared_ptr<const KeypointErrorFunction>> keypoint_costs;
  for (const KeypointTerm& kt : frame.keypoints) {
    claim(kt.name);
    auto cost = std::make_shared<const KeypointErrorFunction>(model_, kt.regressor, kt.targets,
                                                              kt.confidences, kt.options);
    keypoint_costs.push_back(cost);
    result.missing_keypoints[kt.name] = cost->num_missing();
    result.total_missing += cost->num_missing();
    if (cost->num_residuals() == 0) continue;
    const std::vector<std::vector<int>> groups =
        options.split_keypoint_terms ? group_keypoints(*cost) : std::vector<std::vector<int>>{};
    if (groups.size() <= 1) {
      auto whole = std::const_pointer_cast<KeypointErrorFunction>(cost);
      terms.push_back(Term{kt.name, whole, cost->active_blocks(), {}, {}, {}, whole.get()});
      continue;
    }
    // One residual block per group, under the term's name (stage multipliers and the reported
    // cost are per term); the whole term's cost still reports distances and missing points.
    for (const std::vector<int>& group : groups) {
      Eigen::VectorXd confidences = Eigen::VectorXd::Zero(kt.confidences.size());
      for (int k : group) confidences[k] = kt.confidences[k];
      auto part = std::make_shared<KeypointErrorFunction>(model_, kt.regressor, kt.targets, confidences, kt.options);
      terms.push_back(Term{kt.name, part, part->active_blocks(), {}, {}, {}, part.get()});
    }
  }
  for (const SeamTerm& st : frame.seams) {
    claim(st.name);
    auto cost = std::make_shared<SeamErrorFunction>(model_, st.pairs, st.weight);
    if (cost->num_residuals() == 0) continue;
    terms.push_back(Term{st.name, cost, cost->active_blocks(), {}, {}, {}});
  }
  for (const PlaneTerm& pt : frame.planes) {
    claim(pt.name);
    auto cost = std::make_shared<PointToPlaneErrorFunction>(model_, pt.pairs, pt.loss, pt.loss_scale);
    if (cost->num_residuals() == 0) continue;
    terms.push_back(Term{pt.name, cost, cost->active_blocks(), {}, {}, {}});
  }
  for (const PriorTerm& pt : frame.priors) {
    claim(pt.name);
    if (!pt.cost) throw std::invalid_argument("prior '" + pt.name + "': no cost function");
    const int b = block_index(pt.block);
    const auto& sizes = pt.cost->parameter_block_sizes();
    if (sizes.size() != 1 || sizes[0] != blocks[b].size) {
      throw std::invalid_argument("prior '" + pt.name + "': expects one parameter block of size " +
                                  std::to_string(blocks[b].size) + " (block '" + pt.block + "')");
    }
    terms.push_back(Term{pt.name, pt.cost, {b}, {}, {}, {}});
  }
  for (const SolverStage& stage : options.stages) {
    if (!(stage.widen_loss_to_median >= 0.0) || !std::isfinite(stage.widen_loss_to_median)) {
      throw std::invalid_argument("stage '" + stage.name + "': widen_loss_to_median must be finite and >= 0");
    }
    if (!(stage.untaken_step_tolerance >= 0.0) || !std::isfinite(stage.untaken_step_tolerance)) {
      throw std::invalid_argument("stage '" + stage.name + "': untaken_step_tolerance must be finite and >= 0");
    }
    if (stage.widened_max_iterations < 0) {
      throw std::invalid_argument("stage '" + stage.name + "': widened_max_iterations must be >= 0");
    }
    for (const auto& m : stage.weight_multipliers) {
      if (!names.count(m.first)) {
        throw std::invalid_argument("stage '" + stage.name + "': weight multiplier for unknown term '" +
                                    m.first + "'");
      }
      if (!(m.second >= 0.0) || !std::isfinite(m.second)) {
        throw std::invalid_argument("stage '" + stage.name + "': multiplier of '" + m.first +
                                    "' must be finite and >= 0");
      }
    }
  }

  const std::vector<Piece> pieces = make_pieces(model, options, &terms);
  split_prior_rows(model, pieces, &terms);

  Eigen::VectorXd params = initial;
  for (Term& t : terms) {
    if (!t.ceres_cost) continue;
    std::vector<const double*> values;
    for (int b : t.blocks) values.push_back(params.data() + blocks[b].offset);
    t.ceres_cost->set_block_values(std::move(values));
  }

  // ------------------------------------------------------ closed-form start
  if (options.rigid_init.enabled && !options.warm_start) {
    const KeypointErrorFunction* term = nullptr;
    for (std::size_t i = 0; i < frame.keypoints.size(); ++i) {
      if (frame.keypoints[i].name == options.rigid_init.keypoint_term) term = keypoint_costs[i].get();
    }
    if (term == nullptr) {
      throw std::invalid_argument("rigid_init.keypoint_term: no keypoint term named '" +
                                  options.rigid_init.keypoint_term + "'");
    }
    rigid_align(model, *term, options.rigid_init.keypoints, options.rigid_init.rotation,
                options.rigid_init.translation_block, options.rigid_init.min_keypoints, &params);
    result.rigid_init_applied = true;
  }

  // ---------------------------------------------------------------- stages
  bool previous_widened = false;  // the last stage ran with widened keypoint losses
  for (const SolverStage& stage : options.stages) {
    const Clock::time_point stage_start = Clock::now();
    StageReport report;
    report.name = stage.name;
    const bool after_widened = previous_widened;
    previous_widened = false;  // a skipped stage widens nothing
    if (stage.cold_start_only && options.warm_start) {
      report.skipped = true;
      report.termination = "skipped (warm start)";
      result.stages.push_back(report);
      continue;
    }
    if (stage.only_after_widened_loss && !after_widened) {
      report.skipped = true;
      report.termination = "skipped (the stage before did not widen a loss)";
      result.stages.push_back(report);
      continue;
    }
    // Free mask per component of each block; pieces are wholly free or wholly held.
    std::vector<std::vector<char>> free(num_blocks);
    for (int b = 0; b < num_blocks; ++b) free[b].assign(blocks[b].size, stage.all_free ? 1 : 0);
    if (!stage.all_free) {
      for (const BlockRange& r : stage.free) {
        const auto range = resolve_range(model, r);
        const int b = block_index(r.block);
        for (int i = range.first; i < range.second; ++i) free[b][i] = 1;
      }
    }
    std::vector<char> piece_free(pieces.size(), 0);
    for (std::size_t id = 0; id < pieces.size(); ++id) piece_free[id] = free[pieces[id].block][pieces[id].begin];

    // An evaluation callback makes Ceres copy every evaluation point into `params` before it
    // evaluates the costs; they then pose the model on that one vector (SubBlockCost).
    struct SharedPoint final : ceres::EvaluationCallback {
      void PrepareForEvaluation(bool, bool) override {}
    } shared_point;
    ceres::Problem::Options problem_options;
    problem_options.evaluation_callback = &shared_point;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
    problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    std::vector<char> in_problem(pieces.size(), 0);
    std::set<std::string> in_stage;  // names of the terms this stage's problem has
    int added = 0;
    for (const Term& t : terms) {
      const double m = multiplier(stage, t.name);
      if (m == 0.0) continue;
      bool touches_free = false;
      for (int id : t.pieces) touches_free |= piece_free[id] != 0;
      if (!touches_free) continue;  // constant cost: nothing to gain
      std::vector<double*> ptrs;
      for (int id : t.pieces) {
        ptrs.push_back(params.data() + blocks[pieces[id].block].offset + pieces[id].begin);
        in_problem[id] = 1;
      }
      ceres::LossFunction* loss = m == 1.0 ? nullptr : new ceres::ScaledLoss(nullptr, m, ceres::TAKE_OWNERSHIP);
      problem.AddResidualBlock(t.ceres_cost.get(), loss, ptrs);
      in_stage.insert(t.name);
      ++added;
    }
    // Graduated start: the keypoint terms of this stage whose median distance lies beyond their
    // loss's scale (outside its convex range) get a scale of widen_loss_to_median x that median.
    // Costs read their scale when Ceres evaluates them, so setting it here, after the blocks are
    // added, is in time; every stage sets every term's, so none carries over.
    std::map<std::string, double>& widened = report.loss_scale_multipliers;
    if (stage.widen_loss_to_median > 0.0) {
      for (std::size_t i = 0; i < keypoint_costs.size(); ++i) {
        const KeypointErrorFunction& cost = *keypoint_costs[i];
        if (cost.options().loss == RobustLoss::kNone || !in_stage.count(frame.keypoints[i].name)) continue;
        const Eigen::VectorXd d = cost.distances(params.data());
        std::vector<double> present;
        for (int k = 0; k < d.size(); ++k) {
          if (std::isfinite(d[k])) present.push_back(d[k]);
        }
        if (present.empty()) continue;
        auto mid = present.begin() + static_cast<std::ptrdiff_t>(present.size() / 2);
        std::nth_element(present.begin(), mid, present.end());
        if (*mid > cost.options().loss_scale) {
          widened[frame.keypoints[i].name] = stage.widen_loss_to_median * *mid / cost.options().loss_scale;
        }
      }
    }
    for (Term& t : terms) {
      if (t.keypoints == nullptr) continue;
      const auto it = widened.find(t.name);
      t.keypoints->set_loss_scale_multiplier(it == widened.end() ? 1.0 : it->second);
    }
    if (added == 0) {
      report.skipped = true;
      report.termination = "skipped (no term touches a free parameter)";
      result.stages.push_back(report);
      continue;
    }
    int free_count = 0;
    for (std::size_t id = 0; id < pieces.size(); ++id) {
      if (!in_problem[id]) continue;
      if (piece_free[id]) {
        free_count += pieces[id].size;
      } else {
        problem.SetParameterBlockConstant(params.data() + blocks[pieces[id].block].offset + pieces[id].begin);
      }
    }

    ceres::Solver::Options so;
    so.minimizer_type = ceres::TRUST_REGION;
    so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    so.use_nonmonotonic_steps = options.nonmonotonic_steps;
    // Few unknowns (a body-only problem): dense Cholesky beats the sparse one's bookkeeping.
    so.linear_solver_type =
        free_count <= kDenseBelow ? ceres::DENSE_NORMAL_CHOLESKY : stage.linear_solver.value_or(options.linear_solver);
    so.sparse_linear_algebra_library_type = sparse_library();
    so.initial_trust_region_radius = stage.initial_trust_region_radius;
    // No Jacobi column scaling: LM's damping (diag of J^T J) and the Cholesky solves are
    // invariant to it, and it cost two passes over the Jacobian per iteration (warm 7.85 ->
    // 7.59 ms, cold 23.0 -> 22.5 ms; same iterations and errors).
    so.jacobi_scaling = false;
    so.max_num_iterations = stage.max_iterations;
    if (!widened.empty() && stage.widened_max_iterations > 0) {
      so.max_num_iterations = std::min(stage.max_iterations, stage.widened_max_iterations);
    }
    // The relative-decrease stop is ours (accepted steps only); Ceres' is kept for exact stalls.
    so.function_tolerance = stage.untaken_step_tolerance > 0.0 ? stage.untaken_step_tolerance : 1e-12;
    RelativeDecreaseStop stop(stage.function_tolerance, stage.min_cost_change);
    so.callbacks.push_back(&stop);
    so.gradient_tolerance = stage.gradient_tolerance;
    so.parameter_tolerance = stage.parameter_tolerance;
    so.num_threads = options.num_threads;
    so.logging_type = options.log_progress ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
    so.minimizer_progress_to_stdout = options.log_progress;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    report.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
    previous_widened = !widened.empty();
    report.initial_cost = summary.initial_cost;
    report.final_cost = summary.final_cost;
    report.termination = stop.stopped() ? "Function tolerance reached (an accepted step lowered the cost by <= " +
                                              std::to_string(stage.function_tolerance) + " of it" +
                                              (stage.min_cost_change > 0 ? " or by <= " + std::to_string(stage.min_cost_change) : "") + ")"
                                        : summary.message;
    report.residual_seconds = summary.residual_evaluation_time_in_seconds;
    report.jacobian_seconds = summary.jacobian_evaluation_time_in_seconds;
    report.linear_solver_seconds = summary.linear_solver_time_in_seconds;
    report.residual_blocks = summary.num_residual_blocks_reduced;
    report.parameter_blocks = summary.num_parameter_blocks_reduced;
    report.seconds = seconds_since(stage_start);
    result.stages.push_back(report);
  }

  // ---------------------------------------------------------------- report
  result.params = params;
  for (Term& t : terms) {
    if (t.keypoints != nullptr) t.keypoints->set_loss_scale_multiplier(1.0);  // costs on the stated loss
  }
  for (const Term& t : terms) result.term_costs[t.name] += term_cost(model, t, params);
  for (std::size_t i = 0; i < frame.keypoints.size(); ++i) {
    const auto& cost = keypoint_costs[i];
    if (cost->num_residuals() == 0) result.term_costs[frame.keypoints[i].name] = 0.0;
    const KeypointErrorFunction::Targets x = cost->model_keypoints(params.data());
    result.keypoint_distances[frame.keypoints[i].name] = cost->distances(x);
    result.keypoint_positions[frame.keypoints[i].name] = x;
  }
  for (const SeamTerm& st : frame.seams) {
    if (!result.term_costs.count(st.name)) result.term_costs[st.name] = 0.0;
  }
  for (const PlaneTerm& pt : frame.planes) {
    if (!result.term_costs.count(pt.name)) result.term_costs[pt.name] = 0.0;
  }
  result.total_seconds = seconds_since(start);
  return result;
}

}  // namespace tc
