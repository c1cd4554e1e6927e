#pragma once
// /api/v1/admin/…: users, bearer tokens and webhooks, for the role admin only.
// Each resource has create (POST), a cursor-paginated list (GET ?limit=&cursor=)
// and revoke (POST …/{id}/revoke); webhooks also list their delivery attempts.
// Every action is audited once. Router::dispatch hands every /api/v1/admin path here.
#include <array>
#include <functional>
#include <memory>
#include <string_view>
#include <variant>

#include "navcal/db/repositories.hpp"
#include "navcal/db/webhooks.hpp"
#include "navcal/server/routes.hpp"

namespace navcal::server {

class AdminRoutes {
 public:
  using Authenticate = std::function<std::variant<Principal, HttpResponse>()>;

  AdminRoutes(std::shared_ptr<db::Database> db, Auth& auth);

  /// 404 for a path that is no admin route, 405 for a method it does not take
  /// (both before credentials are looked at, as for the other routes), then
  /// `authenticate` (401, or 403 for a missing CSRF token), 403 for a role below
  /// admin, and the route's own answer.
  HttpResponse handle(const HttpRequest& req, std::string_view path, std::string_view query,
                      const Authenticate& authenticate);

 private:
  struct Call {
    const HttpRequest& req;
    const Principal& who;
    std::string_view path;
    std::string_view query;
    std::int64_t id;  ///< the {id} path parameter; 0 where the pattern has none
  };
  using Handler = HttpResponse (AdminRoutes::*)(const Call&);
  struct Route {
    std::string_view method;
    std::string_view pattern;  ///< "users/{id}/revoke", below /api/v1/admin/
    Handler handler;
  };
  static const std::array<Route, 10> kRoutes;

  HttpResponse create_user(const Call& c);
  HttpResponse list_users(const Call& c);
  HttpResponse revoke_user(const Call& c);
  HttpResponse create_token(const Call& c);
  HttpResponse list_tokens(const Call& c);
  HttpResponse revoke_token(const Call& c);
  HttpResponse create_webhook(const Call& c);
  HttpResponse list_webhooks(const Call& c);
  HttpResponse revoke_webhook(const Call& c);
  HttpResponse list_deliveries(const Call& c);

  /// Audits an action that has happened (a failed write is logged, not thrown).
  void record(const std::string& actor, const std::string& action, const std::string& detail) noexcept;

  Auth& auth_;
  db::WebhookRepository webhooks_;
  db::AuditLog audit_;
};

}  // namespace navcal::server
