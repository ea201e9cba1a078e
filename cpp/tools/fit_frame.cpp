// fit_frame: fit a model (Frank, stitched, or Adam, learned) to one frame file of 3D keypoints, no
// Python needed. Same core and defaults as totalcapture.fit_frame, so both
// give the same result on the same file.
//
//   fit_frame --model frank.tcm --frame F.json [--cloud C.ply] [--out R.json] [--mesh out.obj] [--threads N]
//
// With --cloud, the keypoint fit is followed by ICP against the cloud (same
// defaults as totalcapture.fit_frame's IcpOptions); a cloud that cannot be
// used leaves the keypoint fit, with a warning.
//
// Exit codes: 0 fitted, 2 bad arguments, 3 unreadable or invalid input,
// 4 the frame cannot be fitted (too few keypoints).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "io/fit_model_file.h"
#include "io/json_duplicates.h"
#include "io/model_file.h"
#include "io/ply_reader.h"
#include "model/frank_model.h"
#include "solver/frank_fit.h"
#include "solver/icp_fit.h"
#include "solver/model_fit.h"

namespace {

using Json = nlohmann::json;

struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

int usage(const std::string& why) {
  std::cerr << "fit_frame: " << why << "\n"
            << "usage: fit_frame --model M.tcm --frame F.json [--cloud C.ply] [--out R.json] [--mesh OUT.obj] [--threads N]\n"
            << "Fits the model (Frank or Adam, by the file's kind) to the frame's 3D keypoints (data_schema/frame.schema.json) and\n"
            << "writes the fit result (data_schema/fit_result.schema.json), by default to F.fit.json.\n"
            << "--cloud adds ICP against a PLY point cloud (metres; normals, sensor centres optional).\n";
  return 2;
}

void write_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    if (!out) throw InputError(path + ": cannot be written");
  }
  std::filesystem::rename(tmp, path);
}

std::vector<tc::FrankKeypointSet> read_frame(const std::string& path, const tc::FitModel& model) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot be opened");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  Json frame;
  std::string duplicate;
  try {
    frame = tc::parse_refusing_duplicates<Json>(text, &duplicate);
  } catch (const Json::exception& e) {
    throw InputError(path + ": not valid JSON: " + e.what());
  }
  if (!duplicate.empty()) throw InputError(path + ": key '" + duplicate + "' appears twice in one object");
  auto field = [&](const char* name) -> const Json& {
    if (!frame.is_object() || !frame.contains(name)) throw InputError(path + ": " + name + ": missing");
    return frame[name];
  };
  if (field("format") != "totalcapture-frame") throw InputError(path + ": format: expected \"totalcapture-frame\"");
  const std::string units = field("units").is_string() ? field("units").get<std::string>() : "";
  const double scale = units == "metre" ? 1.0 : units == "centimetre" ? 0.01 : units == "millimetre" ? 0.001 : -1.0;
  if (scale < 0) throw InputError(path + ": units: expected metre, centimetre or millimetre");
  const Json& kps = field("keypoints");
  if (!kps.is_object() || kps.empty()) throw InputError(path + ": keypoints: expected an object of conventions");
  std::vector<tc::FrankKeypointSet> sets;
  for (const auto& item : kps.items()) {
    const tc::FitModel::KeypointConvention* conv = model.convention(item.key());
    if (conv == nullptr) {
      std::string known;
      for (const auto& c : model.keypoint_conventions) known += (known.empty() ? "" : ", ") + c.name;
      throw InputError(path + ": keypoints/" + item.key() + ": unknown convention; known: " + known);
    }
    const int k = static_cast<int>(conv->indptr.size()) - 1;
    const std::string where = path + ": keypoints/" + item.key();
    if (!item.value().is_array() || static_cast<int>(item.value().size()) != k) {
      throw InputError(where + ": expected " + std::to_string(k) + " keypoints");
    }
    tc::FrankKeypointSet s;
    s.name = conv->name;
    s.group = conv->group;
    s.torso = conv->torso;
    s.regressor.row_begin.assign(conv->indptr.begin(), conv->indptr.end());
    s.regressor.point_ids = conv->ids;
    s.regressor.weights = conv->weights;
    s.targets = tc::KeypointErrorFunction::Targets::Zero(k, 3);
    s.confidences = Eigen::VectorXd::Zero(k);
    for (int i = 0; i < k; ++i) {
      const Json& row = item.value()[i];
      if (row.is_null()) continue;
      if (!row.is_array() || row.size() != 4) throw InputError(where + "/" + std::to_string(i) + ": expected [x, y, z, confidence] or null");
      bool ok = true;
      double v[4];
      for (int c = 0; c < 4; ++c) {
        ok = ok && row[c].is_number();
        v[c] = ok ? row[c].get<double>() : NAN;
        ok = ok && std::isfinite(v[c]);
      }
      if (ok && v[3] > 1.0) {
        throw InputError(where + "/" + std::to_string(i) + ": confidences must be in [0, 1], got " + std::to_string(v[3]));
      }
      if (!ok || !(v[3] > 0)) continue;  // NaN, null or confidence 0: missing
      for (int c = 0; c < 3; ++c) s.targets(i, c) = v[c] * scale;
      s.confidences[i] = v[3];
    }
    sets.push_back(std::move(s));  // units, layout and stray points: the core's checks (keypoint_plausibility)
  }
  return sets;
}

