#pragma once
// User-style vehicle models for the model benchmarks (bench_models.cpp), written from the docs
// (docs/concepts.md, docs/tutorial-own-model.md) the way a user of dpems writes their own vehicle:
// the physics as small value types with their own interpolation tables, then each DP model in the
// point-split form (the fastest, docs/tutorial-own-model.md step 3) with `step_prepared` and
// `step` defined through `point_data` and `step_point`, and thin wrappers that expose only the
// plain (`step`) or the split (`prepare` + `step_prepared`) members of the same model, so that the
// three forms do exactly the same arithmetic and differ only in what the engine can hoist.
//
// Every parameter below is invented but plausible (a 1.6 t compact series hybrid); none comes
// from the reference data. The hand-written loops of bench_models.cpp call the same physics
// functions (`SeriesPowertrain::motor`, `GenSet::fuel_kg_s`, `battery_arc`, ...), so engine and
// loop agree to rounding.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <vector>

#include <dpems/dpems.hpp>
#include <dpems/simd.hpp>

namespace bench::models {

// ----------------------------------------------------------------------------------------------
// Tables (written by hand: uniform axes, linear / bilinear, clamped to the table)

/// y(x) on the uniform axis lo, lo + step, ...; linear, x clamped to the axis.
struct Table1 {
  double lo = 0, step = 1;
  std::vector<double> y;
  double operator()(double x) const {
    const double last = static_cast<double>(y.size() - 1);
    const double t = std::clamp((x - lo) / step, 0.0, last);
    const std::size_t i = std::min(static_cast<std::size_t>(t), y.size() - 2);
    const double w = t - static_cast<double>(i);
    return y[i] + w * (y[i + 1] - y[i]);
  }
};

/// z(a, b) on uniform axes a (n0 points, fastest in z) and b (n1 points); bilinear, clamped.
struct Table2 {
  double lo0 = 0, step0 = 1, lo1 = 0, step1 = 1;
  std::size_t n0 = 2, n1 = 2;
  std::vector<double> z;  // z[i0 + n0 * i1]
  double operator()(double a, double b) const {
    const double ta = std::clamp((a - lo0) / step0, 0.0, static_cast<double>(n0 - 1));
    const double tb = std::clamp((b - lo1) / step1, 0.0, static_cast<double>(n1 - 1));
    const std::size_t i = std::min(static_cast<std::size_t>(ta), n0 - 2);
    const std::size_t j = std::min(static_cast<std::size_t>(tb), n1 - 2);
    const double wa = ta - static_cast<double>(i), wb = tb - static_cast<double>(j);
    const double* r0 = &z[i + n0 * j];
    const double* r1 = r0 + n0;
    return (1 - wb) * ((1 - wa) * r0[0] + wa * r0[1]) + wb * ((1 - wa) * r1[0] + wa * r1[1]);
  }
};

// ----------------------------------------------------------------------------------------------
// Physics

/// Per-stage input: mean speed and acceleration of the stage (from the drive cycle).
struct Drive {
  double v_mps = 0, a_mps2 = 0;
};

struct MotorDemand {
  bool feasible = true;
  double p_el_W = 0;  // electric power the traction motor draws (< 0: recuperation)
};

/// Vehicle, single-ratio drive and traction motor of the series hybrid.
/// m = 1600 kg, r_w = 0.31 m, 1/2 rho c_d A = 0.5 * 1.2 * 0.62 m^2, c_r = 0.011, ratio 9.0 with
/// 96 % efficiency, motor inertia 0.05 kg m^2; motor 280 N m / 90 kW up to 1100 rad/s, its
/// efficiency a 12 x 15 table (speed 0..1100 rad/s x |torque| 0..280 N m) built from a loss model
/// P_loss = 400 W + 0.05 T^2 + 0.6 omega + 5e-7 omega^3, read by bilinear interpolation. The
/// friction brake takes what the motor cannot recuperate; a traction demand above the motor's
/// limit is infeasible.
struct SeriesPowertrain {
  double mass_kg = 1600, wheel_m = 0.31, half_rho_cda = 0.5 * 1.2 * 0.62,
         roll_N = 0.011 * 1600 * 9.81;
  double ratio = 9.0, eta_fd = 0.96, motor_inertia = 0.05;
  double motor_t_max = 280, motor_p_max = 90e3, motor_w_max = 1100;
  Table2 motor_eta = motor_map();

