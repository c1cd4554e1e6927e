#include "navcal/core/uncertainty.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

namespace navcal::core {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
/// Two-sided 95 % quantile of the standard normal, Φ⁻¹(0.975).
constexpr double kZ95 = 1.959963984540054;

std::string quoted(const std::string& name) { return "'" + name + "'"; }

void check_component(const UncertaintyComponent& c) {
  if (!(c.standard_uncertainty >= 0.0) || !std::isfinite(c.standard_uncertainty))
    throw std::invalid_argument("uncertainty component " + quoted(c.name) +
                                ": standard uncertainty must be finite and >= 0");
  if (!std::isfinite(c.sensitivity))
    throw std::invalid_argument("uncertainty component " + quoted(c.name) + ": sensitivity coefficient must be finite");
  // +infinity is allowed (an exactly known Type B input); NaN, 0 and negative are not.
  if (!(c.degrees_of_freedom > 0.0))
    throw std::invalid_argument("uncertainty component " + quoted(c.name) +
                                ": degrees of freedom must be > 0 (infinity for an exactly known input)");
}

void check_non_negative(const std::string& name, const char* what, double v) {
  if (!(v >= 0.0) || !std::isfinite(v))
    throw std::invalid_argument("uncertainty component " + quoted(name) + ": " + what +
                                " must be finite and >= 0, got " + std::to_string(v));
}

// ---------------------------------------------------------------------------
// Student t quantile.
//
// The two-sided tail of Student's t with ν degrees of freedom is
//     P(|T| > t) = I_x(ν/2, 1/2),   x = ν/(ν + t²)
// (Abramowitz & Stegun 26.7.1 with 26.5.27), I_x the regularized incomplete
// beta function. I_x is evaluated by its continued fraction (DLMF 8.17.22) with
// the modified Lentz algorithm, switching to I_x(a,b) = 1 − I_{1−x}(b,a) where the
// fraction converges slowly (DLMF 8.17.4). The quantile is the root of
// P(|T| > t) = 0.05, found by bisection in ln t: the tail is strictly
// decreasing in t, so bisection cannot fail, and working in ln t keeps the very
// large quantiles of small fractional ν representable.

/// Continued fraction of DLMF 8.17.22 (without its prefactor).
double incomplete_beta_fraction(double a, double b, double x) {
  constexpr double tiny = 1e-300;
  constexpr double eps = 1e-16;
  constexpr int max_terms = 100000;
  // g = 1 + d1/(1 + d2/(1 + ...)), evaluated by modified Lentz; the fraction is 1/g.
  double f = 1.0;
  double C = 1.0;
  double D = 0.0;
  for (int n = 1; n <= max_terms; ++n) {
    const int m = n / 2;
    double d;
    if (n % 2 == 0) {
      d = m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m));
    } else {
      d = -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0));
    }
    D = 1.0 + d * D;
    if (std::abs(D) < tiny) D = tiny;
    C = 1.0 + d / C;
    if (std::abs(C) < tiny) C = tiny;
    D = 1.0 / D;
    const double delta = C * D;
    f *= delta;
    if (std::abs(delta - 1.0) < eps) return 1.0 / f;
  }
  throw std::invalid_argument("incomplete beta continued fraction did not converge (a=" + std::to_string(a) +
                              ", b=" + std::to_string(b) + ")");
}

/// I_x(a, b) given ln x and ln(1 − x), both computed by the caller without cancellation.
double regularized_incomplete_beta(double a, double b, double ln_x, double ln_1mx) {
  const double x = std::exp(ln_x);
  const double y = std::exp(ln_1mx);
  const double ln_beta = std::lgamma(a) + std::lgamma(b) - std::lgamma(a + b);
  const double ln_front = a * ln_x + b * ln_1mx - ln_beta;
  if (x < (a + 1.0) / (a + b + 2.0)) return std::exp(ln_front) / a * incomplete_beta_fraction(a, b, x);
  return 1.0 - std::exp(ln_front) / b * incomplete_beta_fraction(b, a, y);
}

