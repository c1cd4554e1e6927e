// The real Server on 127.0.0.1, port 0, with Boost.Beast clients: HTTP/1.1 keep-alive,
// problem+json over the wire, the session-level body cap, the WebSocket on /api/v1/ws
// (bearer handshake, hello, subscribe, a job event), and a clean stop().
#include <gtest/gtest.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <future>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "http_test_bench.hpp"
#include "navcal/server/server.hpp"
#include "navcal/server/version.hpp"

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using namespace std::chrono_literals;
using namespace navcal;
using nlohmann::json;

namespace {

constexpr auto kOpLimit = 20s;  // generous: two loaded cores; a hang fails instead of blocking

/// Runs one asynchronous operation on `ioc` (this thread) until it completes or
/// `limit` passes; on timeout the socket is closed so the operation ends, and the
/// test fails. `start` receives the completion handler.
template <class Start>
beast::error_code await(net::io_context& ioc, tcp::socket& socket, Start&& start,
                        std::chrono::steady_clock::duration limit = kOpLimit) {
  std::optional<beast::error_code> result;
  start([&result](beast::error_code ec, auto&&...) { result = ec; });
  ioc.restart();
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (!result && ioc.run_one_until(deadline) > 0) {
  }
  if (!result) {
    ADD_FAILURE() << "an asynchronous operation did not complete in time";
    beast::error_code ignored;
    socket.close(ignored);
    ioc.restart();
    while (!result && ioc.run_one_for(5s) > 0) {
    }
  }
  return result.value_or(beast::error_code(net::error::timed_out));
}

/// One HTTP/1.1 connection.
class HttpClient {
 public:
  explicit HttpClient(int port) : port_(port), stream_(ioc_) {
    const tcp::endpoint ep(net::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port));
    connect_error = await(ioc_, stream_.socket(), [&](auto h) { stream_.async_connect(ep, h); });
  }

  http::request<http::string_body> make(http::verb method, const std::string& target, const std::string& token = {},
                                        const std::string& body = {}) const {
    http::request<http::string_body> req(method, target, 11);
    req.set(http::field::host, "127.0.0.1:" + std::to_string(port_));
    req.set(http::field::user_agent, "navcal-test");
    if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
    if (!body.empty()) {
      req.set(http::field::content_type, "application/json");
      req.body() = body;
    }
    req.prepare_payload();
    return req;
  }

  /// Sends and reads the response; `head` for a response without a body.
  http::response<http::string_body> send(http::request<http::string_body> req, bool head = false) {
    last_error = await(ioc_, stream_.socket(), [&](auto h) { http::async_write(stream_, req, h); });
    EXPECT_FALSE(last_error) << "write: " << last_error.message();
    return read(head);
  }

  http::response<http::string_body> read(bool head = false) {
    http::response_parser<http::string_body> parser;
    parser.body_limit(64 * 1024 * 1024);
    if (head) parser.skip(true);
    last_error = await(ioc_, stream_.socket(), [&](auto h) { http::async_read(stream_, buffer_, parser, h); });
    return parser.release();
  }

  /// Writes raw bytes (for a malformed request).
  void write_raw(const std::string& bytes) {
    last_error = await(ioc_, stream_.socket(), [&](auto h) { net::async_write(stream_, net::buffer(bytes), h); });
  }

  tcp::socket& socket() { return stream_.socket(); }

  beast::error_code connect_error;
  beast::error_code last_error;

 private:
  int port_;
  net::io_context ioc_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
};

