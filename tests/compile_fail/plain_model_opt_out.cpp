// Must compile: a plain model with a member named like the split form (here: prepare, a helper
// of its own) opts out with plain_model and is evaluated through step alone.
#include <dpems/dpems.hpp>
struct OptedOut {
  static constexpr std::size_t state_dim = 1;
  static constexpr std::size_t control_dim = 1;
  struct Exogenous {};
  dpems::StepResult<1> step(const dpems::State<1>&, const dpems::Control<1>&, const Exogenous&,
                            const dpems::Stage&) const {
    return {};
  }
  static constexpr bool plain_model = true;
  double prepare(double v) const { return 2 * v; }
};
int main() {
  dpems::Problem<OptedOut> p;
  (void)p;
  static_assert(dpems::form_of<OptedOut>() == dpems::ModelForm::plain);
}