/// P(|T| > e^s) for Student's t with ν degrees of freedom.
double two_sided_tail(double nu, double s) {
  // ln(1 − x) = ln(t²/(ν + t²)) = −ln(1 + ν/t²);  ln x = ln ν − 2s + ln(1 − x).
  const double ln_1mx = -std::log1p(nu * std::exp(-2.0 * s));
  const double ln_x = std::log(nu) - 2.0 * s + ln_1mx;
  return regularized_incomplete_beta(nu / 2.0, 0.5, ln_x, ln_1mx);
}

// ---------------------------------------------------------------------------
// Decimal rounding for reports.
//
// Rounding acts on the shortest decimal representation that round-trips to the
// double (std::to_chars), i.e. on the number as a person reads it. So 0.0125
// rounds to 0.013 although the nearest double is 0.01249999…; rounding the binary
// value would surprise the reader of the certificate.

struct Decimal {
  bool negative = false;
  std::string digits;  ///< significant digits d0 d1 … (d0 ≠ 0)
  int exponent = 0;    ///< value = d0.d1d2… × 10^exponent
};

Decimal to_decimal(double x) {
  std::array<char, 64> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), x, std::chars_format::scientific);
  if (res.ec != std::errc()) throw std::invalid_argument("cannot format value for rounding");
  const std::string s(buf.data(), res.ptr);
  Decimal d;
  std::size_t i = 0;
  if (s[i] == '-') {
    d.negative = true;
    ++i;
  }
  for (; i < s.size() && s[i] != 'e'; ++i) {
    if (s[i] != '.') d.digits.push_back(s[i]);
  }
  d.exponent = std::stoi(s.substr(i + 1));
  return d;
}

double from_decimal(bool negative, const std::string& digits, int exponent_of_last_digit) {
  const std::string s = (negative ? "-" : "") + digits + "e" + std::to_string(exponent_of_last_digit);
  double v = 0.0;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), v);
  if (res.ec != std::errc()) throw std::invalid_argument("cannot parse rounded value " + s);
  return v;
}

/// Round x to `decimals` digits after the decimal point (negative: to tens,
/// hundreds, …), half away from zero on the decimal representation. ±0 → +0.
double round_decimal(double x, int decimals) {
  if (x == 0.0 || !std::isfinite(x)) return x == 0.0 ? 0.0 : x;
  const Decimal d = to_decimal(x);
  // Digit i has place value 10^(exponent − i); keep those with place ≥ 10^(−decimals).
  const long keep = static_cast<long>(d.exponent) + decimals + 1;
  if (keep >= static_cast<long>(d.digits.size())) return x;  // already exact at this place
  if (keep < 0) return 0.0;                                   // below half a unit of the place
  std::string kept = d.digits.substr(0, static_cast<std::size_t>(keep));
  const bool round_up = d.digits[static_cast<std::size_t>(keep)] >= '5';
  if (round_up) {
    int i = static_cast<int>(kept.size()) - 1;
    for (; i >= 0 && kept[static_cast<std::size_t>(i)] == '9'; --i) kept[static_cast<std::size_t>(i)] = '0';
    if (i >= 0) {
      ++kept[static_cast<std::size_t>(i)];
    } else {
      kept.insert(kept.begin(), '1');
    }
  }
  if (kept.empty() || kept.find_first_not_of('0') == std::string::npos) return 0.0;
  return from_decimal(d.negative, kept, -decimals);
}

/// Number of decimals needed to write x exactly as its shortest representation.
int decimals_of(double x) {
  if (x == 0.0 || !std::isfinite(x)) return 0;
  const Decimal d = to_decimal(x);
  return static_cast<int>(d.digits.size()) - 1 - d.exponent;
}

}  // namespace

