#include "navcal/drivers/emulators/environment_emulator.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

namespace navcal::drivers::emulators {

struct EnvironmentEmulator::Impl {
  EnvironmentEmulatorConfig cfg;
  std::mutex m;  // the register map
  modbus_t* ctx = nullptr;
  modbus_mapping_t* regs = nullptr;
  int listen_fd = -1;
  int bound_port = 0;
  std::vector<int> clients;
  std::thread server;
  std::atomic<bool> stop_requested{false}, stalled{false};
  bool running = false;

  void write_registers() {
    const auto t = static_cast<std::int16_t>(std::lround(cfg.temperature_c * 10.0));
    const auto h = static_cast<std::uint16_t>(std::lround(std::clamp(cfg.humidity_pct, 0.0, 100.0) * 10.0));
    regs->tab_input_registers[0] = regs->tab_registers[0] = static_cast<std::uint16_t>(t);
    regs->tab_input_registers[1] = regs->tab_registers[1] = h;
  }

  void loop() {
    std::vector<std::uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
    while (!stop_requested) {
      fd_set rd;
      FD_ZERO(&rd);
      FD_SET(listen_fd, &rd);
      int max_fd = listen_fd;
      for (int fd : clients) {
        FD_SET(fd, &rd);
        max_fd = std::max(max_fd, fd);
      }
      timeval tv{0, 100'000};
      const int rc = ::select(max_fd + 1, &rd, nullptr, nullptr, &tv);
      if (rc < 0 && errno != EINTR) break;
      if (rc <= 0) continue;
      if (FD_ISSET(listen_fd, &rd)) {
        const int fd = ::accept4(listen_fd, nullptr, nullptr, SOCK_CLOEXEC);
        if (fd >= 0 && fd < FD_SETSIZE) clients.push_back(fd);
        else if (fd >= 0) ::close(fd);
      }
      const auto ready = clients;
      for (int fd : ready) {
        if (!FD_ISSET(fd, &rd)) continue;
        modbus_set_socket(ctx, fd);
        const int n = modbus_receive(ctx, query.data());
        bool ok = n >= 0;
        if (n > 0 && !stalled) {
          std::lock_guard lk(m);
          ok = modbus_reply(ctx, query.data(), n, regs) >= 0;
        }
        if (!ok) {
          ::close(fd);
          clients.erase(std::remove(clients.begin(), clients.end(), fd), clients.end());
        }
      }
    }
  }

  void release() {
    for (int fd : clients) ::close(fd);
    clients.clear();
    if (listen_fd >= 0) ::close(listen_fd);
    listen_fd = -1;
    if (regs) modbus_mapping_free(regs);
    regs = nullptr;
    if (ctx) modbus_free(ctx);
    ctx = nullptr;
  }
};

EnvironmentEmulator::EnvironmentEmulator(EnvironmentEmulatorConfig cfg) : impl_(std::make_unique<Impl>()) {
  impl_->cfg = std::move(cfg);
}

EnvironmentEmulator::~EnvironmentEmulator() { stop(); }

void EnvironmentEmulator::start() {
  auto& d = *impl_;
  if (d.running) return;
  const auto fail = [&](const std::string& what) {
    const std::string err = std::strerror(errno);
    d.release();
    throw std::runtime_error("environment emulator " + d.cfg.host + ":" + std::to_string(d.cfg.port) + ": " + what + " (" + err + ")");
  };
  d.ctx = modbus_new_tcp(d.cfg.host.c_str(), d.cfg.port);
  if (!d.ctx) fail("cannot create a Modbus context");
  modbus_set_indication_timeout(d.ctx, 1, 0);
  d.regs = modbus_mapping_new(0, 0, 16, 16);
  if (!d.regs) fail("cannot allocate the register map");
  {
    std::lock_guard lk(d.m);
    d.write_registers();
  }
  d.listen_fd = modbus_tcp_listen(d.ctx, 8);
  if (d.listen_fd < 0) fail("cannot listen");
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  if (::getsockname(d.listen_fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) fail("cannot read the bound port");
  d.bound_port = ntohs(addr.sin_port);
  d.stop_requested = false;
  d.running = true;
  d.server = std::thread([&d] { d.loop(); });
}

void EnvironmentEmulator::stop() noexcept {
  auto& d = *impl_;
  if (!d.running) return;
  d.stop_requested = true;
  if (d.server.joinable()) d.server.join();
  d.release();
  d.running = false;
}

int EnvironmentEmulator::port() const { return impl_->running ? impl_->bound_port : impl_->cfg.port; }
std::string EnvironmentEmulator::endpoint() const { return impl_->cfg.host + ":" + std::to_string(port()); }

void EnvironmentEmulator::set(double temperature_c, double humidity_pct) {
  std::lock_guard lk(impl_->m);
  impl_->cfg.temperature_c = temperature_c;
  impl_->cfg.humidity_pct = humidity_pct;
  if (impl_->regs) impl_->write_registers();
}

void EnvironmentEmulator::stall(bool on) { impl_->stalled = on; }

}  // namespace navcal::drivers::emulators
