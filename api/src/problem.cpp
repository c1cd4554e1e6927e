#include "navcal/api/problem.hpp"

#include <stdexcept>

namespace navcal::api {

std::string_view reason_phrase(int status) {
  switch (status) {
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 406: return "Not Acceptable";
    case 408: return "Request Timeout";
    case 409: return "Conflict";
    case 410: return "Gone";
    case 411: return "Length Required";
    case 412: return "Precondition Failed";
    case 413: return "Content Too Large";
    case 414: return "URI Too Long";
    case 415: return "Unsupported Media Type";
    case 422: return "Unprocessable Content";
    case 423: return "Locked";
    case 428: return "Precondition Required";
    case 429: return "Too Many Requests";
    case 431: return "Request Header Fields Too Large";
    case 500: return "Internal Server Error";
    case 501: return "Not Implemented";
    case 502: return "Bad Gateway";
    case 503: return "Service Unavailable";
    case 504: return "Gateway Timeout";
    default: return "Error";
  }
}

nlohmann::json problem_json(const Problem& p) {
  if (p.status < 400 || p.status > 599)
    throw std::invalid_argument("problem status must be 400…599 (an error), got " + std::to_string(p.status));
  nlohmann::json j;
  j["type"] = p.type.empty() ? std::string("about:blank") : p.type;
  j["title"] = p.title.empty() ? std::string(reason_phrase(p.status)) : p.title;
  j["status"] = p.status;
  j["detail"] = p.detail;
  if (!p.field.empty()) j["field"] = p.field;
  if (!p.instance.empty()) j["instance"] = p.instance;
  return j;
}

}  // namespace navcal::api