/// One WebSocket client connection on /api/v1/ws.
class WsClient {
 public:
  WsClient(int port, const std::string& token, const std::string& origin = {}) : ws_(ioc_) {
    const tcp::endpoint ep(net::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port));
    beast::error_code ec = await(ioc_, socket(), [&](auto h) { beast::get_lowest_layer(ws_).async_connect(ep, h); });
    if (ec) {
      handshake_error = ec;
      return;
    }
    ws_.set_option(websocket::stream_base::decorator([token, origin](websocket::request_type& req) {
      if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
      if (!origin.empty()) req.set(http::field::origin, origin);
    }));
    handshake_error = await(ioc_, socket(), [&](auto h) {
      ws_.async_handshake(handshake_response, "127.0.0.1:" + std::to_string(port), "/api/v1/ws", h);
    });
  }

  /// The next text message, nullopt on error (see `read_error`).
  std::optional<std::string> read(std::chrono::steady_clock::duration limit = kOpLimit) {
    buffer_.consume(buffer_.size());
    read_error = await(
        ioc_, socket(), [&](auto h) { ws_.async_read(buffer_, h); }, limit);
    if (read_error) return std::nullopt;
    return beast::buffers_to_string(buffer_.data());
  }

  /// Reads until a message of `type` (others are collected in `skipped`).
  std::optional<json> read_type(const std::string& type, int max_messages = 200) {
    for (int i = 0; i < max_messages; ++i) {
      const auto text = read();
      if (!text) return std::nullopt;
      json j = json::parse(*text, nullptr, false);
      EXPECT_FALSE(j.is_discarded()) << *text;
      if (j.value("type", std::string()) == type) return j;
      skipped.push_back(j);
    }
    return std::nullopt;
  }

  beast::error_code write(const std::string& text) {
    ws_.text(true);
    return await(ioc_, socket(), [&](auto h) { ws_.async_write(net::buffer(text), h); });
  }

  beast::error_code close() {
    return await(ioc_, socket(), [&](auto h) { ws_.async_close(websocket::close_code::normal, h); });
  }

  tcp::socket& socket() { return beast::get_lowest_layer(ws_).socket(); }
  websocket::stream<beast::tcp_stream>& stream() { return ws_; }
  net::io_context& ioc() { return ioc_; }
  beast::flat_buffer& buffer() { return buffer_; }

  websocket::response_type handshake_response;
  beast::error_code handshake_error;
  beast::error_code read_error;
  std::vector<json> skipped;

 private:
  net::io_context ioc_;
  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
};

json json_of(const std::string& text) {
  json j = json::parse(text, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << text;
  return j;
}

class HttpServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    bench_ = new httptest::HttpBench("server");
    token_ = new std::string(bench_->auth->create_token("lims", "operator"));
  }
  static void TearDownTestSuite() {
    delete token_;
    delete bench_;
    bench_ = nullptr;
  }
  void SetUp() override {
    server::ServerConfig cfg;
    cfg.host = "127.0.0.1";
    cfg.port = 0;
    cfg.threads = 2;
    server_ = std::make_unique<server::Server>(cfg, bench_->db, *bench_->service, bench_->events, *bench_->auth);
    EXPECT_EQ(server_->port(), 0) << "no port before start()";
    server_->start();
    port_ = server_->port();
    ASSERT_GT(port_, 0);
  }
  void TearDown() override { server_.reset(); }

  static httptest::HttpBench* bench_;
  static std::string* token_;
  std::unique_ptr<server::Server> server_;
  int port_ = 0;
};

httptest::HttpBench* HttpServerTest::bench_ = nullptr;
std::string* HttpServerTest::token_ = nullptr;

}  // namespace

TEST_F(HttpServerTest, RoundTripsOnOneKeepAliveConnection) {
  HttpClient c(port_);
  ASSERT_FALSE(c.connect_error) << c.connect_error.message();

  auto res = c.send(c.make(http::verb::get, "/api/v1/health"));
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 200);
  EXPECT_EQ(res[http::field::content_type], "application/json");
  EXPECT_EQ(res[http::field::server], "navcal/" + std::string(server::version()));
  EXPECT_TRUE(res.keep_alive());
  const std::string health_body = res.body();
  EXPECT_EQ(json_of(health_body)["status"], "ok");

  // The same connection: credentials, then none (a 401 keeps the connection usable).
  res = c.send(c.make(http::verb::get, "/api/v1/jobs?limit=5", *token_));
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 200) << res.body();
  EXPECT_TRUE(json_of(res.body())["jobs"].is_array());
  EXPECT_TRUE(res.keep_alive());

  res = c.send(c.make(http::verb::get, "/api/v1/stations"));
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 401);
  EXPECT_EQ(res[http::field::content_type], "application/problem+json");
  EXPECT_EQ(res[http::field::www_authenticate], "Bearer");
  const json problem = json_of(res.body());
  EXPECT_EQ(problem["status"], 401);
  EXPECT_TRUE(problem["detail"].is_string());
  EXPECT_TRUE(res.keep_alive());

  // HEAD: the GET's length, no body, and the connection stays in step.
  res = c.send(c.make(http::verb::head, "/api/v1/health"), /*head=*/true);
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 200);
  EXPECT_EQ(res[http::field::content_length], std::to_string(health_body.size()));
  EXPECT_TRUE(res.body().empty());

  res = c.send(c.make(http::verb::get, "/api/v1/stations", *token_));
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 200) << res.body();
  EXPECT_EQ(json_of(res.body())["stations"][0]["id"], "virtual-1");

  // The client asks to close: the server answers, then ends the connection.
  auto last = c.make(http::verb::get, "/api/v1/health");
  last.keep_alive(false);
  res = c.send(std::move(last));
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 200);
  EXPECT_FALSE(res.keep_alive());
  c.read();
  EXPECT_EQ(c.last_error, http::error::end_of_stream) << c.last_error.message();
}

