// model_info: loads a .tcm model file with the C++ reader and prints what is
// in it. Exit status 0 when the file is valid, 1 otherwise.
#include <cstdio>
#include <exception>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "io/model_file.h"

namespace {

void print_usage() { std::cerr << "usage: model_info MODEL.tcm\n"; }

/// A manifest value for display: strings without quotes, anything else as JSON.
std::string display(const std::string& json_text) {
  const auto value = nlohmann::ordered_json::parse(json_text);
  return value.is_string() ? value.get<std::string>() : value.dump(2);
}

/// The licence: a top-level "licence" key, else "source"."licence".
std::string licence_of(const tc::ModelFile& file) {
  const auto top = file.extra_fields.find("licence");
  if (top != file.extra_fields.end()) return display(top->second);
  const auto source = file.extra_fields.find("source");
  if (source != file.extra_fields.end()) {
    const auto value = nlohmann::ordered_json::parse(source->second);
    if (value.is_object() && value.contains("licence")) return display(value["licence"].dump());
  }
  return "(not stated)";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "-h" || std::string(argv[1]) == "--help") {
    print_usage();
    return argc == 2 ? 0 : 2;
  }
  const std::string path = argv[1];
  try {
    const tc::ModelContainer container = tc::read_model_container(path);
    const tc::ModelFile file = tc::model_file_from_container(container, path);
    const tc::LbsModel& m = file.model;
    std::cout << "file:        " << path << "\n"
              << "name:        " << file.name << "\n"
              << "vertices:    " << m.num_vertices() << "\n"
              << "faces:       " << m.num_faces() << "\n"
              << "joints:      " << m.num_joints() << "\n"
              << "skin nnz:    " << m.skin_weights.size() << "\n"
              << "identity:    " << m.num_identity() << " components\n"
              << "expression:  " << m.num_expressions() << " units\n"
              << "parameters:  " << m.num_params() << "\n";

    std::cout << "joint names (index: name <- parent):\n";
    for (int j = 0; j < m.num_joints(); ++j) {
      const int p = m.parents[j];
      std::cout << "  " << j << ": " << file.joint_names[j];
      if (p >= 0) std::cout << " <- " << file.joint_names[p];
      std::cout << "\n";
    }
    if (!file.expression_names.empty()) {
      std::cout << "expression names:";
      for (const auto& name : file.expression_names) std::cout << " " << name;
      std::cout << "\n";
    }

    std::cout << "arrays:\n";
    std::size_t total_bytes = 0;
    for (const auto& [name, array] : container.arrays) {
      const std::size_t bytes =
          static_cast<std::size_t>(array.num_elements()) * (array.dtype == tc::ArrayDType::kFloat64 ? 8 : 4);
      total_bytes += bytes;
      std::cout << "  " << name << ": " << tc::dtype_name(array.dtype) << " [";
      for (std::size_t i = 0; i < array.shape.size(); ++i) {
        std::cout << (i ? ", " : "") << array.shape[i];
      }
      std::cout << "] " << bytes << " bytes\n";
    }
    std::cout << "array bytes: " << total_bytes << "\n";

    std::cout << "licence:     " << licence_of(file) << "\n";
    for (const auto& [key, value] : file.extra_fields) {
      if (key == "licence" || key == "expression_names") continue;
      std::cout << key << ": " << display(value) << "\n";
    }
    return 0;
  } catch (const std::exception& error) {
    std::cerr << "model_info: " << error.what() << "\n";
    return 1;
  }
}
