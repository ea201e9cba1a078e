// JSON objects that name a key twice are refused where we read them: nlohmann (like most
// parsers) keeps the last one without a word, so a file whose two "body25" entries disagree would
// be read as the second. parse_refusing_duplicates() parses text and names the first such key.
#pragma once

#include <set>
#include <string>
#include <vector>

namespace tc {

/// Parses `text` into Json (nlohmann::json or ordered_json); `duplicate` gets the first key that
/// one object names twice (empty: none). Parse errors throw as Json::parse does.
template <class Json>
Json parse_refusing_duplicates(const std::string& text, std::string* duplicate) {
  std::vector<std::set<std::string>> keys;  // per open object, the keys seen so far
  duplicate->clear();
  const typename Json::parser_callback_t callback = [&](int, typename Json::parse_event_t event, Json& parsed) {
    if (event == Json::parse_event_t::object_start) {
      keys.emplace_back();
    } else if (event == Json::parse_event_t::object_end && !keys.empty()) {
      keys.pop_back();
    } else if (event == Json::parse_event_t::key && !keys.empty() && parsed.is_string()) {
      const std::string key = parsed.template get<std::string>();
      if (!keys.back().insert(key).second && duplicate->empty()) *duplicate = key;
    }
    return true;
  };
  return Json::parse(text, callback);
}

}  // namespace tc
