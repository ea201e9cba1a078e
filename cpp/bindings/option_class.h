// Binds an options struct declared from X-lists (util/option_list.h) as a Python class: a typed
// attribute per option with its doc, a keyword constructor that refuses unknown names,
// replace(), to_dict(), __repr__ (the options that differ from the defaults), ==, copy and
// pickle. Values convert through OptionValue<T>, whose errors name the option.
#pragma once

#include <pybind11/pybind11.h>

#include <functional>
#include <type_traits>
#include <string>
#include <vector>

namespace tc::bindings {

namespace py = pybind11;

/// to_python(value) and from_python(handle, where) of one option type; where names the option
/// ("FitOptions.loss") in TypeError / ValueError.
template <class T>
struct OptionValue;

/// Whether T converts as one value (an OptionValue<T> exists); otherwise it is a nested options struct.
template <class T, class = void>
struct has_option_value : std::false_type {};
template <class T>
struct has_option_value<T, std::void_t<decltype(&OptionValue<T>::to_python)>> : std::true_type {};

std::string python_repr(py::handle value);

/// Integral Python numbers (int, numpy integers; not bool) and any real number for doubles.
template <>
struct OptionValue<double> {
  static py::object to_python(double v) { return py::float_(v); }
  static double from_python(py::handle h, const std::string& where);
};
template <>
struct OptionValue<int> {
  static py::object to_python(int v) { return py::int_(v); }
  static int from_python(py::handle h, const std::string& where);
};
template <>
struct OptionValue<bool> {
  static py::object to_python(bool v) { return py::bool_(v); }
  static bool from_python(py::handle h, const std::string& where);
};
template <>
struct OptionValue<std::string> {
  static py::object to_python(const std::string& v) { return py::str(v); }
  static std::string from_python(py::handle h, const std::string& where);
};

/// The options classes bound so far, by C++ type: nested options (FitOptions.icp) use the inner
/// class's to_dict, equality and keyword application.
template <class Options>
class OptionClass {
 public:
  struct Entry {
    std::string name, doc, group;
    std::function<py::object(const Options&)> get;      // the attribute's value
    std::function<py::object(const Options&)> plain;    // to_dict's value (plain Python data)
    std::function<void(Options&, py::handle)> set;      // checked assignment
    std::function<bool(const Options&, const Options&)> equal;
  };

  OptionClass(py::module_& m, const char* name, const char* doc) : cls_(m, name), name_(name), doc_(doc) {
    entries().clear();
  }

  /// The options after this call belong to group `title` (the class doc and option_groups() show it).
  OptionClass& group(const char* title) {
    group_ = title;
    return *this;
  }

  template <class T>
  OptionClass& option(const char* name, T Options::*member, const char* doc) {
    const std::string where = name_ + "." + name;
    Entry e{name, doc, group_,
            [member](const Options& o) { return OptionValue<T>::to_python(o.*member); },
            [member](const Options& o) { return OptionValue<T>::to_python(o.*member); },
            [member, where](Options& o, py::handle h) { o.*member = OptionValue<T>::from_python(h, where); },
            [member](const Options& a, const Options& b) { return a.*member == b.*member; }};
    add(std::move(e));
    return *this;
  }

  /// An options struct inside this one, itself bound with OptionClass<Inner> (set from an
  /// instance or a dict of its options; the attribute is the inner object itself, not a copy).
  template <class Inner>
  OptionClass& nested(const char* name, Inner Options::*member, const char* doc) {
    const std::string where = name_ + "." + name;
    Entry e{name, doc, group_,
            [member](const Options& o) { return py::cast(o.*member); },
            [member](const Options& o) { return OptionClass<Inner>::to_dict(o.*member); },
            [member, where](Options& o, py::handle h) {
              if (py::isinstance<py::dict>(h)) {
                Inner inner;
                OptionClass<Inner>::apply(inner, h.cast<py::dict>());
                o.*member = inner;
              } else if (py::isinstance<Inner>(h)) {
                o.*member = h.cast<Inner>();
              } else {
                throw py::type_error(where + ": expected " + OptionClass<Inner>::class_name() + " or a dict, got " +
                                     python_repr(h));
              }
            },
            [member](const Options& a, const Options& b) { return OptionClass<Inner>::equal(a.*member, b.*member); }};
    entries().push_back(e);
    cls_.def_property(
        name, py::cpp_function([member](Options& o) -> Inner& { return o.*member; }, py::return_value_policy::reference_internal),
        py::cpp_function([set = e.set](Options& o, py::handle h) { set(o, h); }), doc);
    return *this;
  }

  /// option() for plain types, nested() for options structs bound as OptionClass themselves.
  template <class T>
  OptionClass& any(const char* name, T Options::*member, const char* doc) {
    if constexpr (has_option_value<T>::value) {
      return option(name, member, doc);
    } else {
      return nested(name, member, doc);
    }
  }

