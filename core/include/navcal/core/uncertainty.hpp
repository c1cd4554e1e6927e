#pragma once
// Measurement uncertainty per JJF 1059.1-2012 (= GUM).
//
// A budget is a list of components, each a standard uncertainty u_i of an input
// quantity with its sensitivity coefficient c_i and degrees of freedom ν_i.
// u_c² = Σ (c_i u_i)² (uncorrelated inputs), ν_eff by Welch–Satterthwaite,
// k = 2 or t₉₅(ν_eff) when ν_eff is small, U = k·u_c.
#include <limits>
#include <string>
#include <vector>

namespace navcal::core {

enum class UncertaintyType { A, B };

/// How a Type B half-width becomes a standard uncertainty.
enum class Distribution {
  Normal,       ///< value given is already a standard uncertainty (or U/k)
  Rectangular,  ///< u = a/√3 for half-width a
  Triangular,   ///< u = a/√6
  Resolution,   ///< u = δ/(2√3) for resolution δ
};

struct UncertaintyComponent {
  std::string name;        ///< what the input is, in the lab's words
  UncertaintyType type;
  Distribution distribution;
  double standard_uncertainty;  ///< u_i, in the unit of the input quantity
  double sensitivity = 1.0;     ///< c_i = ∂y/∂x_i
  /// ν_i; infinity for Type B components taken as exactly known.
  double degrees_of_freedom = std::numeric_limits<double>::infinity();

  /// |c_i|·u_i, the contribution in the unit of the result.
  double contribution() const;
};

/// Make a Type B component from a half-width / resolution / U with k.
UncertaintyComponent type_b_rectangular(std::string name, double half_width, double sensitivity = 1.0);
UncertaintyComponent type_b_resolution(std::string name, double resolution, double sensitivity = 1.0);
UncertaintyComponent type_b_from_certificate(std::string name, double U, double k, double sensitivity = 1.0);
/// Type A from an experimental standard deviation of the mean.
UncertaintyComponent type_a(std::string name, double u, double dof, double sensitivity = 1.0);

/// Policy for the coverage factor.
enum class CoveragePolicy {
  Fixed2,               ///< k = 2 always
  StudentT95WhenSmall,  ///< k = t₉₅(ν_eff) when ν_eff < 30 (incl. fractional ν), else 2
};

class UncertaintyBudget {
 public:
  UncertaintyBudget() = default;
  explicit UncertaintyBudget(std::vector<UncertaintyComponent> components,
                             CoveragePolicy policy = CoveragePolicy::StudentT95WhenSmall);

  void add(UncertaintyComponent c);
  const std::vector<UncertaintyComponent>& components() const { return components_; }

  double combined_standard_uncertainty() const;  ///< u_c
  double effective_degrees_of_freedom() const;   ///< ν_eff (infinity if all Type B)
  double coverage_factor() const;                ///< k
  double expanded_uncertainty() const;           ///< U = k·u_c

 private:
  std::vector<UncertaintyComponent> components_;
  CoveragePolicy policy_ = CoveragePolicy::StudentT95WhenSmall;
};

/// Two-sided 95 % Student t quantile for ν degrees of freedom (ν may be
/// fractional, ν > 0). Returns 1.959964 for ν = ∞.
double student_t95(double nu);

/// A result as printed: U with at most two significant digits, value rounded to
/// the same decimal place (JJF 1059.1 §8). `decimals` is the number of digits
/// after the decimal point used for both (may be negative for large values).
struct RoundedResult {
  double value;
  double U;
  int decimals;
};
RoundedResult round_for_report(double value, double U, int significant_digits = 2);

}  // namespace navcal::core