Json result_json(const tc::FitModel& model, const tc::FrameResult& r,
                 const std::string& model_path, const std::string& frame_path, std::vector<double>* vertices) {
  Json out = {{"format", "totalcapture-fit-result"}, {"format_version", {1, 0}}, {"units", "metre"},
              {"model", model_path}, {"frame", frame_path}};
  Json params = Json::object();
  for (const tc::ParameterBlock& b : model.blocks()) {
    params[b.name] = std::vector<double>(r.params.data() + b.offset, r.params.data() + b.offset + b.size);
  }
  out["parameters"] = params;
  out["term_costs"] = r.term_costs;
  std::vector<std::int32_t> all(model.num_mesh_vertices());
  for (int i = 0; i < model.num_mesh_vertices(); ++i) all[i] = i;
  vertices->assign(3 * all.size(), 0.0);
  model.evaluate(r.params.data(), all, vertices->data(), nullptr);
  // The solver's own keypoints and distances, under the names they were given under (a hand given
  // on the wrong side is fitted as the other: FrameResult::input_changes).
  Json kps = Json::object();
  for (const auto& kv : r.keypoint_positions) {
    Json fitted = Json::array(), resid = Json::array();
    const Eigen::VectorXd& d = r.keypoint_distances.at(kv.first);
    int missing = 0;
    for (int k = 0; k < kv.second.rows(); ++k) {
      fitted.push_back({kv.second(k, 0), kv.second(k, 1), kv.second(k, 2)});
      if (std::isfinite(d[k])) {
        resid.push_back(d[k]);
      } else {
        resid.push_back(nullptr);
        ++missing;
      }
    }
    kps[kv.first] = {{"fitted", fitted}, {"residual_m", resid}, {"missing", missing}};
  }
  out["keypoints"] = kps;
  out["input_changes"] = r.input_changes;
  out["warnings"] = r.warnings;
  Json checks = Json::object();
  for (const auto& kv : r.checks) {
    if (std::isfinite(kv.second)) checks[kv.first] = kv.second;
  }
  out["checks"] = checks;
  Json it = Json::object();
  for (const tc::StageReport& st : r.stages) it[st.name] = st.iterations;
  out["iterations"] = it;
  out["seconds"] = r.total_seconds;
  return out;
}

