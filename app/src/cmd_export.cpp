// navcal export record: a job's raw turntable record from the database, in the
// layout `navcal analyze imu` reads (see server/jobs/record_export.hpp).
#include <fstream>
#include <iostream>
#include <string>

#include "cli.hpp"
#include "navcal/db/repositories.hpp"
#include "navcal/server/jobs/record_export.hpp"

namespace navcal::cli {

int cmd_export(int argc, char** argv) {
  if (argc < 3 || std::string(argv[2]) != "record")
    throw UsageError("usage: navcal export record --data-dir DIR --job ID [--out FILE]");
  auto f = parse_flags(argc, argv, 3, {"--data-dir", "--job", "--out"}, {});
  if (!f.count("--job")) throw UsageError("export record needs --job ID");
  std::int64_t id = 0;
  try {
    std::size_t used = 0;
    id = std::stoll(f["--job"], &used);
    if (used != f["--job"].size() || id <= 0) throw std::invalid_argument("");
  } catch (const std::exception&) {
    throw UsageError("--job needs a positive job id, got '" + f["--job"] + "'");
  }
  const std::string data_dir = f.count("--data-dir") ? f["--data-dir"] : "data";
  auto db = open_db(data_dir);
  if (!db::JobRepository(db).get(id)) throw InputError("no job " + std::to_string(id) + " in " + data_dir);
  std::int64_t rows = 0;
  if (f.count("--out") && f["--out"] != "-") {
    std::ofstream out(f["--out"], std::ios::binary | std::ios::trunc);
    if (!out) throw InputError("cannot write " + f["--out"]);
    rows = server::jobs::write_turntable_record_csv(db, id, out);
    out.close();
    if (!out) throw InputError("error while writing " + f["--out"]);
  } else {
    rows = server::jobs::write_turntable_record_csv(db, id, std::cout);
    std::cout.flush();
  }
  std::cerr << "navcal: job " << id << ": " << rows << " rows" << std::endl;
  return 0;
}

}  // namespace navcal::cli