  static Table2 motor_map() {
    Table2 t{.lo0 = 0, .step0 = 100, .lo1 = 0, .step1 = 20, .n0 = 12, .n1 = 15, .z = {}};
    t.z.resize(t.n0 * t.n1);
    for (std::size_t j = 0; j < t.n1; ++j)
      for (std::size_t i = 0; i < t.n0; ++i) {
        const double w = 100.0 * static_cast<double>(i), tq = 20.0 * static_cast<double>(j);
        const double p = w * tq, loss = 400 + 0.05 * tq * tq + 0.6 * w + 5e-7 * w * w * w;
        t.z[i + t.n0 * j] = p > 0 ? p / (p + loss) : 0.6;  // the row/column at 0 only blends
      }
    return t;
  }
  double t_max(double w) const { return std::min(motor_t_max, motor_p_max / std::max(w, 1.0)); }

  MotorDemand motor(const Drive& d) const {
    const double v = d.v_mps, a = d.a_mps2;
    const double tw = ((v > 0 ? roll_N : 0.0) + half_rho_cda * v * v + mass_kg * a) * wheel_m;
    const double w = ratio * v / wheel_m, dw = ratio * a / wheel_m;
    if (w <= 0) return {true, 0.0};  // standstill
    const double td = (tw > 0 ? tw / ratio / eta_fd : tw / ratio * eta_fd) + motor_inertia * dw;
    const double tmax = t_max(w);
    const double tm = std::max(td, -tmax);  // recuperation up to the limit, brake the rest
    if (w > motor_w_max || tm > tmax) return {false, 0.0};
    const double eta = motor_eta(w, std::abs(tm));
    return {true, tm > 0 ? w * tm / eta : w * tm * eta};
  }
};

/// Engine-generator set: electric power P in [0, p_max]; fuel rate (kg/s) of a quadratic
/// Willans-type line, 0 when off (P = 0): about 255 g/kWh at 30 kW, 700 g/kWh at 750 W.
struct GenSet {
  double p_max_W = 60e3;
  double c0 = 1.0e-4, c1 = 6.0e-8, c2 = 2.5e-13;  // kg/s, kg/J, kg/(J W)
  double running_kg_s(double p) const { return c0 + p * (c1 + p * c2); }
  double fuel_kg_s(double p) const { return p > 0 ? running_kg_s(p) : 0.0; }
};

/// Battery pack: 96 cells in series, V_oc(SOC) an 11-point table (288..401 V), R(SOC) an
/// 11-point table (0.11..0.18 ohm) scaled by exp(0.025 (25 - theta)) with the cell temperature
/// theta (degC; x1.87 at 0 degC); 26 Ah; current limits -150..250 A; coulombic efficiency 0.98
/// when charging. Lumped thermal model: C dtheta/dt = R I^2 - hA (theta - 25 degC), C = 20 kJ/K,
/// hA = 12 W/K.
struct Battery {
  Table1 ocv{
      0.0, 0.1, {288.0, 331.2, 340.8, 347.5, 353.3, 359.0, 366.7, 374.4, 382.1, 390.7, 401.3}};
  Table1 r0{0.0, 0.1, {0.18, 0.15, 0.13, 0.12, 0.115, 0.11, 0.11, 0.112, 0.115, 0.12, 0.13}};
  double capacity_As = 26 * 3600.0, i_max = 250, i_min = -150, eta_charge = 0.98;
  double r_temp_coeff = 0.025, heat_capacity_J_K = 20e3, hA_W_K = 12, ambient_C = 25;
  double r_ohm(double soc, double theta) const {
    return r0(soc) * std::exp(r_temp_coeff * (25 - theta));
  }
};

/// The battery at one state point: what a point-split model keeps per grid point (every field
/// a double, so the engine stores it as a structure of arrays, docs/concepts.md).
struct Cell {
  double voc, voc2, four_r, inv_2r, r, cool_W;
};
inline Cell cell_at(const Battery& b, double soc, double theta) {
  const double v = b.ocv(soc), r = b.r_ohm(soc, theta);
  return {v, v * v, 4 * r, 0.5 / r, r, b.hA_W_K * (theta - b.ambient_C)};
}

/// One arc of the battery: current for the bus power pb (W), branch-free (docs: selects).
struct Arc {
  double i, is;  // terminal current, SOC current (coulombic efficiency when charging)
  bool ok;
};
inline Arc battery_arc(const Cell& c, double pb, const Battery& b) {
  const double disc = c.voc2 - c.four_r * pb;
  const bool real = disc >= 0;
  const double i = (c.voc - std::sqrt(real ? disc : 0.0)) * c.inv_2r;
  const double is = i > 0 ? i : b.eta_charge * i;
  return {i, is, static_cast<bool>(real & (i <= b.i_max) & (i >= b.i_min))};
}

/// Engine coolant (model 4): the fuel rate is raised by up to 30 % when cold,
/// f(theta_e) = 1 + 0.3 clamp((90 - theta_e) / 70, 0, 1); 28 % of the fuel power that does not
/// become electric power heats the coolant (C_e = 40 kJ/K); it loses 40 W/K to 25 degC air and
/// the radiator 1500 W/K above 95 degC. H = 42.5 MJ/kg.
struct Coolant {
  double heat_capacity_J_K = 40e3, to_coolant = 0.28, lhv_J_kg = 42.5e6;
  double loss_W_K = 40, ambient_C = 25, radiator_W_K = 1500, thermostat_C = 95;
  // templates over the number type (double, or a dpems::simd::batch for the vector steps)
  template <class T>
  DPEMS_SIMD_INLINE T cold_factor(const T& te) const {
    return 1.0 + 0.3 * dpems::simd::min(dpems::simd::max((90.0 - te) * (1.0 / 70), 0.0), 1.0);
  }
  template <class T>
  DPEMS_SIMD_INLINE T loss_W(const T& te) const {
    return loss_W_K * (te - ambient_C) + radiator_W_K * dpems::simd::max(te - thermostat_C, 0.0);
  }
};

// ----------------------------------------------------------------------------------------------
// DP models (point-split form; `step_prepared` and `step` through `step_point`)

/// Prepared part of the SOC models: battery bus power and fuel of one (stage, control).
struct BusPrep {
  bool feasible;  // false: the control is vetoed for every state point of the stage
  double pb_W, fuel_kg;
};

/// Model 1: series hybrid, state SOC, control generator power P_g.
/// Per-point data of the one-state models (SeriesSoc, RangeExtender): the cell at 25 C.
struct SocPoint {
  double voc, voc2, four_r, inv_2r;
};
inline SocPoint soc_point(const Battery& b, double soc) {
  const Cell c = cell_at(b, soc, 25.0);
  return {c.voc, c.voc2, c.four_r, c.inv_2r};
}
/// The one-state models' step: the prepared bus power through the battery at that point.
inline dpems::StepResult<1> soc_step(const Battery& b, double soc_per_As, double soc,
                                     const SocPoint& d, const BusPrep& p, const dpems::Stage& s) {
  const Arc a = battery_arc({d.voc, d.voc2, d.four_r, d.inv_2r, 0, 0}, p.pb_W, b);
  dpems::StepResult<1> r;
  r.next[0] = soc - a.is * (s.dt_s * soc_per_As);
  r.cost = p.fuel_kg;
  r.feasible = a.ok;
  return r;
}

/// What the series hybrid models share: the powertrain, genset and battery, and the prepared part
/// of a control (bus power, fuel).
struct SeriesParts {
  using Exogenous = Drive;
  using Prepared = BusPrep;
  SeriesPowertrain drive;
  GenSet gen;
  Battery bat;
  double aux_W = 600;
  // 1 / capacity, 1 / heat capacity: no division left per arc (docs/tutorial-own-model.md)
  double soc_per_As = 1 / bat.capacity_As, temp_per_J = 1 / bat.heat_capacity_J_K;

