#include <filesystem>
#include <memory>

#include "cli.hpp"
#include "navcal/db/database.hpp"

namespace navcal::cli {

std::shared_ptr<db::Database> open_db(const std::filesystem::path& data_dir) {
  std::error_code ec;
  std::filesystem::create_directories(data_dir, ec);
  if (ec) throw std::runtime_error("cannot create the data directory " + data_dir.string() + ": " + ec.message());
  return db::Database::open((data_dir / "navcal.db").string());
}

}  // namespace navcal::cli