  /// Defines the constructor, replace, to_dict, repr, ==, copy, pickle, check() (`check`: the C++
  /// checker, which throws std::invalid_argument naming the option; the constructor and replace
  /// run it too) and the class doc.
  void finish(void (*check)(const Options&) = nullptr) {
    if (check != nullptr) {
      cls_.def("check", [check](const Options& o) { check(o); },
               "Raise ValueError naming an option that is out of its range (the solver checks them too).");
    }
    class_name() = name_;
    cls_.def(py::init([check](const py::kwargs& kw) {
               Options o;
               apply(o, kw);
               if (check != nullptr && kw.size() > 0) check(o);
               return o;
             }),
             "Options with the defaults, changed by keyword (an unknown name or a value out of range is an error).");
    cls_.def("replace", [check](const Options& o, const py::kwargs& kw) {
      Options copy = o;
      apply(copy, kw);
      if (check != nullptr) check(copy);
      return copy;
    }, "A copy with the given options changed (checked like the constructor).");
    cls_.def("to_dict", &OptionClass::to_dict, "Every option by name, as plain Python values.");
    cls_.def("__repr__", &OptionClass::repr);
    cls_.def("__eq__", [](const Options& a, py::object b) { return py::isinstance<Options>(b) && equal(a, b.cast<Options>()); });
    cls_.attr("__hash__") = py::none();
    cls_.def("__copy__", [](const Options& o) { return o; });
    cls_.def("__deepcopy__", [](const Options& o, py::handle) { return o; }, py::arg("memo"));
    cls_.def(py::pickle([](const Options& o) { return to_dict(o); },
                        [](const py::dict& d) {
                          Options o;
                          apply(o, d);
                          return o;
                        }));
    cls_.def_static("option_groups", [] {
      py::dict groups;
      for (const Entry& e : entries()) {
        if (!groups.contains(e.group)) groups[py::str(e.group)] = py::list();
        groups[py::str(e.group)].template cast<py::list>().append(e.name);
      }
      return groups;
    }, "Option names by group.");
    std::string doc = doc_ + "\n\nOptions by group (each attribute has its own doc):";
    std::string last;
    for (const Entry& e : entries()) {
      if (e.group != last) doc += "\n  " + e.group + ":";
      doc += (e.group != last ? " " : ", ") + e.name;
      last = e.group;
    }
    cls_.attr("__doc__") = doc;
  }

  static py::dict to_dict(const Options& o) {
    py::dict d;
    for (const Entry& e : entries()) d[py::str(e.name)] = e.plain(o);
    return d;
  }

  static bool equal(const Options& a, const Options& b) {
    for (const Entry& e : entries()) {
      if (!e.equal(a, b)) return false;
    }
    return true;
  }

  /// Sets the options named in `kw`; TypeError for a name that is no option.
  static void apply(Options& o, const py::dict& kw) {
    for (auto item : kw) {
      const std::string key = py::str(item.first);
      const Entry* e = find(key);
      if (e == nullptr) throw py::type_error(class_name() + ": unknown option '" + key + "'" + suggestion(key));
      e->set(o, item.second);
    }
  }

  static std::string repr(const Options& o) {
    const Options defaults;
    std::string out = class_name() + "(";
    bool first = true;
    for (const Entry& e : entries()) {
      if (e.equal(o, defaults)) continue;
      out += (first ? "" : ", ") + e.name + "=" + py::repr(e.get(o)).template cast<std::string>();
      first = false;
    }
    return out + ")";
  }

  static std::string& class_name() {
    static std::string name;
    return name;
  }

 private:
  static std::vector<Entry>& entries() {
    static std::vector<Entry> list;
    return list;
  }

  static const Entry* find(const std::string& name) {
    for (const Entry& e : entries()) {
      if (e.name == name) return &e;
    }
    return nullptr;
  }

  /// " (did you mean 'x'?)" for the closest name within two edits, else the empty string.
  static std::string suggestion(const std::string& key);

  void add(Entry e) {
    entries().push_back(e);
    cls_.def_property(
        e.name.c_str(), py::cpp_function([get = e.get](const Options& o) { return get(o); }),
        py::cpp_function([set = e.set](Options& o, py::handle h) { set(o, h); }), e.doc.c_str());
  }

  py::class_<Options> cls_;
  std::string name_, doc_, group_;
};

std::size_t edit_distance(const std::string& a, const std::string& b);

template <class Options>
std::string OptionClass<Options>::suggestion(const std::string& key) {
  const Entry* best = nullptr;
  std::size_t best_distance = 3;
  for (const Entry& e : entries()) {
    const std::size_t d = edit_distance(key, e.name);
    if (d < best_distance) {
      best_distance = d;
      best = &e;
    }
  }
  return best == nullptr ? "" : " (did you mean '" + best->name + "'?)";
}

}  // namespace tc::bindings