TEST_F(HttpServerTest, CreatesJobOverTheWire) {
  HttpClient c(port_);
  ASSERT_FALSE(c.connect_error);
  auto res = c.send(c.make(http::verb::post, "/api/v1/jobs", *token_, httptest::kSmallJob));
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  ASSERT_EQ(res.result_int(), 201) << res.body();
  const std::int64_t id = json_of(res.body())["id"];
  EXPECT_EQ(res[http::field::location], "/api/v1/jobs/" + std::to_string(id));

  res = c.send(c.make(http::verb::post, "/api/v1/jobs", *token_, R"({"station":"virtual-1","items":["x"]})"));
  EXPECT_EQ(res.result_int(), 400);
  EXPECT_EQ(res[http::field::content_type], "application/problem+json");
  EXPECT_EQ(json_of(res.body())["field"], "/items/0");
}

// Guards the session's body cap: a body over 1 MiB is answered 413 (not a reset) and
// the connection is closed.
TEST_F(HttpServerTest, BodyOverCapIs413) {
  HttpClient c(port_);
  ASSERT_FALSE(c.connect_error);
  const auto before = bench_->service->list(500, "")["jobs"].size();
  std::string big = std::string(R"({"station":"virtual-1","items":["scale_factor"],"pad":")") +
                    std::string(1024 * 1024, 'x') + "\"}";
  auto res = c.send(c.make(http::verb::post, "/api/v1/jobs", *token_, big));
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 413) << res.body();
  EXPECT_EQ(res[http::field::content_type], "application/problem+json");
  EXPECT_EQ(json_of(res.body())["status"], 413);
  EXPECT_FALSE(res.keep_alive());
  EXPECT_EQ(bench_->service->list(500, "")["jobs"].size(), before);
}

TEST_F(HttpServerTest, MalformedRequestIs400) {
  HttpClient c(port_);
  ASSERT_FALSE(c.connect_error);
  c.write_raw("GE(T / HTTP/1.1\r\nHost: x\r\n\r\n");
  ASSERT_FALSE(c.last_error);
  auto res = c.read();
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 400);
  EXPECT_EQ(res[http::field::content_type], "application/problem+json");
}

// Guards the upload route's large cap: without credentials the body is never
// read (401 and close), so no one without the right sends megabytes.
TEST_F(HttpServerTest, LargeBodiesNeedCredentialsFirst) {
  HttpClient c(port_);
  ASSERT_FALSE(c.connect_error);
  // Only the header: the refusal comes without the 4 MB the header announces.
  c.write_raw("POST /api/v1/jobs/1/uploads/terminal HTTP/1.1\r\nHost: x\r\nContent-Length: 4000000\r\n\r\n");
  auto res = c.read();
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 401) << res.body();
  EXPECT_FALSE(res.keep_alive());
}