void write_obj(const std::string& path, const std::vector<double>& v, const tc::FitModel& model,
               const std::vector<std::int32_t>& faces) {
  std::ostringstream o;
  o.precision(9);
  for (std::size_t i = 0; i < v.size(); i += 3) o << "v " << v[i] << ' ' << v[i + 1] << ' ' << v[i + 2] << '\n';
  for (std::size_t f = 0; f < faces.size(); f += 3) {
    o << "f " << faces[f] + 1 << ' ' << faces[f + 1] + 1 << ' ' << faces[f + 2] + 1 << '\n';
  }
  (void)model;
  write_atomic(path, o.str());
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> args;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") return usage("help"), 0;
    if (a.rfind("--", 0) != 0 || i + 1 >= argc) return usage("unexpected argument " + a);
    if (a != "--model" && a != "--frame" && a != "--out" && a != "--mesh" && a != "--threads" && a != "--cloud") {
      return usage("unknown option " + a);
    }
    args[a] = argv[++i];
  }
  if (!args.count("--model")) return usage("--model is required");
  if (!args.count("--frame")) return usage("--frame is required");
  const std::string frame_path = args["--frame"];
  std::string out_path = args.count("--out") ? args["--out"] : frame_path;
  if (!args.count("--out")) {
    const auto dot = out_path.rfind(".json");
    out_path = (dot == std::string::npos ? out_path : out_path.substr(0, dot)) + ".fit.json";
  }
  tc::FrankFitOptions options;
  if (args.count("--threads")) {
    try {
      options.num_threads = std::stoi(args["--threads"]);
    } catch (...) {
      return usage("--threads: expected an integer");
    }
    if (options.num_threads < 1) return usage("--threads: expected >= 1");
  }
  try {
    const std::shared_ptr<const tc::FitModel> model = tc::load_fit_model(args["--model"]);
    const std::vector<tc::FrankKeypointSet> sets = read_frame(frame_path, *model);
    tc::FrameResult r;
    tc::IcpReport icp;
    const bool with_cloud = args.count("--cloud") > 0;
    tc::PointCloud cloud;
    if (with_cloud) cloud = tc::read_ply_cloud(args["--cloud"]);
    r = tc::fit_model(model, sets, Eigen::VectorXd::Zero(model->num_params()), options, with_cloud ? &cloud : nullptr,
                      &icp);
    std::vector<double> vertices;
    Json out = result_json(*model, r, args["--model"], frame_path, &vertices);
    if (with_cloud) {
      Json searches = Json::array();
      for (const tc::IcpSearchReport& s : icp.searches) {
        searches.push_back({{"threshold_m", s.threshold_m}, {"candidates", s.candidates}, {"pairs", s.pairs}, {"reverse_pairs", s.reverse_pairs},
                            {"mean_distance_m", s.mean_distance_m}, {"iterations", s.iterations}});
      }
      out["icp"] = {{"applied", icp.applied}, {"skipped_reason", icp.skipped_reason}, {"warnings", icp.warnings},
                    {"points_in", icp.points_in}, {"points_used", icp.points_used},
                    {"kd_tree_seconds", icp.kd_tree_seconds}, {"query_seconds", icp.query_seconds},
                    {"solve_seconds", icp.solve_seconds}, {"searches", searches}};
      for (const std::string& w : icp.warnings) std::cerr << "fit_frame: warning: " << w << "\n";
      if (!icp.applied) std::cerr << "fit_frame: warning: ICP not applied: " << icp.skipped_reason << "\n";
    }
    for (const std::string& w : r.input_changes) std::cerr << "fit_frame: warning: " << w << "\n";
    for (const std::string& w : r.warnings) std::cerr << "fit_frame: warning: " << w << "\n";
    write_atomic(out_path, out.dump(1));
    std::cout << frame_path << ": fitted in " << static_cast<int>(r.total_seconds * 1000) << " ms; result "
              << out_path << "\n";
    if (args.count("--mesh")) {
      const tc::RowMatrixX3i& f = model->mesh_faces();
      const std::vector<std::int32_t> faces(f.data(), f.data() + f.size());
      write_obj(args["--mesh"], vertices, *model, faces);
      std::cout << "  mesh " << args["--mesh"] << "\n";
    }
    return 0;
  } catch (const tc::FitError& e) {
    std::cerr << "fit_frame: " << frame_path << ": cannot fit: " << e.what() << "\n";
    return 4;
  } catch (const std::exception& e) {
    std::cerr << "fit_frame: " << e.what() << "\n";
    return 3;
  }
}
