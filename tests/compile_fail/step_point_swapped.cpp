// Must not compile: step_point takes the prepared part before the point data (swapped).
#include <dpems/dpems.hpp>
struct Swapped {
  static constexpr std::size_t state_dim = 1;
  static constexpr std::size_t control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>&, const dpems::Control<1>&, const Exogenous&,
                            const dpems::Stage&) const {
    return {};
  }
  struct Prepared {
    double a;
  };
  struct PointData {
    double v;
  };
  Prepared prepare(const dpems::Control<1>&, const Exogenous&, const dpems::Stage&) const {
    return {};
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>&, const Prepared&,
                                     const dpems::Stage&) const {
    return {};
  }
  PointData point_data(const dpems::State<1>&) const { return {}; }
  dpems::StepResult<1> step_point(const dpems::State<1>&, const Prepared&, const PointData&,
                                  const dpems::Stage&) const {
    return {};
  }
};
int main() {
  dpems::Problem<Swapped> p;
  (void)p;
}
