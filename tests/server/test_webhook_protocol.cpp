// The Standard Webhooks protocol: the signature, checked against the
// specification's reference vector and recomputed with libsodium independently
// of the server's code; the secrets; the URLs a webhook may have.
#include <gtest/gtest.h>

#include <regex>
#include <string>

#include "navcal/server/webhooks/protocol.hpp"
#include "webhook_receiver.hpp"

using namespace navcal;
using httptest::independent_signature;
namespace wh = server::webhooks;

// The example of the Standard Webhooks reference libraries' tests.
TEST(WebhookProtocol, SignatureMatchesTheSpecificationsReferenceVector) {
  EXPECT_EQ(wh::sign("whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw", "msg_p5jXN8AQM9LWM0D4loKWxJek", 1614265330,
                     R"({"test": 2432232314})"),
            "v1,g0hM9SsE+OTPJTGt/tmIKtSyZlE3uFJELVlNIOLJ1OE=");
}

TEST(WebhookProtocol, NewSecretsAreRandomAndSignaturesVerifyIndependently) {
  const std::string a = wh::new_secret(), b = wh::new_secret();
  EXPECT_TRUE(std::regex_match(a, std::regex("^whsec_[A-Za-z0-9+/]{43}=$"))) << a << " (32 bytes in base64)";
  EXPECT_NE(a, b);
  EXPECT_EQ(wh::secret_key(a).size(), 32u);
  const std::string body = R"({"type":"job.state_changed","data":{"job":{"id":1}}})";
  const std::string sig = wh::sign(a, "job-1-rev-2-state_changed", 1700000000, body);
  EXPECT_EQ(sig, independent_signature(a, "job-1-rev-2-state_changed", "1700000000", body));
  // A receiver recomputing over anything else than what was signed finds a mismatch.
  std::string tampered = body;
  tampered[tampered.find("1}")] = '2';
  EXPECT_NE(sig, independent_signature(a, "job-1-rev-2-state_changed", "1700000000", tampered));
  EXPECT_NE(sig, independent_signature(a, "job-1-rev-3-state_changed", "1700000000", body));
  EXPECT_NE(sig, independent_signature(a, "job-1-rev-2-state_changed", "1700000001", body));
  EXPECT_NE(sig, independent_signature(b, "job-1-rev-2-state_changed", "1700000000", body));
}

TEST(WebhookProtocol, MalformedSecretsAreRefused) {
  EXPECT_THROW(wh::secret_key("MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw"), std::invalid_argument) << "no prefix";
  EXPECT_THROW(wh::secret_key("whsec_c2hvcnQ="), std::invalid_argument) << "5 bytes: under 24";
  EXPECT_THROW(wh::secret_key("whsec_not base64!"), std::invalid_argument);
  EXPECT_THROW(wh::sign("whsec_", "id", 1, "{}"), std::invalid_argument);
}

TEST(WebhookProtocol, OnlyPlainHttpUrlsAreAccepted) {
  auto why = [](std::string_view url) {
    const auto r = wh::parse_http_url(url);
    return std::holds_alternative<std::string>(r) ? std::get<std::string>(r) : std::string();
  };
  EXPECT_NE(why("https://lims.example/hooks").find("TLS"), std::string::npos) << why("https://lims.example/hooks");
  EXPECT_NE(why("HTTPS://lims.example/hooks").find("https:// is not supported"), std::string::npos);
  EXPECT_NE(why("ftp://lims.example/").find("http://"), std::string::npos);
  EXPECT_NE(why("lims.example/hooks"), "");
  EXPECT_NE(why("http://"), "");
  EXPECT_NE(why("http://user:pw@lims.example/"), "");
  EXPECT_NE(why("http://lims.example/a#frag"), "");
  EXPECT_NE(why("http://lims.example:0/"), "");
  EXPECT_NE(why("http://lims.example:65536/"), "");
  EXPECT_NE(why("http://lims.example:/"), "");
  EXPECT_NE(why("http://lims example/"), "");
  EXPECT_NE(why("http://lims.example/a b"), "");
  EXPECT_NE(why("http://[::1/"), "");

  auto ok = [](std::string_view url) { return std::get<wh::HttpUrl>(wh::parse_http_url(url)); };
  auto u = ok("http://lims.example");
  EXPECT_EQ(u.host, "lims.example");
  EXPECT_EQ(u.port, "80");
  EXPECT_EQ(u.target, "/");
  EXPECT_EQ(u.host_header(), "lims.example");
  u = ok("HTTP://10.0.0.7:8081/hooks/navcal?lab=east");
  EXPECT_EQ(u.host, "10.0.0.7");
  EXPECT_EQ(u.port, "8081");
  EXPECT_EQ(u.target, "/hooks/navcal?lab=east");
  EXPECT_EQ(u.host_header(), "10.0.0.7:8081");
  u = ok("http://lims.example?x=1");
  EXPECT_EQ(u.target, "/?x=1");
  u = ok("http://[::1]:9000/h");
  EXPECT_EQ(u.host, "::1");
  EXPECT_EQ(u.host_header(), "[::1]:9000");
}

