#include "navcal/server/ws_protocol.hpp"

#include <nlohmann/json.hpp>

#include "navcal/api/json_mapping.hpp"
#include "navcal/drivers/formats/json_text.hpp"
#include "navcal/server/version.hpp"

namespace navcal::server::ws {

namespace {
unsigned topic_bit(std::string_view name) {
  if (name == "jobs") return kJobs;
  if (name == "stations") return kStations;
  if (name == "samples") return kSamples;
  return 0;
}

std::string result(const nlohmann::json& id, bool ok, const std::string& error = {}) {
  nlohmann::json j{{"type", "result"}, {"id", id}, {"ok", ok}};
  if (!ok) j["error"] = error;
  return api::to_text(j);
}
}  // namespace

unsigned topic_of_event(std::string_view json_text) {
  const auto j = nlohmann::json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) return 0;
  const auto it = j.find("type");
  if (it == j.end() || !it->is_string()) return 0;
  const auto& type = it->get_ref<const std::string&>();
  if (type == "job.updated" || type == "prompt") return kJobs;
  if (type == "station.updated") return kStations;
  if (type == "sample") return kSamples;
  return 0;
}

std::string hello_message(const Principal& who) {
  return api::to_text({{"type", "hello"},
                       {"version", std::string(version())},
                       {"user", {{"kind", std::string(to_string(who.kind))}, {"name", who.name}, {"role", who.role}}}});
}

ClientReply handle_client_message(std::string_view text, unsigned topics) {
  nlohmann::json j;
  try {
    // A client message is a few keys deep; anything deeper is refused before a tree is built.
    j = drivers::formats::parse_json_text(text, {.max_depth = 8, .max_bytes = text.size()});
  } catch (const drivers::formats::JsonTextError& e) {
    return {result(nullptr, false,
                   std::string(e.what()) + "; send {\"type\":\"subscribe\",\"id\":1,\"topics\":[\"jobs\"]}"),
            topics};
  }
  if (!j.is_object()) return {result(nullptr, false, "a message must be a JSON object with a \"type\""), topics};
  nlohmann::json id = nullptr;
  if (const auto it = j.find("id"); it != j.end()) {
    if (!it->is_number_integer())
      return {result(nullptr, false, "\"id\" must be an integer (it is echoed in the reply)"), topics};
    id = *it;
  }
  const auto type = j.find("type");
  if (type == j.end() || !type->is_string())
    return {result(id, false, "missing \"type\"; the only client message is \"subscribe\""), topics};
  if (*type != "subscribe")
    return {result(id, false, "unknown message type '" + type->get<std::string>() +
                                  "'; the only client message is \"subscribe\""),
            topics};
  const auto list = j.find("topics");
  if (list == j.end() || !list->is_array())
    return {result(id, false, "\"topics\" must be an array of \"jobs\", \"stations\", \"samples\""), topics};
  unsigned next = 0;
  for (const auto& t : *list) {
    const unsigned bit = t.is_string() ? topic_bit(t.get_ref<const std::string&>()) : 0;
    if (bit == 0)
      return {result(id, false, "unknown topic " + api::to_text(t) + "; topics are \"jobs\", \"stations\", \"samples\""),
              topics};
    next |= bit;
  }
  return {result(id, true), next};
}

Outbox::Outbox(std::size_t capacity) : capacity_(capacity == 0 ? 1 : capacity) {}

Outbox::Push Outbox::push(std::string text, bool is_sample) {
  if (q_.size() < capacity_) {
    q_.push_back({std::move(text), is_sample});
    return Push::Queued;
  }
  for (auto it = q_.begin(); it != q_.end(); ++it) {
    if (it->is_sample) {
      q_.erase(it);
      ++dropped_;
      q_.push_back({std::move(text), is_sample});
      return Push::DroppedSample;
    }
  }
  if (is_sample) {
    ++dropped_;
    return Push::DroppedSample;
  }
  return Push::Overflow;
}

std::optional<std::string> Outbox::pop() {
  if (q_.empty()) return std::nullopt;
  std::string s = std::move(q_.front().text);
  q_.pop_front();
  return s;
}

}  // namespace navcal::server::ws
