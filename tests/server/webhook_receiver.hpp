#pragma once
// The receiving end of webhooks for the tests: the signature recomputed from the
// documented scheme with libsodium (independently of the server's code), and a
// receiver on loopback, an HTTP/1.1 server (Beast) that records every request and
// answers with scripted statuses, one per request in order (the last one
// repeats), optionally after a delay.
#include <gtest/gtest.h>
#include <sodium.h>

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <algorithm>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace navcal::httptest {

struct ReceivedRequest {
  std::string method;
  std::string target;
  std::map<std::string, std::string> headers;  ///< names in lower case
  std::string body;
  std::chrono::steady_clock::time_point at;    ///< when it had been read
  std::string header(const std::string& name) const {
    const auto it = headers.find(name);
    return it == headers.end() ? std::string() : it->second;
  }
};

/// The signature recomputed from the documented scheme: HMAC-SHA256 keyed with
/// the base64-decoded secret over "id.timestamp.body", base64, prefixed "v1,".
inline std::string independent_signature(const std::string& secret, const std::string& id,
                                         const std::string& timestamp, const std::string& body) {
  EXPECT_TRUE(secret.starts_with("whsec_")) << secret;
  const std::string b64 = secret.substr(6);
  unsigned char key[64];
  std::size_t key_len = 0;
  EXPECT_EQ(sodium_base642bin(key, sizeof key, b64.data(), b64.size(), nullptr, &key_len, nullptr,
                              sodium_base64_VARIANT_ORIGINAL),
            0);
  const std::string message = id + "." + timestamp + "." + body;
  unsigned char mac[crypto_auth_hmacsha256_BYTES];
  crypto_auth_hmacsha256_state st;
  crypto_auth_hmacsha256_init(&st, key, key_len);
  crypto_auth_hmacsha256_update(&st, reinterpret_cast<const unsigned char*>(message.data()), message.size());
  crypto_auth_hmacsha256_final(&st, mac);
  char out[sodium_base64_ENCODED_LEN(sizeof mac, sodium_base64_VARIANT_ORIGINAL)];
  sodium_bin2base64(out, sizeof out, mac, sizeof mac, sodium_base64_VARIANT_ORIGINAL);
  return std::string("v1,") + out;
}

/// What a receiver does: the signature header holds the recomputed one.
inline bool verifies(const ReceivedRequest& r, const std::string& secret) {
  const std::string expected =
      independent_signature(secret, r.header("webhook-id"), r.header("webhook-timestamp"), r.body);
  return sodium_memcmp(expected.data(), r.header("webhook-signature").data(), expected.size()) == 0 &&
         expected.size() == r.header("webhook-signature").size();
}

class WebhookReceiver {
 public:
  /// `statuses`: the answer to the 1st, 2nd, … request; the last one repeats.
  /// `first_delay`: how long to wait before answering the 1st request (the others at once).
  explicit WebhookReceiver(std::vector<int> statuses, std::chrono::milliseconds first_delay = {})
      : statuses_(std::move(statuses)), first_delay_(first_delay), acceptor_(ioc_) {
    namespace net = boost::asio;
    const net::ip::tcp::endpoint ep(net::ip::make_address("127.0.0.1"), 0);
    acceptor_.open(ep.protocol());
    acceptor_.set_option(net::socket_base::reuse_address(true));
    acceptor_.bind(ep);
    acceptor_.listen();
    port_ = acceptor_.local_endpoint().port();
    accept();
    thread_ = std::thread([this] { ioc_.run(); });
  }
  ~WebhookReceiver() {
    ioc_.stop();
    if (thread_.joinable()) thread_.join();
  }
  WebhookReceiver(const WebhookReceiver&) = delete;
  WebhookReceiver& operator=(const WebhookReceiver&) = delete;

  int port() const { return port_; }
  std::string url(const std::string& path = "/hooks/navcal") const {
    return "http://127.0.0.1:" + std::to_string(port_) + path;
  }

  /// Waits until `n` requests have come (or `timeout` passed); returns all so far.
  std::vector<ReceivedRequest> wait_for(std::size_t n, std::chrono::seconds timeout = std::chrono::seconds(60)) {
    std::unique_lock lk(m_);
    cv_.wait_for(lk, timeout, [&] { return received_.size() >= n; });
    return received_;
  }
  std::vector<ReceivedRequest> received() {
    std::lock_guard lk(m_);
    return received_;
  }

 private:
  void accept() {
    acceptor_.async_accept([this](const boost::system::error_code& ec, boost::asio::ip::tcp::socket socket) {
      if (ec) return;
      serve(std::move(socket));  // one request per connection, served in place
      accept();
    });
  }

  void serve(boost::asio::ip::tcp::socket socket) {
    namespace http = boost::beast::http;
    boost::beast::flat_buffer buffer;
    http::request<http::string_body> req;
    boost::system::error_code ec;
    http::read(socket, buffer, req, ec);
    if (ec) return;
    ReceivedRequest r;
    r.method = std::string(req.method_string());
    r.target = std::string(req.target());
    for (const auto& f : req) {
      std::string name(f.name_string());
      for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      r.headers[name] = std::string(f.value());
    }
    r.body = req.body();
    r.at = std::chrono::steady_clock::now();
    std::size_t index = 0;
    {
      std::lock_guard lk(m_);
      index = received_.size();
      received_.push_back(r);
    }
    cv_.notify_all();
    if (index == 0 && first_delay_.count() > 0) std::this_thread::sleep_for(first_delay_);
    http::response<http::string_body> res{static_cast<http::status>(statuses_[std::min(index, statuses_.size() - 1)]),
                                          11};
    res.set(http::field::content_type, "text/plain");
    res.body() = "ok";
    res.prepare_payload();
    http::write(socket, res, ec);
    socket.shutdown(boost::asio::ip::tcp::socket::shutdown_both, ec);
  }

  std::vector<int> statuses_;
  std::chrono::milliseconds first_delay_;
  boost::asio::io_context ioc_;
  boost::asio::ip::tcp::acceptor acceptor_;
  int port_ = 0;
  std::thread thread_;
  std::mutex m_;
  std::condition_variable cv_;
  std::vector<ReceivedRequest> received_;
};

}  // namespace navcal::httptest
