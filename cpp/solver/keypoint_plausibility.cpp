#include "solver/keypoint_plausibility.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "solver/fit_error.h"

namespace tc {
namespace {

bool seen(const KeypointSet& s, int k) {
  return k < s.confidences.size() && s.confidences[k] > 0 && s.targets.row(k).allFinite();
}

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  const double hi = v[h];
  if (v.size() % 2) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + h));
}

Eigen::Vector3d median_point(const std::vector<Eigen::Vector3d>& p) {
  Eigen::Vector3d m;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> c(p.size());
    for (std::size_t i = 0; i < p.size(); ++i) c[i] = p[i][a];
    m[a] = median(c);
  }
  return m;
}

double median_radius(const std::vector<Eigen::Vector3d>& p) {
  const Eigen::Vector3d centre = median_point(p);
  std::vector<double> d(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) d[i] = (p[i] - centre).norm();
  return median(d);
}

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

std::string general(double v) {
  std::ostringstream s;
  s.precision(v >= 10 && v < 1e6 ? 7 : 3);
  s << v;
  return s.str();
}

/// A ratio to the model: 3.28, 9.63, 963.
std::string ratio_text(double v) {
  if (v >= 100) return std::to_string(static_cast<long>(std::lround(v)));
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}

/// A unit's factor as a user types it: 3.281, 10, 39.37, 1000.
std::string factor_text(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return v >= 100 ? std::to_string(static_cast<long>(std::lround(v))) : s.str();
}

void judge_bones(const FitModel::KeypointConvention& c, const KeypointSet& s, SetPlausibility* out) {
  std::vector<double> logr, long_logr;
  std::vector<int> which;
  for (std::size_t b = 0; b < c.bones.size(); ++b) {
    const auto [i, j] = c.bones[b];
    if (!seen(s, i) || !seen(s, j) || !(c.bone_length[b] > 0)) continue;
    const double observed = (s.targets.row(j) - s.targets.row(i)).norm();
    logr.push_back(std::log(std::max(observed, 1e-12) / c.bone_length[b]));
    which.push_back(static_cast<int>(b));
    if (c.bone_length[b] >= kMinScaleBoneM) long_logr.push_back(logr.back());
  }
  out->bones = static_cast<int>(logr.size());
  if (out->bones < kMinBones) return;
  const double centre = median(logr);
  if (static_cast<int>(long_logr.size()) >= kMinScaleBones) out->scale = std::exp(median(long_logr));
  std::vector<double> dev(logr.size());
  for (std::size_t i = 0; i < logr.size(); ++i) dev[i] = std::abs(logr[i] - centre);
  out->dispersion = median(dev);
  std::vector<int> order(dev.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return dev[a] > dev[b]; });
  for (std::size_t r = 0; r < order.size() && r < 3; ++r) {
    const int b = which[order[r]];
    const auto [i, j] = c.bones[b];
    const double observed = std::exp(logr[order[r]]) * c.bone_length[b];
    out->worst.push_back(c.joints[i] + "-" + c.joints[j] + " " + fixed(observed * 1e3, 0) + " mm (model " +
                         fixed(c.bone_length[b] * std::exp(centre) * 1e3, 0) + ")");
  }
}

/// The dispersion of convention c's bones over the set's points, read in reverse order when
/// `reversed` (NaN: fewer than kMinLayoutBones seen bones).
double bone_dispersion(const FitModel::KeypointConvention& c, const KeypointSet& s, bool reversed) {
  const int k = static_cast<int>(s.targets.rows());
  std::vector<double> logr;
  for (std::size_t b = 0; b < c.bones.size(); ++b) {
    int i = c.bones[b].first, j = c.bones[b].second;
    if (reversed) i = k - 1 - i, j = k - 1 - j;
    if (i < 0 || j < 0 || i >= k || j >= k || !seen(s, i) || !seen(s, j) || !(c.bone_length[b] > 0)) continue;
    logr.push_back(std::log(std::max((s.targets.row(j) - s.targets.row(i)).norm(), 1e-12) / c.bone_length[b]));
  }
  if (static_cast<int>(logr.size()) < kMinLayoutBones) return std::numeric_limits<double>::quiet_NaN();
  const double centre = median(logr);
  for (double& v : logr) v = std::abs(v - centre);
  return median(logr);
}

