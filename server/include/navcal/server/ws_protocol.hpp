#pragma once
// The WebSocket protocol of /api/v1/ws without the sockets: topics, the client's
// subscribe messages, and the per-client bounded outbox with its slow-client policy.
// (Schemas ClientMessage / ServerMessage in api/openapi.yaml.)
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <string_view>

#include "navcal/server/auth.hpp"

namespace navcal::server::ws {

/// Topics as a bit set.
enum Topic : unsigned { kJobs = 1u, kStations = 2u, kSamples = 4u };
inline constexpr unsigned kDefaultTopics = kJobs | kStations;

/// The topic bit of an EventBus message ("job.updated" and "prompt" → kJobs, "station.updated" →
/// kStations, "sample" → kSamples) or 0 when the text is not JSON with a known "type".
unsigned topic_of_event(std::string_view json_text);

/// {"type":"hello","version":…,"user":{"kind","name","role"}}.
std::string hello_message(const Principal& who);

/// The reply to one client text message, and the topics afterwards.
struct ClientReply {
  std::string reply;  ///< a "result" message
  unsigned topics;
};
/// Handles a client message; unknown types and malformed JSON give ok:false with an
/// error that says what is accepted. `topics` is the current subscription.
ClientReply handle_client_message(std::string_view text, unsigned topics);

/// Messages waiting to be written to one client.
///
/// Policy for slow clients: at most `capacity` messages wait. When a message arrives
/// and the outbox is full, the oldest waiting "sample" is dropped to make room (live
/// samples are a view; the record is in the database). If no sample is waiting and the
/// new message is itself a sample, the new sample is dropped. If the outbox is full of
/// other messages (job and station updates a client must not miss), push() reports
/// Overflow and the session closes the socket with 1008 (policy violation); the client
/// reconnects and re-reads state over REST.
class Outbox {
 public:
  static constexpr std::size_t kDefaultCapacity = 1024;
  enum class Push { Queued, DroppedSample, Overflow };

  explicit Outbox(std::size_t capacity = kDefaultCapacity);
  Push push(std::string text, bool is_sample);
  bool empty() const { return q_.empty(); }
  std::size_t size() const { return q_.size(); }
  /// Removes and returns the oldest message; nullopt when empty.
  std::optional<std::string> pop();
  std::uint64_t dropped_samples() const { return dropped_; }

 private:
  struct Item {
    std::string text;
    bool is_sample;
  };
  std::size_t capacity_;
  std::deque<Item> q_;
  std::uint64_t dropped_ = 0;
};

}  // namespace navcal::server::ws