double UncertaintyComponent::contribution() const { return std::abs(sensitivity) * standard_uncertainty; }

UncertaintyComponent type_b_rectangular(std::string name, double half_width, double sensitivity) {
  check_non_negative(name, "rectangular half-width", half_width);
  UncertaintyComponent c{std::move(name), UncertaintyType::B, Distribution::Rectangular, half_width / std::sqrt(3.0),
                         sensitivity, kInf};
  check_component(c);
  return c;
}

UncertaintyComponent type_b_resolution(std::string name, double resolution, double sensitivity) {
  check_non_negative(name, "resolution", resolution);
  // A reading with resolution δ lies anywhere within ±δ/2: rectangular, u = δ/(2√3).
  UncertaintyComponent c{std::move(name), UncertaintyType::B, Distribution::Resolution,
                         resolution / (2.0 * std::sqrt(3.0)), sensitivity, kInf};
  check_component(c);
  return c;
}

UncertaintyComponent type_b_from_certificate(std::string name, double U, double k, double sensitivity) {
  check_non_negative(name, "certificate expanded uncertainty U", U);
  if (!(k > 0.0) || !std::isfinite(k))
    throw std::invalid_argument("uncertainty component " + quoted(name) + ": coverage factor k must be finite and > 0");
  UncertaintyComponent c{std::move(name), UncertaintyType::B, Distribution::Normal, U / k, sensitivity, kInf};
  check_component(c);
  return c;
}

UncertaintyComponent type_a(std::string name, double u, double dof, double sensitivity) {
  check_non_negative(name, "Type A standard uncertainty", u);
  // A Type A evaluation comes from a finite number of observations.
  if (!(dof > 0.0) || !std::isfinite(dof))
    throw std::invalid_argument("uncertainty component " + quoted(name) +
                                ": Type A degrees of freedom must be finite and > 0, got " + std::to_string(dof));
  UncertaintyComponent c{std::move(name), UncertaintyType::A, Distribution::Normal, u, sensitivity, dof};
  check_component(c);
  return c;
}

UncertaintyBudget::UncertaintyBudget(std::vector<UncertaintyComponent> components, CoveragePolicy policy)
    : policy_(policy) {
  components_.reserve(components.size());
  for (auto& c : components) add(std::move(c));
}

void UncertaintyBudget::add(UncertaintyComponent c) {
  check_component(c);
  components_.push_back(std::move(c));
}

double UncertaintyBudget::combined_standard_uncertainty() const {
  // Scaled sum of squares: safe for contributions far from 1 in either direction.
  double scale = 0.0;
  for (const auto& c : components_) scale = std::max(scale, c.contribution());
  if (scale == 0.0) return 0.0;
  double sum = 0.0;
  for (const auto& c : components_) {
    const double r = c.contribution() / scale;
    sum += r * r;
  }
  return scale * std::sqrt(sum);
}

double UncertaintyBudget::effective_degrees_of_freedom() const {
  // Welch–Satterthwaite (GUM G.4.1): ν_eff = u_c⁴ / Σ (c_i u_i)⁴/ν_i, written with
  // r_i = c_i u_i / u_c so that no fourth power under- or overflows.
  // Components with ν_i = ∞ or a zero contribution drop out; if nothing is
  // left (all Type B, or u_c = 0), ν_eff = ∞.
  const double uc = combined_standard_uncertainty();
  if (uc == 0.0) return kInf;
  double denom = 0.0;
  for (const auto& c : components_) {
    if (std::isinf(c.degrees_of_freedom)) continue;
    const double r = c.contribution() / uc;
    denom += (r * r) * (r * r) / c.degrees_of_freedom;
  }
  return denom > 0.0 ? 1.0 / denom : kInf;
}

