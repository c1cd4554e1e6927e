#pragma once
// The TCP server parts the emulators share (private to them; Boost.Asio): a
// listening acceptor, the accept loop, the io_context's own thread, and one
// session per client.
//
// StreamSession: one TCP client of an emulator's stream or line server.
// Everything runs on the server's io_context thread.
//
// Writing: buffers are queued and written one at a time, in order. A client
// whose backlog would pass `max_backlog_bytes` is dropped: too slow to keep, and
// a stream must not hold unbounded memory for it.
// `total_queued` (optional, shared by an emulator's sessions) counts the bytes
// queued in all of them: what a producer waits on for back-pressure.
// Closing: begin_close() sends what is queued, then FIN; drop() closes at once
// and forgets the queue. Either way the derived session's on_gone() runs once,
// last (the owner removes the session from its set there).
// Reading: the bytes that arrive go to the derived session's on_bytes(); a read
// error (the client went away) drops the session unless it is already closing.
//
// The derived class (CRTP) provides
//   void on_bytes(const char* data, std::size_t n);  // what the client sent
//   void on_overflow();                              // before a drop for backlog (count it)
//   void on_gone();                                  // the session is closed: forget it
#include <array>
#include <atomic>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>
#include <chrono>
#include <cstddef>
#include <deque>
#include <future>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

namespace navcal::drivers::emulators::detail {

/// Opens `acceptor` on host:port (0 = any free port) and listens; returns the
/// bound port. Throws std::runtime_error "<who>: cannot listen on host:port for
/// the <what> (reason)", the acceptor closed.
inline int listen_on(boost::asio::ip::tcp::acceptor& acceptor, const std::string& host, int port, const std::string& who,
                     const std::string& what) {
  using boost::asio::ip::tcp;
  const auto refuse = [&](const std::string& reason) {
    boost::system::error_code ignored;
    acceptor.close(ignored);
    throw std::runtime_error(who + ": cannot listen on " + host + ":" + std::to_string(port) + " for the " + what + " (" + reason + ")");
  };
  boost::system::error_code ec;
  const auto addr = boost::asio::ip::make_address(host, ec);
  if (ec) refuse("not an IP address");
  const tcp::endpoint ep(addr, static_cast<unsigned short>(port));
  acceptor.open(ep.protocol(), ec);
  if (!ec) acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
  if (!ec) acceptor.bind(ep, ec);
  if (!ec) acceptor.listen(boost::asio::socket_base::max_listen_connections, ec);
  if (ec) refuse(ec.message());
  return acceptor.local_endpoint().port();
}

/// Accepts clients on `acceptor` until it is closed; each socket (TCP_NODELAY
/// set) goes to `on_client(tcp::socket)`. On the io thread.
template <class OnClient>
void accept_clients(boost::asio::ip::tcp::acceptor& acceptor, OnClient on_client) {
  acceptor.async_accept([&acceptor, on_client](const boost::system::error_code& ec, boost::asio::ip::tcp::socket s) mutable {
    if (!ec) {
      boost::system::error_code ignored;
      s.set_option(boost::asio::ip::tcp::no_delay(true), ignored);
      on_client(std::move(s));
    }
    if (ec != boost::asio::error::operation_aborted && acceptor.is_open()) accept_clients(acceptor, std::move(on_client));
  });
}

/// The io_context and the thread that runs it, from start() until stop().
class IoThread {
 public:
  boost::asio::io_context& io() { return io_; }
  bool running() const { return thread_.joinable(); }

  /// Before listening: readies the context (it may have run before).
  void prepare() { io_.restart(); }
  /// Runs the context on its own thread (kept alive until stop()).
  void start() {
    work_.emplace(boost::asio::make_work_guard(io_));
    std::promise<void> done;
    done_ = done.get_future();
    thread_ = std::thread([this, done = std::move(done)]() mutable {
      io_.run();
      done.set_value();
    });
  }
  /// Runs `close` on the io thread (close the acceptors, begin closing the
  /// sessions), lets what it leaves queued finish for up to `deadline` (a client
  /// that does not read would hold its write open for ever), then stops the
  /// context and joins. Nothing when not running.
  template <class Close>
  void stop(Close close, std::chrono::milliseconds deadline = std::chrono::seconds(2)) {
    if (!thread_.joinable()) return;
    boost::asio::post(io_, std::move(close));
    work_.reset();
    if (done_.wait_for(deadline) != std::future_status::ready) io_.stop();
    thread_.join();
  }