  Prepared prepare(const dpems::Control<1>& u, const Drive& w, const dpems::Stage& s) const {
    const MotorDemand m = drive.motor(w);
    return {m.feasible, m.p_el_W + aux_W - u[0], gen.fuel_kg_s(u[0]) * s.dt_s};
  }
};

struct SeriesSoc : SeriesParts {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  using PointData = SocPoint;
  PointData point_data(const dpems::State<1>& x) const { return soc_point(bat, x[0]); }
  dpems::StepResult<1> step_point(const dpems::State<1>& x, const PointData& d, const Prepared& p,
                                  const dpems::Stage& s) const {
    return soc_step(bat, soc_per_As, x[0], d, p, s);
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    if (!p.feasible) return {.feasible = false};
    return step_point(x, point_data(x), p, s);
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<1>& u, const Drive& w,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};

/// Model 2: the same series hybrid with the battery temperature as second state.
struct SeriesSocTemp : SeriesParts {
  static constexpr std::size_t state_dim = 2, control_dim = 1;
  using PointData = Cell;
  PointData point_data(const dpems::State<2>& x) const { return cell_at(bat, x[0], x[1]); }
  dpems::StepResult<2> step_point(const dpems::State<2>& x, const PointData& d, const Prepared& p,
                                  const dpems::Stage& s) const {
    const Arc a = battery_arc(d, p.pb_W, bat);
    dpems::StepResult<2> r;
    r.next[0] = x[0] - a.is * (s.dt_s * soc_per_As);
    r.next[1] = x[1] + (s.dt_s * temp_per_J) * (d.r * a.i * a.i - d.cool_W);
    r.cost = p.fuel_kg;
    r.feasible = a.ok;
    return r;
  }
  dpems::StepResult<2> step_prepared(const dpems::State<2>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    if (!p.feasible) return {.feasible = false};
    return step_point(x, point_data(x), p, s);
  }
  dpems::StepResult<2> step(const dpems::State<2>& x, const dpems::Control<1>& u, const Drive& w,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};

/// Model 3: range extender, state SOC, controls (engine on/off, generator power). A larger pack
/// (60 Ah, half the resistance, -250..400 A), a 30 kW genset that burns idle fuel when on at P_g =
/// 0; winter cabin heating: 2.5 kW electric when the engine is off, 0.6 kW when on (coolant heat).
/// Off with P_g > 0 is vetoed in `prepare` (the 2-D control grid enumerates 2 x 31 = 62 controls,
/// 32 of them admissible).
struct RangeExtenderParts {
  using Exogenous = Drive;
  using Prepared = BusPrep;
  SeriesPowertrain drive;
  GenSet gen{.p_max_W = 30e3, .c0 = 1.5e-4, .c1 = 6.2e-8, .c2 = 4e-13};
  Battery bat{.r0 = {0.0,
                     0.1,
                     {0.09, 0.075, 0.065, 0.06, 0.0575, 0.055, 0.055, 0.056, 0.0575, 0.06, 0.065}},
              .capacity_As = 60 * 3600.0,
              .i_max = 400,
              .i_min = -250};
  double aux_off_W = 2500, aux_on_W = 600;
  // 1 / capacity, 1 / heat capacity: no division left per arc (docs/tutorial-own-model.md)
  double soc_per_As = 1 / bat.capacity_As, temp_per_J = 1 / bat.heat_capacity_J_K;