double UncertaintyBudget::coverage_factor() const {
  switch (policy_) {
    case CoveragePolicy::Fixed2:
      return 2.0;
    case CoveragePolicy::StudentT95WhenSmall: {
      const double nu = effective_degrees_of_freedom();
      return nu < 30.0 ? student_t95(nu) : 2.0;
    }
  }
  return 2.0;
}

double UncertaintyBudget::expanded_uncertainty() const { return coverage_factor() * combined_standard_uncertainty(); }

double student_t95(double nu) {
  if (!(nu > 0.0)) throw std::invalid_argument("Student t: degrees of freedom must be > 0, got " + std::to_string(nu));
  if (std::isinf(nu)) return kZ95;
  if (nu > 2000.0) {
    // Cornish–Fisher expansion (A&S 26.7.5); the next term is O(ν⁻⁴), about 2·ν⁻⁴
    // < 1e-13 here, while the root search on the incomplete beta loses digits with
    // growing ν (about 1e-12 at ν = 3000, 1e-10 at ν = 10⁶).
    const double z = kZ95;
    const double z2 = z * z;
    const double g1 = (z2 + 1.0) * z / 4.0;
    const double g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0;
    const double g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0;
    return z + g1 / nu + g2 / (nu * nu) + g3 / (nu * nu * nu);
  }
  constexpr double p = 0.05;
  // The t quantile is never below the normal one: lower bracket ln z₉₅.
  double lo = std::log(kZ95);
  double step = 1.0;
  double hi = lo + step;
  // Largest ln t whose t is finite; beyond it (ν ≲ 0.003) the quantile is not a double.
  const double ln_max = std::log(std::numeric_limits<double>::max());
  while (two_sided_tail(nu, hi) > p) {
    lo = hi;
    step *= 2.0;
    hi = lo + step;
    if (hi > ln_max) {
      if (two_sided_tail(nu, ln_max) > p) return kInf;
      hi = ln_max;
      break;
    }
  }
  for (int it = 0; it < 200 && hi - lo > 1e-16 * std::abs(hi) + 1e-300; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (two_sided_tail(nu, mid) > p) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return std::exp(0.5 * (lo + hi));
}

RoundedResult round_for_report(double value, double U, int significant_digits) {
  // Rounding rule: JJF 1059.1-2012 allows U to be rounded normally or upward;
  // navcal rounds normally, half up (half away from zero for the value), to at most
  // `significant_digits` significant digits of U, and rounds the value to the
  // same decimal place. If rounding U carries into a new digit (0.0996 → 0.100),
  // the place moves one digit left so U keeps its significant digits (0.10).
  //
  // Special cases:
  //  - U = NaN means "no uncertainty available" (e.g. asymmetry with rates of one
  //    sign only): value and U pass through unrounded, decimals = 0.
  //  - U = 0 gives no rounding place: the value passes through unchanged and
  //    `decimals` is the number needed to print it exactly (shortest form).
  //  - a non-finite value with a finite U passes through; U is still rounded.
  //  - U < 0 or U = ±∞ and significant_digits < 1 are errors.
  if (significant_digits < 1)
    throw std::invalid_argument("round_for_report: significant_digits must be >= 1, got " +
                                std::to_string(significant_digits));
  if (std::isnan(U)) return {value, U, 0};
  if (!(U >= 0.0) || std::isinf(U))
    throw std::invalid_argument("round_for_report: expanded uncertainty must be finite and >= 0, got " +
                                std::to_string(U));
  if (U == 0.0) return {value, 0.0, decimals_of(value)};

  const Decimal du = to_decimal(U);
  int decimals = significant_digits - 1 - du.exponent;
  double U_r = round_decimal(U, decimals);
  if (to_decimal(U_r).exponent > du.exponent) {
    // Carry: 9.96 → 10.0 would show three digits; drop one place (exact, trailing 0).
    --decimals;
    U_r = round_decimal(U_r, decimals);
  }
  return {round_decimal(value, decimals), U_r, decimals};
}

}  // namespace navcal::core
