// Must not compile: Prepared has no default constructor (the engine keeps one per control).
#include <dpems/dpems.hpp>
struct NoDefault {
  static constexpr std::size_t state_dim = 1;
  static constexpr std::size_t control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>&, const dpems::Control<1>&, const Exogenous&,
                            const dpems::Stage&) const {
    return {};
  }
  struct Prepared {
    explicit Prepared(double v) : a(v) {}
    double a;
  };
  Prepared prepare(const dpems::Control<1>& u, const Exogenous&, const dpems::Stage&) const {
    return Prepared(u[0]);
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>&, const Prepared&,
                                     const dpems::Stage&) const {
    return {};
  }
};
int main() {
  dpems::Problem<NoDefault> p;
  (void)p;
}