/// Another reading of the set's points whose bones agree far better than its own: another
/// convention of its group with as many points, or its own in reverse order.
void judge_layouts(const FitModel& model, const FitModel::KeypointConvention& c, const KeypointSet& s,
                   SetPlausibility* out) {
  const double given = bone_dispersion(c, s, false);
  if (!std::isfinite(given)) return;
  auto consider = [&](const std::string& label, double d) {
    if (std::isfinite(d) && d < kBetterLayoutRatio * given && given - d > kBetterLayoutMargin &&
        (!std::isfinite(out->better_dispersion) || d < out->better_dispersion)) {
      out->better_layout = label;
      out->better_dispersion = d;
      out->given_dispersion = given;
    }
  };
  for (const FitModel::KeypointConvention& other : model.keypoint_conventions) {
    if (other.name != c.name && other.group == c.group && other.indptr.size() == c.indptr.size()) {
      consider(other.name, bone_dispersion(other, s, false));
    }
  }
  consider("reversed", bone_dispersion(c, s, true));
}

void judge_spread(const FitModel::KeypointConvention& c, const KeypointSet& s, SetPlausibility* out) {
  std::vector<Eigen::Vector3d> own, rest;
  for (int k = 0; k < s.targets.rows(); ++k) {
    if (!seen(s, k) || k >= static_cast<int>(c.rest.size())) continue;
    own.push_back(s.targets.row(k).transpose());
    rest.push_back(c.rest[k]);
  }
  if (static_cast<int>(own.size()) < kMinBones) return;
  const double model = median_radius(rest);
  if (model > 0) out->spread_scale = median_radius(own) / model;
}

void find_strays(const FitModel::KeypointConvention& c, const KeypointSet& s, SetPlausibility* out) {
  std::vector<Eigen::Vector3d> p;
  std::vector<int> at;
  for (int k = 0; k < s.targets.rows(); ++k) {
    if (!seen(s, k)) continue;
    p.push_back(s.targets.row(k).transpose());
    at.push_back(k);
  }
  if (p.size() < 3) return;
  const double scale = std::isfinite(out->scale) ? out->scale : std::isfinite(out->spread_scale) ? out->spread_scale : 1.0;
  const double limit = kStrayExtent * c.extent_hi * scale;
  const Eigen::Vector3d centre = median_point(p);
  std::vector<int> far;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if ((p[i] - centre).norm() > limit) far.push_back(at[i]);
  }
  // More than a quarter far away is no stray: the set is spread out (a unit), judged above.
  if (far.size() <= std::max<std::size_t>(1, p.size() / 4)) out->stray = far;
}

/// How many seen points of `a` are exactly a seen point of `b`.
int same_points(const KeypointSet& a, const KeypointSet& b) {
  int n = 0;
  for (int i = 0; i < a.targets.rows(); ++i) {
    if (!seen(a, i)) continue;
    for (int j = 0; j < b.targets.rows(); ++j) {
      if (seen(b, j) && (a.targets.row(i) - b.targets.row(j)).cwiseAbs().maxCoeff() < 1e-9) {
        ++n;
        break;
      }
    }
  }
  return n;
}

int seen_count(const KeypointSet& s) {
  int n = 0;
  for (int k = 0; k < s.targets.rows(); ++k) n += seen(s, k) ? 1 : 0;
  return n;
}

/// " (these look like feet: divide by 3.281)" for a scale near a unit's factor, " (centimetres?
/// divide by 100)" for one within 2.5 x of it, else empty.
std::string unit_guess(double scale) {
  const std::pair<const char*, double> units[] = {{"decimetres", 10.0}, {"feet", 1 / 0.3048}, {"inches", 1 / 0.0254},
                                                  {"centimetres", 100.0}, {"millimetres", 1000.0}};
  double best = std::numeric_limits<double>::infinity();
  std::string text;
  for (const auto& [unit, factor] : units) {
    for (const bool divided : {false, true}) {
      const double off = std::abs(std::log(divided ? scale * factor : scale / factor));
      if (off >= best) continue;
      best = off;
      const std::string f = factor_text(factor);
      if (off < std::log(1.15)) {
        text = divided ? " (these look divided by " + f + " once too often: multiply by " + f + ")"
                       : std::string(" (these look like ") + unit + ": divide by " + f + ")";
      } else if (off < std::log(2.5)) {
        text = divided ? " (divided by " + f + " too often? multiply by " + f + ")"
                       : std::string(" (") + unit + "? divide by " + f + ")";
      } else {
        text.clear();
      }
    }
  }
  return text;
}

}  // namespace

std::string layout_problem(const std::string& name, const SetPlausibility& p) {
  std::string worst;
  for (const std::string& w : p.worst) worst += (worst.empty() ? "" : "; ") + w;
  return "the bone lengths disagree with each other (spread " + fixed(p.dispersion, 2) +
         " in log ratio over " + std::to_string(p.bones) + " bones): these points do not look like " + name +
         "'s layout or order (another convention's points, a layout misread such as BODY_25 for BODY_25B, or a "
         "hand reversed?); worst: " + worst;
}

