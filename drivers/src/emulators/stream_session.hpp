#pragma once
// One TCP client of an emulator's stream or line server (private to the
// emulators; Boost.Asio). Everything runs on the server's io_context thread.
//
// Writing: buffers are queued and written one at a time, in order. A client
// whose backlog would pass `max_backlog_bytes` is dropped: too slow to keep, and
// a stream must not hold unbounded memory for it.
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
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/write.hpp>
#include <cstddef>
#include <deque>
#include <memory>
#include <string>

namespace navcal::drivers::emulators::detail {

template <class Derived>
class StreamSession : public std::enable_shared_from_this<Derived> {
 public:
  StreamSession(boost::asio::ip::tcp::socket socket, std::size_t max_backlog_bytes)
      : socket_(std::move(socket)), max_backlog_bytes_(max_backlog_bytes) {}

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
    queued_bytes_ = 0;
    derived().on_gone();
  }

  bool closing() const { return closing_; }
  bool dropped() const { return dropped_; }

 private:
  Derived& derived() { return static_cast<Derived&>(*this); }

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
  std::deque<std::shared_ptr<const std::string>> out_;
  std::size_t queued_bytes_ = 0;
  bool writing_ = false, closing_ = false, dropped_ = false;
  std::array<char, 4096> rx_{};
};

}  // namespace navcal::drivers::emulators::detail
