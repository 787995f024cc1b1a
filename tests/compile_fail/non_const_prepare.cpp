// Must not compile: a split model whose prepare is not const (it would silently run as a plain
// model, slower).
#include <dpems/dpems.hpp>
struct NonConstPrepare {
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
  Prepared prepare(const dpems::Control<1>&, const Exogenous&, const dpems::Stage&) { return {}; }
  dpems::StepResult<1> step_prepared(const dpems::State<1>&, const Prepared&,
                                     const dpems::Stage&) const {
    return {};
  }
};
int main() {
  dpems::Problem<NonConstPrepare> p;
  (void)p;
}
