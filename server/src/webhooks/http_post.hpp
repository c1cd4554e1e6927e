#pragma once
// One HTTP/1.1 POST at a time, for the webhook dispatcher's sending thread.
// Beast and Asio stay in http_post.cpp.
#include <chrono>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "navcal/server/webhooks/protocol.hpp"

namespace navcal::server::webhooks {

struct PostResult {
  int status = 0;     ///< the receiver's HTTP status; 0 when it never answered
  std::string error;  ///< "" when an answer came (whatever its status); else what failed
  bool interrupted = false;  ///< cancel() cut the exchange short
  bool not_sent = false;     ///< cancel() came first: nothing was sent at all
  std::chrono::milliseconds duration{0};
};

class HttpPoster {
 public:
  HttpPoster();
  ~HttpPoster();
  HttpPoster(const HttpPoster&) = delete;
  HttpPoster& operator=(const HttpPoster&) = delete;

  /// Resolves, connects, sends `body` with `headers` (plus Host, Content-Length and
  /// Connection: close) and reads the answer's status, all within `timeout`. The
  /// answer's body is read (up to 64 KiB) and dropped. Never throws for network errors.
  PostResult post(const HttpUrl& url, const std::vector<std::pair<std::string, std::string>>& headers,
                  const std::string& body, std::chrono::milliseconds timeout);

  /// Thread-safe: ends the exchange under way at once and makes every later post()
  /// return without sending (for shutdown).
  void cancel();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::server::webhooks