  Prepared prepare(const dpems::Control<2>& u, const Drive& w, const dpems::Stage& s) const {
    const MotorDemand m = drive.motor(w);
    const bool on = u[0] > 0.5;
    const double aux = on ? aux_on_W : aux_off_W;
    return {m.feasible && (on || u[1] <= 0.0), m.p_el_W + aux - u[1],
            (on ? gen.running_kg_s(u[1]) : 0.0) * s.dt_s};
  }
};

struct RangeExtender : RangeExtenderParts {
  static constexpr std::size_t state_dim = 1, control_dim = 2;
  using PointData = SocPoint;
  PointData point_data(const dpems::State<1>& x) const { return soc_point(bat, x[0]); }
  dpems::StepResult<1> step_point(const dpems::State<1>& x, const PointData& d, const Prepared& p,
                                  const dpems::Stage& s) const {
    return soc_step(bat, soc_per_As, x[0], d, p, s);
  }
  dpems::StepResult<1> step_prepared(const dpems::State<1>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    if (!p.feasible) return {.feasible = false};
    return step_point(x, point_data(x), p, s);
  }
  dpems::StepResult<1> step(const dpems::State<1>& x, const dpems::Control<2>& u, const Drive& w,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};

/// Model 4: series hybrid with SOC, battery temperature and engine coolant temperature.
struct ThreeStateParts {
  using Exogenous = Drive;
  struct Prepared {
    bool feasible;
    double pb_W, fuel_warm_kg, heat_fuel_W, heat_pg_W;  // fuel and coolant heat of a warm engine
  };
  SeriesPowertrain drive;
  GenSet gen;
  Battery bat;
  Coolant coolant;
  double aux_W = 600;
  // 1 / capacity, 1 / heat capacity: no division left per arc (docs/tutorial-own-model.md)
  double soc_per_As = 1 / bat.capacity_As, temp_per_J = 1 / bat.heat_capacity_J_K;
  double coolant_per_J = 1 / coolant.heat_capacity_J_K;