// Guards request framing (RFC 9112): a Transfer-Encoding other than "chunked"
// alone, both Transfer-Encoding and Content-Length, and a missing or doubled
// Host are refused with 400 and the connection closed, so what follows is
// never answered as a request of its own (a smuggled GET was answered before).
TEST_F(HttpServerTest, AmbiguousFramingIs400AndCloses) {
  const std::string smuggled = "GET /api/v1/health HTTP/1.1\r\nHost: x\r\n\r\n";
  for (const std::string te : {"gzip", "chunked, gzip", "xchunked", "chunked\r\nTransfer-Encoding: chunked"}) {
    HttpClient c(port_);
    ASSERT_FALSE(c.connect_error);
    c.write_raw("POST /api/v1/auth/login HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: " + te + "\r\n\r\n" + smuggled);
    auto res = c.read();
    ASSERT_FALSE(c.last_error) << te << ": " << c.last_error.message();
    EXPECT_EQ(res.result_int(), 400) << te << ": " << res.body();
    EXPECT_NE(res.body().find("Transfer-Encoding"), std::string::npos) << res.body();
    EXPECT_FALSE(res.keep_alive());
    c.read();
    EXPECT_TRUE(c.last_error) << te << ": a second response was sent (the smuggled request was answered)";
  }
  const auto refused = [&](const std::string& raw, const std::string& says) {
    HttpClient c(port_);
    ASSERT_FALSE(c.connect_error);
    c.write_raw(raw);
    auto res = c.read();
    ASSERT_FALSE(c.last_error) << c.last_error.message();
    EXPECT_EQ(res.result_int(), 400) << raw;
    EXPECT_NE(res.body().find(says), std::string::npos) << res.body();
  };
  refused("POST /api/v1/auth/login HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\nContent-Length: 4\r\n\r\n0\r\n\r\n",
          "Content-Length");
  refused("GET /api/v1/health HTTP/1.1\r\n\r\n", "Host");
  refused("GET /api/v1/health HTTP/1.1\r\nHost: a\r\nHost: b\r\n\r\n", "Host");
  // A chunked body alone is read as such.
  HttpClient c(port_);
  c.write_raw("POST /api/v1/auth/login HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n"
              "1f\r\n{\"username\":\"a\",\"password\":\"b\"}\r\n0\r\n\r\n");
  auto res = c.read();
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 401) << res.body();
  // HTTP/1.0 needs no Host.
  HttpClient old(port_);
  old.write_raw("GET /api/v1/health HTTP/1.0\r\n\r\n");
  EXPECT_EQ(old.read().result_int(), 200);
}

// Guards the WebSocket end to end: bearer handshake, hello, subscribe, and the event
// a job creation publishes reaching the subscribed client (and no unsubscribed topic).
TEST_F(HttpServerTest, WebSocketHelloSubscribeAndJobEvent) {
  WsClient ws(port_, *token_);
  ASSERT_FALSE(ws.handshake_error) << ws.handshake_error.message();
  EXPECT_EQ(ws.handshake_response.result_int(), 101);

  auto hello = ws.read_type("hello", 1);
  ASSERT_TRUE(hello) << ws.read_error.message();
  EXPECT_EQ((*hello)["version"], std::string(server::version()));
  EXPECT_EQ((*hello)["user"], (json{{"kind", "token"}, {"name", "lims"}, {"role", "operator"}}));

  ASSERT_FALSE(ws.write(R"({"type":"subscribe","id":1,"topics":["jobs"]})"));
  auto result = ws.read_type("result");
  ASSERT_TRUE(result) << ws.read_error.message();
  EXPECT_EQ((*result)["id"], 1);
  EXPECT_EQ((*result)["ok"], true);

  // A refused client message is answered, and the connection stays open.
  ASSERT_FALSE(ws.write(R"({"type":"subscribe","id":2,"topics":["weather"]})"));
  result = ws.read_type("result");
  ASSERT_TRUE(result) << ws.read_error.message();
  EXPECT_EQ((*result)["id"], 2);
  EXPECT_EQ((*result)["ok"], false);

  HttpClient c(port_);
  ASSERT_FALSE(c.connect_error);
  auto res = c.send(c.make(http::verb::post, "/api/v1/jobs", *token_, httptest::kSmallJob));
  ASSERT_EQ(res.result_int(), 201) << res.body();
  const std::int64_t id = json_of(res.body())["id"];

  std::optional<json> event;
  for (int i = 0; i < 200 && !event; ++i) {
    auto e = ws.read_type("job.updated");
    ASSERT_TRUE(e) << ws.read_error.message();
    if ((*e)["job"]["id"] == id) event = e;
  }
  ASSERT_TRUE(event);
  EXPECT_EQ((*event)["job"]["station"], "virtual-1");
  EXPECT_EQ((*event)["job"]["created_by"], "lims");
  for (const auto& s : ws.skipped)
    EXPECT_EQ(s["type"], "job.updated") << "not subscribed: " << s.dump();

  EXPECT_FALSE(ws.close());
}

