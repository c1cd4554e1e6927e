// The webhook sender's HTTP client: Beast's async operations on an io_context of
// its own per POST, run on the calling thread, under one deadline for the whole
// exchange. A fresh io_context each time means nothing of an exchange that was
// cut short can run later; cancel() stops the one under way from another thread.
#include "http_post.hpp"

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <mutex>

namespace navcal::server::webhooks {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {
constexpr std::uint64_t kMaxAnswerBodyBytes = 64 * 1024;
constexpr unsigned kMaxAnswerHeaderBytes = 16 * 1024;
}  // namespace

struct HttpPoster::Impl {
  std::mutex m;
  net::io_context* current = nullptr;  // the exchange under way, guarded by m
  bool cancelled = false;
};

HttpPoster::HttpPoster() : impl_(std::make_unique<Impl>()) {}
HttpPoster::~HttpPoster() = default;

void HttpPoster::cancel() {
  std::lock_guard lk(impl_->m);
  impl_->cancelled = true;
  if (impl_->current) impl_->current->stop();
}

PostResult HttpPoster::post(const HttpUrl& url, const std::vector<std::pair<std::string, std::string>>& headers,
                            const std::string& body, std::chrono::milliseconds timeout) {
  const auto t0 = std::chrono::steady_clock::now();
  PostResult out;
  net::io_context ioc(1);
  {
    std::lock_guard lk(impl_->m);
    if (impl_->cancelled) {
      out.error = "not sent: the server is stopping";
      out.interrupted = out.not_sent = true;
      return out;
    }
    impl_->current = &ioc;
  }

  tcp::resolver resolver(ioc);
  beast::tcp_stream stream(ioc);
  net::steady_timer deadline(ioc);
  http::request<http::string_body> req{http::verb::post, url.target, 11};
  req.set(http::field::host, url.host_header());
  req.set(http::field::connection, "close");
  for (const auto& [name, value] : headers) req.set(name, value);
  req.body() = body;
  req.prepare_payload();
  beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  parser.body_limit(kMaxAnswerBodyBytes);
  parser.header_limit(kMaxAnswerHeaderBytes);

  bool timed_out = false;
  auto finish = [&] {
    deadline.cancel();
    beast::error_code ignored;
    stream.socket().shutdown(tcp::socket::shutdown_both, ignored);
    stream.close();
  };
  auto fail = [&](const std::string& what, const beast::error_code& ec) {
    if (out.error.empty())
      out.error = timed_out ? "no answer within " + std::to_string(timeout.count()) + " ms (timed out " + what + ")"
                            : what + " failed: " + ec.message();
    finish();
  };

  deadline.expires_after(timeout);
  deadline.async_wait([&](const beast::error_code& ec_timer) {
    if (ec_timer) return;  // cancelled: the exchange ended in time
    timed_out = true;
    resolver.cancel();
    stream.cancel();
  });
  resolver.async_resolve(url.host, url.port, [&](const beast::error_code& ec_resolve, tcp::resolver::results_type eps) {
    if (ec_resolve) return fail("resolving " + url.host, ec_resolve);
    stream.async_connect(eps, [&](const beast::error_code& ec_connect, const tcp::endpoint&) {
      if (ec_connect) return fail("connecting to " + url.host_header(), ec_connect);
      http::async_write(stream, req, [&](const beast::error_code& ec_write, std::size_t) {
        if (ec_write) return fail("sending the request", ec_write);
        http::async_read_header(stream, buffer, parser, [&](const beast::error_code& ec_header, std::size_t) {
          if (ec_header) return fail("reading the answer", ec_header);
          out.status = static_cast<int>(parser.get().result_int());
          // The status is the answer; a body cut short or over the limit does not change it.
          http::async_read(stream, buffer, parser, [&](const beast::error_code&, std::size_t) { finish(); });
        });
      });
    });
  });
  ioc.run();

  {
    std::lock_guard lk(impl_->m);
    impl_->current = nullptr;
    // run() returned with neither an answer nor an error: cancel() stopped it.
    if (out.status == 0 && out.error.empty()) {
      out.interrupted = true;
      out.error = "interrupted: the server stopped during the attempt";
    }
  }
  out.duration = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - t0);
  return out;
}

}  // namespace navcal::server::webhooks
