#pragma once
// The HTTP/WebSocket server: one listener, an HTTP session per connection, a
// WebSocket session per /api/v1/ws client, all on `threads` io threads.
// Beast/Asio live only in server/src/http/server.cpp (and, for the webhooks' HTTP
// client, server/src/webhooks/http_post.cpp).
#include <cstddef>
#include <memory>
#include <string>

namespace navcal::db { class Database; }

namespace navcal::server {
class Auth;
class EventBus;
namespace jobs { class JobService; }

struct ServerConfig {
  std::string host = "127.0.0.1";  ///< address or name to listen on
  int port = 8080;                 ///< 0 = an ephemeral port (see Server::port())
  std::string web_root;            ///< the built web UI (web/dist)
  int threads = 2;                 ///< io threads, ≥ 1
  std::size_t max_upload_bytes = 256u << 20;  ///< body cap of a road-log upload
};

class Server {
 public:
  /// The services must outlive the server.
  Server(ServerConfig config, std::shared_ptr<db::Database> db, jobs::JobService& jobs, EventBus& events,
         Auth& auth);
  ~Server();  ///< stop()s
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Binds and starts accepting on the io threads. Throws std::runtime_error naming
  /// host:port when the address cannot be resolved or bound, or when already started.
  void start();
  /// The bound port (useful with port 0); 0 before start().
  int port() const;
  /// Stops accepting, closes WebSocket sessions with a close frame (1001 going away)
  /// and idle HTTP connections, waits up to `kStopDeadline` for them, then stops the
  /// io_context and joins the threads. Idempotent; safe to call without start().
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::server
