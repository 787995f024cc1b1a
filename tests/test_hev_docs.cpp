// docs/hev.md's formulas, written out here from the text, against what the code runs (issue 14,
// item 5: an implementation from the docs alone must match the program).
#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include <dpems/hev/components.hpp>
#include <dpems/hev/parallel_hev.hpp>

using namespace dpems::hev;

namespace {
const std::string data = DPEMS_DATA_DIR;
const ParallelHev& hev() {
  static const ParallelHev h = ParallelHev::load(data);
  return h;
}
// docs/hev.md, "Engine": T_drag clamped to [112, 503] rad/s; eta_e and T_max linear with
// extrapolation from the first/last two rows. engine.csv's first rows: 112 -> (22.24, 0.423,
// 129), 168 -> (22.24, 0.420, 163).
// rows 224 -> 22.47 and 280 -> 23.37 for the braking and coasting stages
double doc_drag(double w) {
  if (w <= 168) return 22.24;
  REQUIRE((w >= 224 && w <= 280));
  return 22.47 + (w - 224) * (23.37 - 22.47) / (280 - 224);
}
double doc_eta(double w) { return 0.423 + (w - 112) * (0.420 - 0.423) / (168 - 112); }
double doc_tmax(double w) { return 129 + (w - 112) * (163.0 - 129) / (168 - 112); }
}  // namespace

TEST_CASE("docs: rolling resistance 144 N = c_r (m g) exactly for the reference") {
  const Vehicle v;
  CHECK(v.rolling_coefficient == 144.0 / (1800.0 * 9.81));
  CHECK(v.rolling_force_N() == 144.0);
  CHECK(v.traction_force_N(10, 0.5) == 144.0 + 0.48 * 100 + 1800 * 0.5);
}

TEST_CASE("docs: wheel, crank speed, d-omega, T_c and T_tot at a driving stage") {
  const CycleStage w{5.0, 0.6, 2};
  const double r = 9.6;
  const double Tw = (144 + 0.48 * 25 + 1800 * 0.6) * 0.3;
  const double omega = r * 5.0 / 0.3, domega = r * 0.6 / 0.3;  // dω = r a / r_w
  const double Tc = Tw / r / 0.95;                             // driving: losses on input
  for (double u : {-0.5, 0.0, 0.4}) {
    const Powertrain p = hev().powertrain(u, 2, w);
    const double Ttot = 0.14 * domega + doc_drag(omega) + 0.03 * domega + Tc;
    CHECK(p.wheel_torque_Nm == Approx(Tw).epsilon(1e-14));
    CHECK(p.crank_speed_rad_s == Approx(omega).epsilon(1e-14));
    CHECK(p.crank_torque_Nm == Approx(Tc).epsilon(1e-14));
    CHECK(p.total_torque_Nm == Approx(Ttot).epsilon(1e-13));
    CHECK(p.engine_torque_Nm == Approx((1 - u) * Ttot).epsilon(1e-13));
    CHECK(p.motor_torque_Nm == Approx(u * Ttot).epsilon(1e-13));
    if (p.feasible) {
      const double fuel = (1 - u) * Ttot * omega / (doc_eta(omega) * 42.5e6);
      CHECK(p.fuel_rate_kg_s == Approx(fuel).epsilon(1e-12));
    }
  }
  // u = 1: the engine is declutched, its drag and inertia leave T_tot
  const Powertrain e = hev().powertrain(1.0, 2, w);
  CHECK(e.total_torque_Nm == Approx(0.03 * domega + Tc).epsilon(1e-13));
}

TEST_CASE("docs: braking means T_tot < 0, u < 0 is then infeasible, T_c with losses on output") {
  const CycleStage w{12.0, -1.5, 3};
  const double r = 6.3;
  const double Tw = (144 + 0.48 * 144 - 1800 * 1.5) * 0.3;
  REQUIRE(Tw < 0);
  const double omega = r * 12.0 / 0.3, domega = r * -1.5 / 0.3;
  const double Ttot = 0.14 * domega + doc_drag(omega) + 0.03 * domega + Tw / r * 0.95;
  REQUIRE(Ttot < 0);
  const Powertrain a = hev().powertrain(0.5, 3, w);
  CHECK(a.feasible);
  CHECK(a.engine_torque_Nm == 0);
  CHECK(a.brake_torque_Nm == Approx(-(1 - 0.5) * Ttot).epsilon(1e-13));
  CHECK(a.motor_torque_Nm == Approx(0.5 * Ttot).epsilon(1e-13));
  CHECK_FALSE(hev().powertrain(-0.2, 3, w).feasible);
  // T_w < 0 but T_tot > 0 (coasting with engine drag) is not braking: u < 0 is allowed
  const CycleStage coast{12.0, -0.2, 3};
  const Powertrain c = hev().powertrain(-0.2, 3, coast);
  REQUIRE(c.wheel_torque_Nm < 0);
  REQUIRE(c.total_torque_Nm > 0);
  CHECK(c.feasible);
}

