// Must not compile: prepare and step_prepared without a Prepared type.
#include <dpems/dpems.hpp>
struct NoPreparedType {
  static constexpr std::size_t state_dim = 1;
  static constexpr std::size_t control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>&, const dpems::Control<1>&, const Exogenous&,
                            const dpems::Stage&) const {
    return {};
  }
  double prepare(const dpems::Control<1>& u, const Exogenous&, const dpems::Stage&) const {
    return u[0];
  }
};
int main() {
  dpems::Problem<NoPreparedType> p;
  (void)p;
}
