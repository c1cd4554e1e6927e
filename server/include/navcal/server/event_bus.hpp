#pragma once
// Publish/subscribe of WebSocket messages ({"type": …} JSON text) between the
// job runners and the sessions. Handlers are copied under the lock and called
// outside it; a handler must not block (sessions queue and return).
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>

namespace navcal::server {

class EventBus {
 public:
  using Handler = std::function<void(const std::string& json_text)>;

  std::uint64_t subscribe(Handler h) {
    std::lock_guard lk(m_);
    handlers_.emplace(++next_, std::move(h));
    return next_;
  }
  void unsubscribe(std::uint64_t id) {
    std::lock_guard lk(m_);
    handlers_.erase(id);
  }
  void publish(const std::string& json_text) const {
    std::map<std::uint64_t, Handler> copy;
    {
      std::lock_guard lk(m_);
      copy = handlers_;
    }
    for (auto& [id, h] : copy) h(json_text);
  }

 private:
  mutable std::mutex m_;
  std::map<std::uint64_t, Handler> handlers_;
  std::uint64_t next_ = 0;
};

}  // namespace navcal::server