// Guards the per-connection topic filter: an event of a topic the client did not
// subscribe to is not delivered; after subscribing it is.
TEST_F(HttpServerTest, WebSocketDeliversOnlySubscribedTopics) {
  WsClient ws(port_, *token_);
  ASSERT_FALSE(ws.handshake_error) << ws.handshake_error.message();
  ASSERT_TRUE(ws.read_type("hello", 1));
  // Default topics: jobs and stations, not samples.
  bench_->events.publish(R"({"type":"sample","marker":"s1"})");
  bench_->events.publish(R"({"type":"station.updated","marker":"st1"})");
  auto m = ws.read();
  ASSERT_TRUE(m) << ws.read_error.message();
  EXPECT_EQ(json_of(*m)["marker"], "st1") << "a sample reached a client not subscribed to samples";

  ASSERT_FALSE(ws.write(R"({"type":"subscribe","id":5,"topics":["samples"]})"));
  auto r = ws.read_type("result", 50);
  ASSERT_TRUE(r);
  EXPECT_EQ((*r)["ok"], true);
  ws.skipped.clear();
  bench_->events.publish(R"({"type":"station.updated","marker":"st2"})");
  bench_->events.publish(R"({"type":"not-a-topic","marker":"x"})");
  bench_->events.publish("not json");
  bench_->events.publish(R"({"type":"sample","marker":"s2"})");
  m = ws.read();
  ASSERT_TRUE(m) << ws.read_error.message();
  // Samples from the running job may come first; none of the others may.
  json j = json_of(*m);
  while (j["type"] == "sample" && !j.contains("marker")) {
    m = ws.read();
    ASSERT_TRUE(m) << ws.read_error.message();
    j = json_of(*m);
  }
  EXPECT_EQ(j["marker"], "s2") << j.dump();

  // A binary message is answered with a refusal; the connection stays open.
  ws.stream().binary(true);
  const std::string bin = R"({"type":"subscribe","id":6,"topics":["jobs"]})";
  ASSERT_FALSE(await(ws.ioc(), ws.socket(), [&](auto h) { ws.stream().async_write(net::buffer(bin), h); }));
  r = ws.read_type("result", 200);
  ASSERT_TRUE(r) << ws.read_error.message();
  EXPECT_EQ((*r)["ok"], false);
  EXPECT_NE((*r)["error"].get<std::string>().find("binary"), std::string::npos);
  EXPECT_FALSE(ws.close());
}

// Guards the message size limit: a client message over 64 KiB closes the socket with 1009.
TEST_F(HttpServerTest, WebSocketMessageTooBigCloses) {
  WsClient ws(port_, *token_);
  ASSERT_FALSE(ws.handshake_error) << ws.handshake_error.message();
  ASSERT_TRUE(ws.read_type("hello", 1));
  ASSERT_FALSE(ws.write(std::string(R"({"type":"subscribe","id":1,"topics":[],"pad":")") +
                        std::string(70 * 1024, 'p') + "\"}"));
  std::optional<std::string> m;
  do m = ws.read();
  while (m);
  // Beast sends the close frame and tears the connection down without waiting for the
  // client's reply, so the client sees the close, or a broken pipe, a reset or a socket
  // already shut down (ENOTCONN) while answering it. The close reason is what must hold.
  EXPECT_TRUE(ws.read_error == websocket::error::closed || ws.read_error == net::error::broken_pipe ||
              ws.read_error == net::error::connection_reset || ws.read_error == net::error::not_connected)
      << ws.read_error.message();
  EXPECT_EQ(ws.stream().reason().code, websocket::close_code::too_big);
}

