#include "io/ply_reader.h"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

namespace tc {
namespace {

struct Property {
  std::string name, type;
  int size = 0;
  bool is_list = false;
};

struct Element {
  std::string name;
  std::int64_t count = 0;
  std::vector<Property> properties;
};

int type_size(const std::string& t) {
  static const std::map<std::string, int> sizes{
      {"char", 1}, {"uchar", 1}, {"int8", 1}, {"uint8", 1}, {"short", 2}, {"ushort", 2}, {"int16", 2},
      {"uint16", 2}, {"int", 4}, {"uint", 4}, {"int32", 4}, {"uint32", 4}, {"float", 4}, {"float32", 4},
      {"double", 8}, {"float64", 8}};
  const auto it = sizes.find(t);
  return it == sizes.end() ? 0 : it->second;
}

/// One binary scalar as double (byte order swapped when the file's differs).
double binary_value(const unsigned char* p, const std::string& t, bool swap) {
  unsigned char b[8];
  const int n = type_size(t);
  for (int i = 0; i < n; ++i) b[i] = swap ? p[n - 1 - i] : p[i];
  if (t == "char" || t == "int8") return static_cast<double>(*reinterpret_cast<const std::int8_t*>(b));
  if (t == "uchar" || t == "uint8") return static_cast<double>(b[0]);
  if (t == "short" || t == "int16") { std::int16_t v; std::memcpy(&v, b, 2); return v; }
  if (t == "ushort" || t == "uint16") { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
  if (t == "int" || t == "int32") { std::int32_t v; std::memcpy(&v, b, 4); return v; }
  if (t == "uint" || t == "uint32") { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
  if (t == "float" || t == "float32") { float v; std::memcpy(&v, b, 4); return v; }
  double v;
  std::memcpy(&v, b, 8);
  return v;
}

bool little_endian_host() {
  const std::uint16_t one = 1;
  return *reinterpret_cast<const unsigned char*>(&one) == 1;
}

}  // namespace

PointCloud read_ply_cloud(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw PlyError(path + ": cannot be opened");
  auto fail = [&](const std::string& field, const std::string& what) -> PlyError {
    return PlyError(path + ": " + field + ": " + what);
  };
  std::string line;
  if (!std::getline(in, line) || line.substr(0, 3) != "ply") throw fail("header", "not a PLY file (no 'ply' line)");
  std::string format;
  std::vector<Element> elements;
  PointCloud cloud;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "end_header") break;
    if (word == "format") {
      ls >> format;
    } else if (word == "comment") {
      std::string tag, what;
      ls >> tag >> what;
      if (tag == "totalcapture" && what == "sensor_centre") {
        Eigen::Vector3d c;
        if (!(ls >> c[0] >> c[1] >> c[2])) throw fail("comment sensor_centre", "expected 3 numbers");
        cloud.sensor_centres.push_back(c);
      }
    } else if (word == "element") {
      Element e;
      if (!(ls >> e.name >> e.count) || e.count < 0) throw fail("element", "expected a name and a count");
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) throw fail("property", "before any element");
      Property p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string count_type, item_type;
        ls >> count_type >> item_type >> p.name;
        p.is_list = true;
        p.type = item_type;
      } else {
        p.type = t;
        ls >> p.name;
        p.size = type_size(t);
        if (p.size == 0) throw fail("property " + p.name, "unknown type '" + t + "'");
      }
      elements.back().properties.push_back(p);
    } else if (word != "obj_info" && !word.empty()) {
      throw fail("header", "unexpected line '" + line + "'");
    }
  }
  if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian") {
    throw fail("format", "expected ascii, binary_little_endian or binary_big_endian, got '" + format + "'");
  }
  const bool swap = (format == "binary_little_endian") != little_endian_host() && format != "ascii";
  // Skip elements before the vertices (fixed-size ones only).
  std::size_t v = 0;
  while (v < elements.size() && elements[v].name != "vertex") {
    for (const Property& p : elements[v].properties) {
      if (p.is_list) throw fail("element " + elements[v].name, "list properties before the vertices are not supported");
    }
    if (format == "ascii") {
      for (std::int64_t i = 0; i < elements[v].count; ++i) std::getline(in, line);
    } else {
      int row = 0;
      for (const Property& p : elements[v].properties) row += p.size;
      in.seekg(static_cast<std::streamoff>(row) * elements[v].count, std::ios::cur);
    }
    ++v;
  }
  if (v == elements.size()) throw fail("element vertex", "missing");
  const Element& ve = elements[v];
  std::map<std::string, int> col;
  int row_bytes = 0;
  std::vector<int> offsets;
  for (std::size_t k = 0; k < ve.properties.size(); ++k) {
    if (ve.properties[k].is_list) throw fail("element vertex", "list properties are not supported");
    col[ve.properties[k].name] = static_cast<int>(k);
    offsets.push_back(row_bytes);
    row_bytes += ve.properties[k].size;
  }
  for (const char* need : {"x", "y", "z"}) {
    if (!col.count(need)) throw fail("element vertex", std::string("no property ") + need);
  }
  const bool normals = col.count("nx") && col.count("ny") && col.count("nz");
  const bool sensor = col.count("sensor_index") > 0;
  const std::int64_t n = ve.count;
  cloud.points.resize(n, 3);
  if (normals) cloud.normals.resize(n, 3);
  if (sensor) cloud.sensor_of_point.resize(n);
  std::vector<double> values(ve.properties.size());
  std::vector<unsigned char> buffer(static_cast<std::size_t>(row_bytes));
  for (std::int64_t i = 0; i < n; ++i) {
    if (format == "ascii") {
      if (!std::getline(in, line)) throw fail("vertex " + std::to_string(i), "file ends early");
      std::istringstream ls(line);
      for (double& x : values) {
        if (!(ls >> x)) throw fail("vertex " + std::to_string(i), "expected " + std::to_string(values.size()) + " numbers");
      }
    } else {
      if (!in.read(reinterpret_cast<char*>(buffer.data()), row_bytes)) {
        throw fail("vertex " + std::to_string(i), "file ends early (" + std::to_string(n) + " vertices declared)");
      }
      for (std::size_t k = 0; k < values.size(); ++k) {
        values[k] = binary_value(buffer.data() + offsets[k], ve.properties[k].type, swap);
      }
    }
    cloud.points.row(i) << values[col["x"]], values[col["y"]], values[col["z"]];
    if (normals) cloud.normals.row(i) << values[col["nx"]], values[col["ny"]], values[col["nz"]];
    if (sensor) cloud.sensor_of_point[i] = static_cast<std::int32_t>(values[col["sensor_index"]]);
  }
  if (sensor && cloud.sensor_centres.empty()) cloud.sensor_of_point.clear();  // indices into nothing
  if (!sensor && cloud.sensor_centres.size() > 1) {
    throw fail("sensor_centre", "several sensor centres but no per-vertex sensor_index");
  }
  try {
    cloud.check();
  } catch (const std::invalid_argument& e) {
    throw fail("vertex", e.what());
  }
  return cloud;
}

}  // namespace tc