std::string layout_warning(const std::string& name, const SetPlausibility& p) {
  if (p.better_layout.empty()) return "";
  const std::string spreads = " (spread of their bone lengths " + fixed(p.better_dispersion, 2) + " read so, " +
                              fixed(p.given_dispersion, 2) + " as given)";
  if (p.better_layout == "reversed") {
    return "keypoints[" + name + "]: these look like " + name + "'s points in reverse order" + spreads +
           ": the fit takes them as given; reverse them if so";
  }
  return "keypoints[" + name + "]: these look like " + p.better_layout + " points, not " + name + spreads +
         ": the fit takes them as " + name + "; give them as " + p.better_layout + " if so (a layout misread?)";
}

std::string set_problem(const std::string& name, const std::string& group, const SetPlausibility& p) {
  const std::string at = "keypoints[" + name + "]: ";
  const double lo = group == "body" ? kMinBodyScale : kMinScale, hi = group == "body" ? kMaxBodyScale : kMaxScale;
  // A unit scales every bone alike: bones that disagree (or agree in another reading) are no unit.
  const bool agree = !(p.dispersion > kMaxDispersion) && p.better_layout.empty();
  if (agree && std::isfinite(p.scale) && !(p.scale >= lo && p.scale <= hi)) {
    return at + "bones are " + ratio_text(p.scale) + " x the model's (" + std::to_string(p.bones) +
           " bones): keypoints must be in metres" + unit_guess(p.scale);
  }
  // The spread judges sets without enough bones closely, the others only coarsely (a pose
  // changes a body's spread 2x; garbage 100 x): points no bone can speak for.
  const bool bones = std::isfinite(p.scale);
  const double spread_lo = bones ? kMinCoarseSpreadScale : kMinSpreadScale;
  const double spread_hi = bones ? kMaxCoarseSpreadScale : kMaxSpreadScale;
  if (std::isfinite(p.spread_scale) && !(p.spread_scale >= spread_lo && p.spread_scale <= spread_hi)) {
    return at + "spread over " + ratio_text(p.spread_scale) + " x the model's: keypoints must be in metres" +
           unit_guess(p.spread_scale);
  }
  return "";
}

SetPlausibility judge_set(const FitModel& model, const KeypointSet& set) {
  SetPlausibility out;
  const FitModel::KeypointConvention* c = model.convention(set.name);
  if (c == nullptr || static_cast<int>(c->indptr.size()) - 1 != set.targets.rows()) return out;
  judge_bones(*c, set, &out);
  judge_layouts(model, *c, set, &out);
  judge_spread(*c, set, &out);
  find_strays(*c, set, &out);
  return out;
}

std::vector<std::string> check_keypoint_sets(const FitModel& model, std::vector<KeypointSet>* sets) {
  std::vector<std::string> warnings;
  for (KeypointSet& s : *sets) {
    const SetPlausibility p = judge_set(model, s);
    const std::string problem = set_problem(s.name, s.group, p);
    if (!problem.empty()) throw FitError(problem);
    const std::string layout = layout_warning(s.name, p);
    if (!layout.empty()) warnings.push_back(layout);
    if (p.stray.empty()) continue;
    std::string which;
    for (int k : p.stray) which += (which.empty() ? "" : ", ") + std::to_string(k);
    warnings.push_back("keypoints[" + s.name + "]: point" + (p.stray.size() > 1 ? "s " : " ") + which +
                       " far from the others (stray detection" + (p.stray.size() > 1 ? "s" : "") +
                       "?) left out of the fit");
    for (int k : p.stray) s.confidences[k] = 0.0;
  }
  for (std::size_t i = 0; i < sets->size(); ++i) {
    for (std::size_t j = i + 1; j < sets->size(); ++j) {
      const KeypointSet &a = (*sets)[i], &b = (*sets)[j];
      if (a.group == "hands" && b.group == "hands") continue;  // fix_hand_sides settles a hand given twice
      const int n = same_points(a, b);
      if (n >= 4 && 2 * n >= std::min(seen_count(a), seen_count(b))) {
        throw FitError("keypoints[" + a.name + "] and keypoints[" + b.name + "]: " + std::to_string(n) +
                       " of their points are the same: one set of points given under two conventions' names? Give "
                       "each under its own convention once");
      }
    }
  }
  return warnings;
}

}  // namespace tc
