#include "cli.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>


namespace fs = std::filesystem;

namespace navcal::cli {

Flags parse_flags(int argc, char** argv, int first, const std::vector<std::string>& with_value,
                  const std::vector<std::string>& without_value) {
  Flags out;
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    std::string value;
    bool inline_value = false;
    if (auto eq = a.find('='); a.rfind("--", 0) == 0 && eq != std::string::npos) {
      value = a.substr(eq + 1);
      a = a.substr(0, eq);
      inline_value = true;
    }
    if (std::find(with_value.begin(), with_value.end(), a) != with_value.end()) {
      if (!inline_value) {
        if (i + 1 >= argc) throw UsageError(a + " needs a value");
        value = argv[++i];
      }
      out[a] = value;
    } else if (std::find(without_value.begin(), without_value.end(), a) != without_value.end() && !inline_value) {
      out[a] = "";
    } else {
      throw UsageError("unknown option '" + a + "'");
    }
  }
  return out;
}

std::vector<std::string> repeated_flag(int argc, char** argv, int first, const std::string& name) {
  std::vector<std::string> out;
  for (int i = first; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == name && i + 1 < argc) out.push_back(argv[++i]);
    else if (a.rfind(name + "=", 0) == 0) out.push_back(a.substr(name.size() + 1));
  }
  return out;
}

double parse_double(const std::string& flag, const std::string& v) {
  try {
    std::size_t used = 0;
    const double d = std::stod(v, &used);
    if (used != v.size() || !std::isfinite(d)) throw std::invalid_argument(v);
    return d;
  } catch (const std::exception&) {
    throw UsageError(flag + " needs a number, got '" + v + "'");
  }
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot read " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError("error while reading " + path);
  return std::move(ss).str();
}

std::pair<std::string, int> parse_listen(const std::string& v) {
  auto colon = v.rfind(':');
  if (colon == std::string::npos || colon == 0) throw UsageError("--listen needs HOST:PORT, got '" + v + "'");
  std::string host = v.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  int port = -1;
  try {
    std::size_t used = 0;
    port = std::stoi(v.substr(colon + 1), &used);
    if (used != v.size() - colon - 1) port = -1;
  } catch (const std::exception&) {
  }
  if (port < 0 || port > 65535) throw UsageError("--listen port must be 0…65535, got '" + v.substr(colon + 1) + "'");
  return {host, port};
}

}  // namespace navcal::cli