TEST_F(HttpServerTest, HeadersOverLimitAre431) {
  HttpClient c(port_);
  ASSERT_FALSE(c.connect_error);
  auto req = c.make(http::verb::get, "/api/v1/health");
  req.set("X-Padding", std::string(20 * 1024, 'h'));
  auto res = c.send(std::move(req));
  ASSERT_FALSE(c.last_error) << c.last_error.message();
  EXPECT_EQ(res.result_int(), 431);
  EXPECT_EQ(res[http::field::content_type], "application/problem+json");
  EXPECT_FALSE(res.keep_alive());
}

TEST_F(HttpServerTest, WebSocketHandshakeRefusals) {
  {
    WsClient ws(port_, "");
    EXPECT_EQ(ws.handshake_error, websocket::error::upgrade_declined) << ws.handshake_error.message();
    EXPECT_EQ(ws.handshake_response.result_int(), 401);
    EXPECT_EQ(ws.handshake_response[http::field::content_type], "application/problem+json");
  }
  {
    WsClient ws(port_, "nvc_" + std::string(43, 'z'));
    EXPECT_EQ(ws.handshake_response.result_int(), 401);
  }
  {
    WsClient ws(port_, *token_, "http://evil.example");
    EXPECT_EQ(ws.handshake_error, websocket::error::upgrade_declined) << ws.handshake_error.message();
    EXPECT_EQ(ws.handshake_response.result_int(), 403);
  }
  {
    WsClient ws(port_, *token_, "http://127.0.0.1:" + std::to_string(port_));
    EXPECT_FALSE(ws.handshake_error) << ws.handshake_error.message();
    EXPECT_TRUE(ws.read_type("hello", 1));
    EXPECT_FALSE(ws.close());
  }
}

// Guards stop(): WebSocket clients get a 1001 close frame, idle keep-alive connections
// are closed, the port stops accepting, and a second stop() is a no-op.
TEST_F(HttpServerTest, StopIsClean) {
  WsClient ws(port_, *token_);
  ASSERT_FALSE(ws.handshake_error) << ws.handshake_error.message();
  ASSERT_TRUE(ws.read_type("hello", 1));

  HttpClient idle(port_);
  ASSERT_FALSE(idle.connect_error);
  auto res = idle.send(idle.make(http::verb::get, "/api/v1/health"));
  ASSERT_EQ(res.result_int(), 200);
  ASSERT_TRUE(res.keep_alive());

  // The WebSocket client keeps reading (so it answers the close handshake) while
  // the server stops on another thread.
  auto stopped = std::async(std::launch::async, [this] { server_->stop(); });
  const auto msg = ws.read(30s);
  EXPECT_FALSE(msg.has_value()) << *msg;
  EXPECT_EQ(ws.read_error, websocket::error::closed) << ws.read_error.message();
  EXPECT_EQ(ws.stream().reason().code, websocket::close_code::going_away);
  ASSERT_EQ(stopped.wait_for(30s), std::future_status::ready) << "stop() did not return";
  stopped.get();

  // The idle keep-alive connection was closed by the server.
  idle.read();
  EXPECT_TRUE(idle.last_error == http::error::end_of_stream || idle.last_error == net::error::connection_reset ||
              idle.last_error == net::error::eof)
      << idle.last_error.message();

  HttpClient late(port_);
  EXPECT_TRUE(late.connect_error) << "still accepting after stop()";
  EXPECT_NO_THROW(server_->stop());
  EXPECT_EQ(server_->port(), port_);
}

TEST_F(HttpServerTest, StartTwiceOrOnABusyPortThrows) {
  EXPECT_THROW(server_->start(), std::runtime_error);
  server::ServerConfig cfg;
  cfg.host = "127.0.0.1";
  cfg.port = port_;
  server::Server second(cfg, bench_->db, *bench_->service, bench_->events, *bench_->auth);
  try {
    second.start();
    ADD_FAILURE() << "bound a port already in use";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("127.0.0.1:" + std::to_string(port_)), std::string::npos) << e.what();
  }
  // Stopping a server that never started is safe.
  server::Server never(cfg, bench_->db, *bench_->service, bench_->events, *bench_->auth);
  EXPECT_NO_THROW(never.stop());
}
