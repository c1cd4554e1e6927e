#pragma once
// The real `navcal serve` binary for system tests: started on a data directory
// with a virtual station at high speed, talked to over HTTP only.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <regex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace navcal::systemtest {

namespace fs = std::filesystem;
namespace http = boost::beast::http;
using nlohmann::json;

struct Reply {
  int status = 0;
  std::string content_type;
  std::string body;
  json j() const { return json::parse(body); }
};

inline Reply request(int port, http::verb verb, const std::string& target, const std::string& token, const std::string& body = "") {
  boost::asio::io_context ioc;
  boost::asio::ip::tcp::resolver resolver(ioc);
  boost::beast::tcp_stream stream(ioc);
  stream.connect(resolver.resolve("127.0.0.1", std::to_string(port)));
  http::request<http::string_body> req{verb, target, 11};
  req.set(http::field::host, "127.0.0.1:" + std::to_string(port));
  if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
  if (!body.empty()) {
    req.set(http::field::content_type, "application/json");
    req.body() = body;
    req.prepare_payload();
  }
  http::write(stream, req);
  boost::beast::flat_buffer buf;
  http::response<http::string_body> res;
  http::read(stream, buf, res);
  boost::beast::error_code ec;
  stream.socket().shutdown(boost::asio::ip::tcp::socket::shutdown_both, ec);
  return {static_cast<int>(res.result_int()), std::string(res[http::field::content_type]), res.body()};
}

/// Runs a command to completion and returns its stdout.
inline std::string run_capture(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) out += buf;
  pclose(p);
  return out;
}

class Server {
 public:
  /// `first_start`: a fresh data directory, where navcal prints the first admin's password.
  explicit Server(const fs::path& data_dir, std::vector<std::string> extra = {}, bool first_start = true) {
    int fds[2];
    if (pipe(fds) != 0) throw std::runtime_error("pipe");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 2);
    posix_spawn_file_actions_addclose(&fa, fds[0]);
    std::vector<std::string> args = {NAVCAL_BIN, "serve", "--listen", "127.0.0.1:0", "--data-dir", data_dir.string(),
                                      "--virtual-speed", "200"};
    args.insert(args.end(), extra.begin(), extra.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, NAVCAL_BIN, &fa, nullptr, argv.data(), environ) != 0) throw std::runtime_error("spawn navcal");
    posix_spawn_file_actions_destroy(&fa);
    close(fds[1]);
    out_ = fdopen(fds[0], "r");
    // Read stdout until the listening line (and the admin line on a fresh data dir).
    const std::regex listening(R"(listening on http://127\.0\.0\.1:(\d+))");
    const std::regex admin(R"(first admin created: username (\S+) password (\S+))");
    char line[1024];
    while (fgets(line, sizeof line, out_)) {
      std::cmatch m;
      if (std::regex_search(line, m, listening)) port_ = std::stoi(m[1]);
      if (std::regex_search(line, m, admin)) admin_password_ = m[2];
      if (port_ && (!first_start || !admin_password_.empty())) break;
    }
    if (!port_) throw std::runtime_error("navcal serve did not report its port");
    // Keep draining its output (a full pipe would block the server) for diagnostics.
    drain_ = std::thread([this] {
      char buf[1024];
      while (fgets(buf, sizeof buf, out_)) {
        std::lock_guard lk(m_);
        output_ += buf;
      }
    });
  }
  ~Server() {
    if (pid_ > 0) stop();
    if (drain_.joinable()) drain_.join();
    if (out_) fclose(out_);
  }
  int stop() {
    if (pid_ > 0) kill(pid_, SIGTERM);
    for (int i = 0; i < 200 && pid_ > 0; ++i) {
      reap(WNOHANG);
      if (pid_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      reap(0);
      return -1;
    }
    return exit_code_;
  }
  /// The server's output since start and, when it has exited, how: for failure messages.
  std::string diagnostics() {
    reap(WNOHANG);
    std::lock_guard lk(m_);
    return (pid_ > 0 ? std::string("navcal serve is running") : "navcal serve exited with " + std::to_string(exit_code_)) +
           "; its output:\n" + output_;
  }
  /// SIGKILL: no shutdown path runs, as at a crash or a power cut.
  void kill9() {
    if (pid_ > 0) kill(pid_, SIGKILL);
    reap(0);
  }
  int port() const { return port_; }
  const std::string& admin_password() const { return admin_password_; }

 private:
  void reap(int flags) {
    int status = 0;
    if (pid_ > 0 && waitpid(pid_, &status, flags) == pid_) {
      pid_ = -1;
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
  }

  pid_t pid_ = -1;
  int exit_code_ = -1;
  FILE* out_ = nullptr;
  std::thread drain_;
  std::mutex m_;
  std::string output_;
  int port_ = 0;
  std::string admin_password_;
};


}  // namespace navcal::systemtest
