// Calibration results.
#include "test_support.hpp"

namespace navcal::db::test {
namespace {

class ResultsTest : public DbTest {
 protected:
  std::int64_t job = JobRepository(db).create("st1", "{}", "a");
  ResultRepository results{db};

  ResultRow row(const std::string& axis, double value, double U) const {
    ResultRow r;
    r.job_id = job;
    r.item = "scale_factor";
    r.axis = axis;
    r.quantity = "K_error_ppm";
    r.value = value;
    r.unit = "ppm";
    r.U = U;
    r.k = 2;
    r.estimator_version = "scale_factor/1.0.0";
    r.params_json = R"({"rates_dps":[1,10,100]})";
    r.record_hash = std::string(64, 'a');
    r.budget_json = R"([{"source":"table rate","u":0.1}])";
    return r;
  }
};

TEST_F(ResultsTest, RoundTripKeepsEveryFieldAndNaNUncertainty) {
  auto nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<ResultRow> in{row("x", 123.456789012345678, 0.1 / 3), row("y", -1e-300, nan), row("", 0.0, 1.5)};
  in[2].k = nan;
  in[2].quantity = "nonlinearity_ppm";
  results.add(in);
  const auto out = results.for_job(job);
  ASSERT_EQ(out.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_GT(out[i].id, 0);
    EXPECT_EQ(out[i].job_id, job);
    EXPECT_EQ(out[i].item, in[i].item);
    EXPECT_EQ(out[i].axis, in[i].axis);
    EXPECT_EQ(out[i].quantity, in[i].quantity);
    EXPECT_TRUE(same_bits(out[i].value, in[i].value)) << i;
    EXPECT_EQ(out[i].unit, in[i].unit);
    EXPECT_EQ(out[i].estimator_version, in[i].estimator_version);
    EXPECT_EQ(out[i].params_json, in[i].params_json);
    EXPECT_EQ(out[i].record_hash, in[i].record_hash);
    EXPECT_EQ(out[i].budget_json, in[i].budget_json);
  }
  EXPECT_TRUE(same_bits(out[0].U, 0.1 / 3));
  EXPECT_TRUE(std::isnan(out[1].U)) << "not stated stays not stated";
  EXPECT_EQ(out[1].k, 2.0);
  EXPECT_TRUE(std::isnan(out[2].k));
  EXPECT_EQ(scalar(*db, "SELECT COUNT(*) FROM results WHERE expanded_u IS NULL"), 1) << "NaN U is stored as NULL";
  EXPECT_TRUE(results.for_job(job + 1).empty());
}

TEST_F(ResultsTest, AddIsOneTransaction) {
  auto bad = row("z", 1.0, 0.1);
  bad.job_id = job + 77;  // no such job: the foreign key refuses it
  try {
    results.add({row("x", 1.0, 0.1), row("y", 2.0, 0.1), bad});
    FAIL() << "the third row refers to no job";
  } catch (const DbError& e) {
    EXPECT_NE(std::string(e.what()).find("result 3 of 3"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(results.for_job(job).empty()) << "nothing of a failed add is kept";
}

TEST_F(ResultsTest, ResultWithoutValueIsRefused) {
  EXPECT_THROW(results.add({row("x", std::nan(""), 0.1)}), DbError);
  EXPECT_TRUE(results.for_job(job).empty());
}

TEST_F(ResultsTest, AmendmentIsANewRow) {
  results.add({row("x", 1.0, 0.1)});
  results.add({row("x", 1.1, 0.1)});
  const auto out = results.for_job(job);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_LT(out[0].id, out[1].id);
  EXPECT_EQ(out[0].value, 1.0);
  EXPECT_EQ(out[1].value, 1.1);
}

}  // namespace
}  // namespace navcal::db::test