TEST_CASE("docs: at standstill every u is feasible and nothing happens") {
  for (int g : {0, 1})
    for (double u = -1; u <= 1.0001; u += 0.1) {
      const Powertrain p = hev().powertrain(u, g, CycleStage{0.0, 0.0, g});
      CHECK(p.feasible);
      CHECK(p.engine_torque_Nm == 0);
      CHECK(p.motor_torque_Nm == 0);
      CHECK(p.fuel_rate_kg_s == 0);
      CHECK(p.motor_power_W == 0);
    }
}

TEST_CASE("docs: engine tables below 112 rad/s: drag clamped, efficiency and T_max extrapolated") {
  const Engine& e = hev().engine;
  for (double w : {100.0, 105.0, 111.0}) {
    CHECK(e.drag_Nm.clamped(w) == 22.24);
    CHECK(e.efficiency(w) == Approx(doc_eta(w)).epsilon(1e-13));
    CHECK(e.max_torque_Nm(w) == Approx(doc_tmax(w)).epsilon(1e-13));
  }
  CHECK(e.feasible(50.0, 100.0));
  CHECK_FALSE(e.feasible(50.0, 99.9));  // no torque below 100 rad/s
  CHECK(e.feasible(0.0, 50.0));
}

TEST_CASE("docs: alpha1 = 2hA / (1 + hA/(rho q c_p)), alpha2 = alpha3 = -alpha1/2") {
  const BatteryThermal t;
  const double hA = 25.0 * 0.19 * 0.145;
  const double a1 = 2 * hA / (1 + hA / (1.16 * 0.002 * 1007.0));
  CHECK(t.alpha1_W_per_K() == Approx(a1).epsilon(1e-14));
  CHECK(a1 == Approx(1.06385).margin(5e-6));
  CHECK(t.alpha2_W_per_K() == Approx(-a1 / 2).epsilon(1e-14));
  CHECK(t.alpha3_W_per_K() == Approx(-a1 / 2).epsilon(1e-14));
  // Q_d = alpha1 theta + alpha2 theta_in1 + alpha3 theta_in2
  CHECK(t.heat_removed_W(35.0) == Approx(a1 * (35.0 - 20.0)).epsilon(1e-13));
  CHECK(t.next_temp_C(30.0, 100.0, 1.0) ==
        Approx(30.0 + (100.0 - a1 * 10.0) / (3.84 * 800.0)).epsilon(1e-14));
}

TEST_CASE("docs: the battery step of study A and C") {
  const double soc = 0.5, P = 8000.0;
  const auto& b = hev().battery;
  const double V = b.open_circuit_V(soc), R = b.r_discharge_ohm(soc);
  const double I = (V - std::sqrt(V * V - 4 * R * P)) / (2 * R);
  const BatteryPoint bp = hev().battery_point(soc, P);
  CHECK(bp.current_A == Approx(I).epsilon(1e-13));
  CHECK(bp.heat_W == Approx(R * I * I).epsilon(1e-12));
  const BatteryPoint c = hev().battery_point(soc, -P);
  const double Rc = b.r_charge_ohm(soc);
  const double Ic = (V - std::sqrt(V * V + 4 * Rc * P)) / (2 * Rc);
  CHECK(c.soc_current_A == Approx(0.9 * Ic).epsilon(1e-13));
  // P_m = 0 uses R_chg (R = R_dis only for P_m > 0): current 0 either way
  CHECK(hev().battery_point(soc, 0.0).current_A == 0.0);
  CHECK(hev().battery_point(soc, 0.0).resistance_ohm == Rc);
}

TEST_CASE("docs: the temperature-dependent pack: 70 cells, 15 Ah columns, clamped") {
  const BatteryElectricByTemp p =
      BatteryElectricByTemp::from_csv(data + "/parallel_hev/li_ion_cell_by_temperature.csv");
  CHECK(p.capacity_As == 15.0 * 3600);
  CHECK(p.cells_in_series == 70);
  CHECK(p.max_discharge_A == 100);
  CHECK(p.max_charge_A == 125);
  CHECK(p.charge_efficiency == 0.9);
  // first row of the file: 0 C, SOC 0: voc 3.44 V, r_dis_15Ah 0.019651, r_chg_15Ah 0.009849
  CHECK(p.open_circuit_V(0.0, 0.0) == Approx(70 * 3.44).epsilon(1e-14));
  CHECK(p.r_discharge_ohm(0.0, 0.0) == Approx(70 * 0.019651).epsilon(1e-14));
  CHECK(p.r_charge_ohm(0.0, 0.0) == Approx(70 * 0.009849).epsilon(1e-14));
  CHECK(p.r_discharge_ohm.clamped(-10.0, 0.0) == p.r_discharge_ohm(0.0, 0.0));
  CHECK(p.r_discharge_ohm.clamped(60.0, 0.5) == p.r_discharge_ohm(41.0, 0.5));
}