  Prepared prepare(const dpems::Control<1>& u, const Drive& w, const dpems::Stage& s) const {
    const MotorDemand m = drive.motor(w);
    const double mf = gen.fuel_kg_s(u[0]);
    return {m.feasible, m.p_el_W + aux_W - u[0], mf * s.dt_s,
            coolant.to_coolant * coolant.lhv_J_kg * mf, coolant.to_coolant * u[0]};
  }
};

struct SeriesThreeState : ThreeStateParts {
  static constexpr std::size_t state_dim = 3, control_dim = 1;
  struct PointData {
    double voc, voc2, four_r, inv_2r, r, cool_W, cold_factor, coolant_loss_W;
  };
  PointData point_data(const dpems::State<3>& x) const {
    const Cell c = cell_at(bat, x[0], x[1]);
    return {c.voc,
            c.voc2,
            c.four_r,
            c.inv_2r,
            c.r,
            c.cool_W,
            coolant.cold_factor(x[2]),
            coolant.loss_W(x[2])};
  }
  dpems::StepResult<3> step_point(const dpems::State<3>& x, const PointData& d, const Prepared& p,
                                  const dpems::Stage& s) const {
    const Arc a = battery_arc({d.voc, d.voc2, d.four_r, d.inv_2r, d.r, d.cool_W}, p.pb_W, bat);
    dpems::StepResult<3> r;
    r.next[0] = x[0] - a.is * (s.dt_s * soc_per_As);
    r.next[1] = x[1] + (s.dt_s * temp_per_J) * (d.r * a.i * a.i - d.cool_W);
    r.next[2] = x[2] + (s.dt_s * coolant_per_J) *
                           (d.cold_factor * p.heat_fuel_W - p.heat_pg_W - d.coolant_loss_W);
    r.cost = p.fuel_warm_kg * d.cold_factor;
    r.feasible = a.ok;
    return r;
  }
  dpems::StepResult<3> step_prepared(const dpems::State<3>& x, const Prepared& p,
                                     const dpems::Stage& s) const {
    if (!p.feasible) return {.feasible = false};
    return step_point(x, point_data(x), p, s);
  }
  dpems::StepResult<3> step(const dpems::State<3>& x, const dpems::Control<1>& u, const Drive& w,
                            const dpems::Stage& s) const {
    return step_prepared(x, prepare(u, w, s), s);
  }
};

// ----------------------------------------------------------------------------------------------
// Vector steps (docs/concepts.md, "The vector step"): the same physics with the per-state part
// written once as a template over the number type T (double, or dpems::simd::batch<W> when the
// engine runs W grid points per call) and no point data: a split model whose `step_prepared` is
// the template. Its tables are dpems::simd's (the same breakpoints and values as Battery's).

namespace ds = dpems::simd;

inline dpems::Axis axis_of(const Table1& t) {
  return dpems::Axis::uniform(t.lo, t.lo + t.step * static_cast<double>(t.y.size() - 1),
                              t.y.size());
}

/// The battery's tables for templated steps.
struct BatteryTables {
  ds::UniformTable1D ocv, r0;
  explicit BatteryTables(const Battery& b)
      : ocv(axis_of(b.ocv), b.ocv.y, "V_oc"), r0(axis_of(b.r0), b.r0.y, "R_0") {}
};

/// battery_arc for T points at once: current and SOC current for the bus power pb (W).
template <class T>
struct ArcT {
  T i, is;
  ds::mask_t<T> ok;
};
template <class T>
DPEMS_SIMD_INLINE ArcT<T> battery_arc_t(const T& voc, const T& r, double pb, const Battery& b) {
  const T disc = voc * voc - (4.0 * pb) * r;
  const T i = (voc - ds::sqrt(ds::max(disc, 0.0))) / (2.0 * r);
  return {i, ds::select(i > 0.0, i, b.eta_charge * i),
          (disc >= 0.0) && (i <= b.i_max) && (i >= b.i_min)};
}

/// The one-state models' templated step: the prepared bus power through the battery at 25 C.
template <class T>
DPEMS_SIMD_INLINE ds::Result<1, T> soc_step_t(const BatteryTables& tab, const Battery& b,
                                              double soc_per_As, const ds::State<1, T>& x,
                                              const BusPrep& p, const dpems::Stage& s) {
  const T soc = x[0];
  const ArcT<T> a = battery_arc_t(tab.ocv.clamped(soc), tab.r0.clamped(soc), p.pb_W, b);
  return {.next = {soc - a.is * (s.dt_s * soc_per_As)}, .cost = T(p.fuel_kg), .feasible = a.ok};
}

/// The two-state battery for T points at once (models 2 and 4): the arc of bus power pb (W) with
/// the resistance's temperature factor (ds::exp) at SOC x[0] and temperature x[1], and the next
/// SOC and temperature after dt_s.
template <class T>
struct ThermalArcT {
  ArcT<T> a;
  T soc, temp;  ///< next SOC and temperature
};
template <class T, std::size_t N>
DPEMS_SIMD_INLINE ThermalArcT<T> thermal_arc_t(const BatteryTables& tab, const Battery& b,
                                               double soc_per_As, double temp_per_J,
                                               const ds::State<N, T>& x, double pb, double dt_s) {
  const T r = tab.r0.clamped(x[0]) * ds::exp(b.r_temp_coeff * (25.0 - x[1]));
  const ArcT<T> a = battery_arc_t(tab.ocv.clamped(x[0]), r, pb, b);
  const T cool = b.hA_W_K * (x[1] - b.ambient_C);
  return {a, x[0] - a.is * (dt_s * soc_per_As),
          x[1] + (dt_s * temp_per_J) * (r * a.i * a.i - cool)};
}

/// The plain vector step of a split model D (`prepare`, then D's templated `step_prepared`):
/// a base of the V models below, so that their `use_split = false` form is a vector step too.
template <class D, std::size_t N, std::size_t Nc>
struct StepFromSplit {
  template <class T>
  DPEMS_SIMD_INLINE ds::Result<N, T> step(const ds::State<N, T>& x, const dpems::Control<Nc>& u,
                                          const Drive& w, const dpems::Stage& s) const {
    const D& d = static_cast<const D&>(*this);
    const typename D::Prepared p = d.prepare(u, w, s);
    if (!p.feasible) return {.feasible = false};  // step_prepared is never given a veto
    return d.step_prepared(x, p, s);
  }
};

/// Model 1 with a vector step: SeriesSoc's `prepare`, the battery per state as a template.
struct SeriesSocV : SeriesParts, StepFromSplit<SeriesSocV, 1, 1> {
  static constexpr std::size_t state_dim = 1, control_dim = 1;
  BatteryTables tab{bat};
  template <class T>
  DPEMS_SIMD_INLINE ds::Result<1, T> step_prepared(const ds::State<1, T>& x, const Prepared& p,
                                                   const dpems::Stage& s) const {
    return soc_step_t(tab, bat, soc_per_As, x, p, s);
  }
};

/// Model 2 with a vector step: the resistance's temperature factor per arc (ds::exp).
struct SeriesSocTempV : SeriesParts, StepFromSplit<SeriesSocTempV, 2, 1> {
  static constexpr std::size_t state_dim = 2, control_dim = 1;
  BatteryTables tab{bat};
  template <class T>
  DPEMS_SIMD_INLINE ds::Result<2, T> step_prepared(const ds::State<2, T>& x, const Prepared& p,
                                                   const dpems::Stage& s) const {
    const ThermalArcT<T> t = thermal_arc_t(tab, bat, soc_per_As, temp_per_J, x, p.pb_W, s.dt_s);
    return {.next = {t.soc, t.temp}, .cost = T(p.fuel_kg), .feasible = t.a.ok};
  }
};

/// Model 3 with a vector step.
struct RangeExtenderV : RangeExtenderParts, StepFromSplit<RangeExtenderV, 1, 2> {
  static constexpr std::size_t state_dim = 1, control_dim = 2;
  BatteryTables tab{bat};
  template <class T>
  DPEMS_SIMD_INLINE ds::Result<1, T> step_prepared(const ds::State<1, T>& x, const Prepared& p,
                                                   const dpems::Stage& s) const {
    return soc_step_t(tab, bat, soc_per_As, x, p, s);
  }
};

/// Model 4 with a vector step.
struct ThreeStateV : ThreeStateParts, StepFromSplit<ThreeStateV, 3, 1> {
  static constexpr std::size_t state_dim = 3, control_dim = 1;
  BatteryTables tab{bat};
  template <class T>
  DPEMS_SIMD_INLINE ds::Result<3, T> step_prepared(const ds::State<3, T>& x, const Prepared& p,
                                                   const dpems::Stage& s) const {
    const ThermalArcT<T> t = thermal_arc_t(tab, bat, soc_per_As, temp_per_J, x, p.pb_W, s.dt_s);
    const T cold = coolant.cold_factor(x[2]);
    return {.next = {t.soc, t.temp,
                     x[2] + (s.dt_s * coolant_per_J) *
                                (cold * p.heat_fuel_W - p.heat_pg_W - coolant.loss_W(x[2]))},
            .cost = p.fuel_warm_kg * cold,
            .feasible = t.a.ok};
  }
};

// ----------------------------------------------------------------------------------------------
// The plain and split forms of a point-split model: wrappers that expose only `step`, or only
// `Prepared` / `prepare` / `step_prepared` (+ `step`). The arithmetic per evaluation is the
// model's own; what changes is what the engine may compute once per (stage, control) or per point.

template <class M>
struct Plain {
  static constexpr std::size_t state_dim = M::state_dim, control_dim = M::control_dim;
  using Exogenous = typename M::Exogenous;
  M m;
  // a template: M's vector step, when M has one, stays a vector step (T = a batch)
  template <class T>
  DPEMS_SIMD_INLINE auto step(const std::array<T, state_dim>& x,
                              const dpems::Control<control_dim>& u, const Exogenous& w,
                              const dpems::Stage& s) const -> decltype(m.step(x, u, w, s)) {
    return m.step(x, u, w, s);
  }
};

template <class M>
struct Split {
  static constexpr std::size_t state_dim = M::state_dim, control_dim = M::control_dim;
  using Exogenous = typename M::Exogenous;
  using Prepared = typename M::Prepared;
  M m;
  Prepared prepare(const dpems::Control<control_dim>& u, const Exogenous& w,
                   const dpems::Stage& s) const {
    return m.prepare(u, w, s);
  }
  template <class T>
  DPEMS_SIMD_INLINE auto step_prepared(const std::array<T, state_dim>& x, const Prepared& p,
                                       const dpems::Stage& s) const
      -> decltype(m.step_prepared(x, p, s)) {
    return m.step_prepared(x, p, s);
  }
  template <class T>
  DPEMS_SIMD_INLINE auto step(const std::array<T, state_dim>& x,
                              const dpems::Control<control_dim>& u, const Exogenous& w,
                              const dpems::Stage& s) const -> decltype(m.step(x, u, w, s)) {
    return m.step(x, u, w, s);
  }
};

static_assert(dpems::form_of<SeriesSoc>() == dpems::ModelForm::point_split);
static_assert(dpems::form_of<Split<SeriesSoc>>() == dpems::ModelForm::split);
static_assert(dpems::form_of<Plain<SeriesSoc>>() == dpems::ModelForm::plain);
static_assert(dpems::form_of<SeriesSocV>() == dpems::ModelForm::split);
static_assert(dpems::detail::vector_step<SeriesSocV, dpems::ModelForm::split>());
static_assert(dpems::detail::vector_step<Plain<SeriesSocV>, dpems::ModelForm::plain>());
static_assert(!dpems::detail::vector_step<Plain<SeriesSoc>, dpems::ModelForm::plain>());

}  // namespace bench::models