 private:
  boost::asio::io_context io_;
  std::optional<boost::asio::executor_work_guard<boost::asio::io_context::executor_type>> work_;
  std::thread thread_;
  std::future<void> done_;
};

template <class Derived>
class StreamSession : public std::enable_shared_from_this<Derived> {
 public:
  StreamSession(boost::asio::ip::tcp::socket socket, std::size_t max_backlog_bytes,
                std::atomic<std::size_t>* total_queued = nullptr)
      : socket_(std::move(socket)), max_backlog_bytes_(max_backlog_bytes), total_queued_(total_queued) {}
  ~StreamSession() { forget_queued(); }

  void start() { do_read(); }

  /// Queues `buf` (ignored once closing). Past the backlog limit the session is
  /// dropped instead (on_overflow first).
  void send(std::shared_ptr<const std::string> buf) {
    if (closing_) return;
    if (queued_bytes_ + buf->size() > max_backlog_bytes_) {
      derived().on_overflow();
      drop();
      return;
    }
    queued_bytes_ += buf->size();
    if (total_queued_) total_queued_->fetch_add(buf->size());
    out_.push_back(std::move(buf));
    if (!writing_) do_write();
  }

  /// Orderly close: what is queued is sent, then FIN.
  void begin_close() {
    closing_ = true;
    if (!writing_) finish_close();
  }

  /// Closes now; what is queued is forgotten.
  void drop() {
    if (dropped_) return;
    dropped_ = true;
    closing_ = true;
    boost::system::error_code ignored;
    socket_.close(ignored);
    out_.clear();
    forget_queued();
    derived().on_gone();
  }

  bool closing() const { return closing_; }
  bool dropped() const { return dropped_; }

 private:
  Derived& derived() { return static_cast<Derived&>(*this); }

  void forget_queued() {
    if (total_queued_ && queued_bytes_) total_queued_->fetch_sub(queued_bytes_);
    queued_bytes_ = 0;
  }

  void do_read() {
    socket_.async_read_some(boost::asio::buffer(rx_),
                            [self = this->shared_from_this()](const boost::system::error_code& ec, std::size_t n) {
                              if (ec) {
                                if (!self->closing()) self->drop();
                                return;
                              }
                              self->on_bytes(self->rx_.data(), n);
                              if (!self->dropped()) self->do_read();
                            });
  }

  void do_write() {
    writing_ = true;
    // The handler owns the buffer in flight: drop() may clear the queue before
    // the write completes (the client hung up while it was being sent).
    auto buf = out_.front();
    boost::asio::async_write(socket_, boost::asio::buffer(*buf),
                             [self = this->shared_from_this(), buf](const boost::system::error_code& ec, std::size_t) {
                               self->on_written(ec);
                             });
  }

  void on_written(const boost::system::error_code& ec) {
    writing_ = false;
    if (dropped_) return;  // the queue is gone; the write may still have completed
    if (ec) {
      drop();  // the client went away (or the socket was closed): quiet
      return;
    }
    queued_bytes_ -= out_.front()->size();
    if (total_queued_) total_queued_->fetch_sub(out_.front()->size());
    out_.pop_front();
    if (!out_.empty()) do_write();
    else if (closing_) finish_close();
  }

  void finish_close() {
    if (dropped_) return;
    dropped_ = true;
    boost::system::error_code ignored;
    socket_.shutdown(boost::asio::ip::tcp::socket::shutdown_send, ignored);
    socket_.close(ignored);
    derived().on_gone();
  }

  boost::asio::ip::tcp::socket socket_;
  const std::size_t max_backlog_bytes_;
  std::atomic<std::size_t>* total_queued_ = nullptr;
  std::deque<std::shared_ptr<const std::string>> out_;
  std::size_t queued_bytes_ = 0;
  bool writing_ = false, closing_ = false, dropped_ = false;
  std::array<char, 4096> rx_{};
};

}  // namespace navcal::drivers::emulators::detail
