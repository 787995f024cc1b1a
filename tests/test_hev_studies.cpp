// The studies at reduced grids: physics along the optimum and the paper's qualitative result.

#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include <phev_study/studies.hpp>

using namespace dpems::hev;

namespace {
const std::string data = DPEMS_DATA_DIR;
struct Fixture {
  ParallelHev hev = ParallelHev::load(data);
  DriveCycle cycle = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  StudySettings st = [] {
    StudySettings s;
    s.soc_points = 31;
    s.temp_points = 21;
    s.control_points = 11;
    return s;
  }();
};
const Fixture& fx() {
  static const Fixture f;
  return f;
}
const StudyResult& study_a() {
  static const StudyResult r = run_study_a(fx().hev, fx().cycle, fx().st);
  return r;
}
const std::vector<double>& col(const StudyResult& r, const char* name) {
  const Column* c = r.column(name);
  REQUIRE(c != nullptr);
  return c->values;
}
}  // namespace

TEST_CASE("study A: the optimum ends in the SOC target and respects every limit", "[study]") {
  const StudyResult& a = study_a();
  REQUIRE(a.status == dpems::Status::optimal);
  CHECK(a.final_soc >= 0.55 - 1e-4);
  CHECK(a.final_soc <= 0.56 + 1e-4);
  CHECK(a.fuel_kg > 0);
  const auto& soc = col(a, "soc");
  const auto& I = col(a, "battery_current_A");
  const auto& Is = col(a, "battery_soc_current_A");
  const auto& Te = col(a, "engine_torque_Nm");
  const auto& Tm = col(a, "motor_torque_Nm");
  const auto& w = col(a, "crank_speed_rad_s");
  const auto& fuel = col(a, "fuel_rate_kg_s");
  const ParallelHev& h = fx().hev;
  double fuel_sum = 0;
  for (std::size_t k = 0; k + 1 < soc.size(); ++k) {
    INFO("stage " << k);
    CHECK(soc[k] >= 0.4 - 1e-12);
    CHECK(soc[k] <= 0.7 + 1e-12);
    // SOC change = integral of the SOC current over the stage
    CHECK(soc[k + 1] - soc[k] == Approx(-Is[k] * 1.0 / (6 * 3600)).margin(1e-12));
    CHECK(Is[k] <= 100 + 1e-9);
    CHECK(Is[k] >= -125 - 1e-9);
    CHECK(std::abs(Is[k]) <= std::abs(I[k]) + 1e-12);
    CHECK(Te[k] <= h.engine.max_torque_Nm(w[k]) + 1e-9);
    CHECK(std::abs(Tm[k]) <= h.motor.max_torque_Nm(w[k]) + 1e-9);
    if (Te[k] > 0) CHECK(w[k] >= 100);
    fuel_sum += fuel[k];
  }
  CHECK(fuel_sum == Approx(a.fuel_kg).epsilon(1e-9));
}

TEST_CASE("study A: per-stage energy balance at the wheels", "[study]") {
  const StudyResult& a = study_a();
  REQUIRE(a.status == dpems::Status::optimal);
  const ParallelHev& h = fx().hev;
  const auto& u = col(a, "u");
  const auto& Tw = col(a, "wheel_torque_Nm");
  const auto& Te = col(a, "engine_torque_Nm");
  const auto& Tm = col(a, "motor_torque_Nm");
  const auto& Tb = col(a, "brake_torque_Nm");
  const auto& w = col(a, "crank_speed_rad_s");
  const auto& P = col(a, "motor_power_W");
  const auto& I = col(a, "battery_current_A");
  const auto& Voc = col(a, "open_circuit_V");
  std::size_t moving = 0;
  for (std::size_t k = 0; k + 1 < u.size(); ++k) {
    const CycleStage& s = fx().cycle.stages[k];
    if (w[k] <= 0) continue;
    ++moving;
    INFO("stage " << k);
    const double r = h.transmission.ratio(s.gear);
    const double dw = r * s.accel_mps2 / 0.3;
    const double drag = (u[k] == 1.0 ? 0.0 : h.engine.drag_torque_Nm(w[k], dw)) + 0.03 * dw;
    // power delivered to the crankshaft by engine and motor, less brake, drag and inertia ...
    const double P_crank = (Te[k] + Tm[k] - Tb[k] - drag) * w[k];
    // ... equals the wheel power through the transmission losses
    const double P_wheel = Tw[k] * s.speed_mps / 0.3;
    const double expect = P_wheel > 0 ? P_wheel / 0.95 : P_wheel * 0.95;
    CHECK(P_crank == Approx(expect).margin(1e-6 * (1 + std::abs(expect))));
    // battery: terminal power = motor electric power
    CHECK(Voc[k] * I[k] - (P[k] > 0 ? h.battery.r_discharge_ohm(col(a, "soc")[k])
                                    : h.battery.r_charge_ohm(col(a, "soc")[k])) *
                              I[k] * I[k] ==
          Approx(P[k]).margin(1e-6 * (1 + std::abs(P[k]))));
  }
  CHECK(moving > 400);
}

TEST_CASE("studies B and C: the paper's qualitative result", "[study]") {
  const StudyResult& a = study_a();
  const StudyResult b = run_study_b(fx().hev, fx().cycle, fx().st, a);
  REQUIRE(b.status == dpems::Status::optimal);
  // A's optimum drives the pack far above 30 C when its temperature is simulated
  CHECK(b.peak_temp_C > 40);
  // B follows A's controls exactly: same fuel, same SOC
  CHECK(b.fuel_kg == Approx(a.fuel_kg).epsilon(1e-12));
  CHECK(b.final_soc == Approx(a.final_soc).epsilon(1e-12));
  const StudyResult c = run_study_c(fx().hev, fx().cycle, fx().st);
  REQUIRE(c.status == dpems::Status::optimal);
  for (double th : col(c, "temp_C")) {
    CHECK(th >= 10 - 1e-9);
    CHECK(th <= 30 + 1e-9);
  }
  CHECK(c.final_temp_C >= 15 - 1e-2);
  CHECK(c.final_temp_C <= 25 + 1e-2);
  CHECK(c.final_soc >= 0.55 - 1e-4);
  CHECK(c.final_soc <= 0.56 + 1e-4);
  // keeping the pack cool costs fuel
  CHECK(c.fuel_kg > a.fuel_kg);
  CHECK(c.peak_temp_C < b.peak_temp_C - 10);
}

TEST_CASE("the split HEV model equals its monolithic evaluation", "[study]") {
  // step() is defined through prepare + step_prepared; this checks the engine does not change
  // results when it uses the split: bit for bit with the portable kernel (the same operations
  // evaluate the model both ways; this file is compiled with -ffp-contract=off, as GCC fuses
  // multiply-adds by inlining context and then the forms agree to rounding, 4e-16 relative in
  // a native build). The AVX-512 kernel compiles the split model's pass into
  // itself (other roundings: fused multiply-adds), so there the two agree to rounding
  // (test_kernels.cpp: "the fused, split-free and portable kernels agree").
  const Fixture& f = fx();
  auto p = detail::soc_problem(SocModel<1>{f.hev}, f.cycle, f.st, f.hev);
  dpems::Options o;
  o.keep_cost_to_go = true;
  o.kernel = dpems::Kernel::portable;
  const auto split = dpems::backward(p, o);
  o.use_split = false;
  const auto mono = dpems::backward(p, o);
  for (std::size_t k = 0; k <= p.stages(); ++k) {
    REQUIRE(!split.cost[k].empty());
    REQUIRE(std::vector<double>(split.cost[k].begin(), split.cost[k].end()) ==
            std::vector<double>(mono.cost[k].begin(), mono.cost[k].end()));
  }
  for (std::size_t k = 0; k < p.stages(); ++k)
    for (std::size_t q = 0; q < p.states.size(); ++q)
      REQUIRE(split.control_index(k, q) == mono.control_index(k, q));
  // the prepared part's veto holds in the plain evaluation too: the same arcs are evaluated
  CHECK(split.diagnostics.evaluations == mono.diagnostics.evaluations);
  CHECK(split.diagnostics.model_form == dpems::ModelForm::point_split);
  CHECK(mono.diagnostics.model_form == dpems::ModelForm::plain);
}

TEST_CASE("gear as a second, discrete control: the DP picks gears and uses less fuel", "[study]") {
  StudySettings st = fx().st;
  st.gear_control = true;
  const StudyResult g = run_study_a(fx().hev, fx().cycle, st);
  REQUIRE(g.status == dpems::Status::optimal);
  const auto& gear = col(g, "gear");
  for (std::size_t k = 0; k + 1 < gear.size(); ++k) CHECK(gear[k] == std::round(gear[k]));
  // choosing the gear can only help compared with the prescribed schedule (same grids)
  CHECK(g.fuel_kg <= study_a().fuel_kg * 1.001);
}

TEST_CASE("the coupled model's point split equals its table formulas", "[study]") {
  // step() = step_point(x, point_data(x), prepare(u)): checked against battery_point (the
  // pack's tables through ParallelHev::finish) and the thermal model's Euler step
  const Fixture& f = fx();
  const SocTempCoupledModel<1> m{f.hev, BatteryElectricByTemp::from_csv(
                                            data + "/parallel_hev/li_ion_cell_by_temperature.csv")};
  static_assert(dpems::StageFreePointData<SocTempCoupledModel<1>>);
  const dpems::Stage st{.index = 0, .count = f.cycle.size(), .dt_s = f.cycle.dt_s};
  std::size_t compared = 0, feasible = 0;
  for (std::size_t k = 0; k < f.cycle.size(); k += 37)
    for (double soc : {0.41, 0.5, 0.55, 0.69})
      for (double theta : {5.0, 12.5, 20.0, 29.0, 40.0})
        for (double u : {-1.0, -0.5, 0.0, 0.3, 0.7, 1.0}) {
          const dpems::State<2> x{soc, theta};
          const dpems::Control<1> c{u};
          const auto& w = f.cycle.stages[k];
          const auto r = m.step(x, c, w, st);
          const auto pt = m.prepare(c, w, st);
          const BatteryPoint b = m.battery_point(soc, theta, pt.motor_power_W);
          const bool ok = pt.feasible && b.feasible;
          INFO("stage " << k << ", SOC " << soc << ", theta " << theta << ", u " << u);
          REQUIRE(r.feasible == ok);
          ++compared;
          if (!ok) continue;
          ++feasible;
          REQUIRE(r.cost == pt.fuel_kg);
          const double soc_next = soc - b.soc_current_A * st.dt_s / m.pack.capacity_As;
          const double theta_next = f.hev.thermal.next_temp_C(theta, b.heat_W, st.dt_s);
          CHECK(std::abs(r.next[0] - soc_next) <= 1e-12);
          CHECK(std::abs(r.next[1] - theta_next) <= 1e-9);
        }
  CHECK(feasible > compared / 4);
}

TEST_CASE("study C with the temperature-dependent pack runs and keeps the bounds", "[study]") {
  StudySettings st = fx().st;
  st.coupled_battery = true;
  st.coupled_cell_csv = data + "/parallel_hev/li_ion_cell_by_temperature.csv";
  const StudyResult c = run_study_c(fx().hev, fx().cycle, st);
  REQUIRE(c.status == dpems::Status::optimal);
  CHECK(c.peak_temp_C <= 30 + 1e-9);
  CHECK(c.study == "C-coupled");
}

TEST_CASE("every study's settings are checked before a solve (issue 13)", "[study][issue13]") {
  const auto& f = fx();
  StudySettings st = f.st;
  CHECK_NOTHROW(check_study_a(f.hev, f.cycle, st));
  CHECK_NOTHROW(check_study_c(f.hev, f.cycle, st));
  // a temperature target outside the grid
  st.temp_final_lo_C = 40;
  st.temp_final_hi_C = 50;
  CHECK_THROWS_WITH(check_study_c(f.hev, f.cycle, st),
                    Catch::Contains("temp_final: expected a final temperature target that "
                                    "overlaps the temperature grid [10, 30], got [40, 50]") &&
                        Catch::Contains("--temp-final or a vehicle file's /targets/temperature_C"));
  // the boundary line with two states
  st = f.st;
  st.accurate_final_state = false;
  st.options.final_state = dpems::FinalStateMethod::boundary_line;
  CHECK_NOTHROW(check_study_a(f.hev, f.cycle, st));
  CHECK_THROWS_WITH(check_study_c(f.hev, f.cycle, st),
                    Catch::Contains("study C: final-state method: expected boundary-line only"));
  // a grid above the memory limit
  st = f.st;
  st.options.memory_limit_bytes = 1 << 14;
  CHECK_THROWS_WITH(check_study_c(f.hev, f.cycle, st),
                    Catch::Contains("study C: expected an estimated peak memory within the limit"));
  // an absurd point count is refused before an axis is allocated
  st = f.st;
  st.soc_points = std::size_t{1} << 62;
  CHECK_THROWS_WITH(check_study_a(f.hev, f.cycle, st),
                    Catch::Contains("soc_points: expected 2 to"));
  // a bad cell file for the coupled study
  st = f.st;
  st.coupled_battery = true;
  st.coupled_cell_csv = "/nonexistent/cells.csv";
  CHECK_THROWS_WITH(check_study_c(f.hev, f.cycle, st), Catch::Contains("expected a readable file"));
  // a gear beyond the transmission's
  DriveCycle cyc = f.cycle;
  cyc.stages[5].gear = 9;
  CHECK_THROWS_WITH(check_study_a(f.hev, cyc, f.st),
                    Catch::Contains("stage 5: expected a gear in 0..6"));
  CHECK_THROWS_WITH(run_study_a(f.hev, cyc, f.st), Catch::Contains("stage 5: expected a gear"));
}

TEST_CASE("maps extrapolated into unphysical values on the cycle or the grid are refused",
          "[study]") {
  const auto& f = fx();
  // an engine map that starts above idle with a steep first segment: the efficiency
  // extrapolated down to idle would be negative (negative fuel)
  ParallelHev hev = f.hev;
  const Engine& e = f.hev.engine;
  hev.engine.efficiency = Table1D({150.0, 160.0, 500.0}, {0.05, 0.40, 0.40}, "eta");
  CHECK_THROWS_WITH(check_study_a(hev, f.cycle, f.st),
                    Catch::Contains("engine map eta_internal: expected an efficiency in (0, 1] at "
                                    "every engine speed of the cycle") &&
                        Catch::Contains("extrapolated beyond the map's speeds [150, 500]") &&
                        Catch::Contains("Hint: add map rows"));
  CHECK_THROWS_WITH(check_study_c(hev, f.cycle, f.st), Catch::Contains("engine map eta_internal"));
  StudySettings gc = f.st;
  gc.gear_control = true;
  CHECK_THROWS_WITH(check_study_a(hev, f.cycle, gc), Catch::Contains("engine map eta_internal"));
  // the same map starting at idle is fine
  hev.engine.efficiency = Table1D({100.0, 160.0, 500.0}, {0.30, 0.40, 0.40}, "eta");
  CHECK_NOTHROW(check_study_a(hev, f.cycle, f.st));
  // a resistance table that ends inside the SOC grid and extrapolates below 0 at its end
  hev = f.hev;
  hev.battery.r_discharge_ohm = Table1D({0.4, 0.5}, {0.4, 0.2}, "r");
  StudySettings st = f.st;
  st.soc_hi = 0.7;
  CHECK_THROWS_WITH(check_study_a(hev, f.cycle, st),
                    Catch::Contains("battery table r_dis_ohm: expected a positive value at every "
                                    "SOC of the grid [0.4, 0.7], got -0.2 at SOC 0.7") &&
                        Catch::Contains("beyond the table's SOC range [0.4, 0.5]"));
  st.soc_hi = 0.59;  // 0.4 - 2 (0.59 - 0.5) > 0
  CHECK_NOTHROW(check_study_a(hev, f.cycle, st));
  CHECK_THROWS_WITH(check_study_c(hev, f.cycle, f.st), Catch::Contains("battery table r_dis_ohm"));
  // a full-load torque extrapolated below 0 at standstill does not forbid standing or driving
  // electrically (the engine delivers nothing there)
  hev = f.hev;
  std::vector<double> w = e.max_torque_Nm.axis().points(), t = e.max_torque_Nm.values();
  // the map's line extended down to idle, then a steep segment below idle
  const double idle = e.idle_speed_rad_s;
  REQUIRE(w.front() > idle);
  w.insert(w.begin(), {0.5 * idle, idle});
  t.insert(t.begin(), {0.1 * e.max_torque_Nm(idle), e.max_torque_Nm(idle)});
  hev.engine.max_torque_Nm = Table1D(w, t, "T_max");
  REQUIRE(hev.engine.max_torque_Nm(0) < 0);
  // the same T_max from idle up (to rounding), and below idle the engine delivers nothing
  const StudyResult a = run_study_a(hev, f.cycle, f.st);
  CHECK(a.status == dpems::Status::optimal);
  CHECK(a.fuel_kg == Approx(study_a().fuel_kg).epsilon(1e-9));
}

TEST_CASE("a study without an optimum names the stage the vehicle cannot follow, and why",
          "[study]") {
  const auto& f = fx();
  // a motor of 5 N m cannot launch the car below idle, where the engine gives nothing
  ParallelHev weak = f.hev;
  weak.motor.max_torque_Nm = Table1D({0.0, 1000.0}, {5.0, 5.0}, "T_max");
  const StudyResult a = run_study_a(weak, f.cycle, f.st);
  CHECK(a.status != dpems::Status::optimal);
  CHECK_THAT(a.message,
             Catch::Contains("; the first stage the vehicle cannot follow at any SOC: stage ") &&
                 Catch::Contains("no torque split follows the cycle; it needs ") &&
                 Catch::Contains("the motor gives at most 5 N m there") &&
                 Catch::Contains(
                     "the engine 0 N m (from idle 100 to 503 rad/s, its map's highest speed)"));
  const StudyResult c = run_study_c(weak, f.cycle, f.st);
  CHECK_THAT(c.message, Catch::Contains("no torque split follows the cycle"));
  // a pack limited to 1 A cannot power the launch either
  ParallelHev tiny = f.hev;
  tiny.battery.max_discharge_A = 1;
  tiny.battery.max_charge_A = 1;
  const StudyResult b = run_study_a(tiny, f.cycle, f.st);
  CHECK(b.status != dpems::Status::optimal);
  CHECK_THAT(b.message, Catch::Contains("the battery cannot follow the cycle; the feasible torque "
                                        "splits need ") &&
                            Catch::Contains("within its current limits (1 A discharging, 1 A "
                                            "charging) over the SOC grid [0.4, 0.7]"));
  // the stage named is one no split can follow, and every stage before it can be followed
  const std::size_t k = std::stoul(a.message.substr(a.message.find("at any SOC: stage ") + 18));
  CHECK_FALSE(detail::stage_infeasibility(weak, f.cycle, k, false, 0.4, 0.7).empty());
  for (std::size_t j = 0; j < k; ++j)
    REQUIRE(detail::stage_infeasibility(weak, f.cycle, j, false, 0.4, 0.7).empty());
  // the reference vehicle follows every stage
  CHECK(detail::cycle_infeasibility(f.hev, f.cycle, false, 0.4, 0.7).empty());
  CHECK(detail::cycle_infeasibility(f.hev, f.cycle, true, 0.4, 0.7).empty());
}

TEST_CASE("the fuel cost bound is above every study's fuel", "[study][issue13]") {
  const double bound = fuel_cost_bound_kg(fx().hev, fx().cycle);
  CHECK(bound > study_a().fuel_kg);
  CHECK(bound < 1e10);  // the default infeasible cost is far above it
}

TEST_CASE("a suboptimal study says which target is narrow and the grid that widens it", "[study]") {
  StudySettings st;
  st.soc_lo = 0.3, st.soc_hi = 0.8, st.soc_points = 51;  // [0.55, 0.56] is one cell
  StudyResult c;
  c.study = "C";
  c.status = dpems::Status::suboptimal;
  c.message = "the grid saw no path. Hint: the engine's words";
  REQUIRE(dpems::hev::detail::explain_suboptimal(c, st));
  INFO(c.message);
  CHECK(c.message.find("the engine's words") == std::string::npos);
  CHECK(c.message.find("the SOC target is 1 cell of the SOC grid wide") != std::string::npos);
  CHECK(c.message.find("--soc-points 151") != std::string::npos);
  CHECK(c.message.find("--temp-points") == std::string::npos);  // 20 cells wide: not narrow
  CHECK(c.message.find("boundary-line") == std::string::npos);  // two states
  // B follows A's suboptimal controls: suboptimal too, with A's reason
  StudyResult a = c, b;
  a.study = "A";
  b.study = "B";
  b.status = dpems::Status::optimal;
  REQUIRE(dpems::hev::detail::explain_suboptimal(b, st, &a));
  CHECK(b.status == dpems::Status::suboptimal);
  CHECK(b.message.find("study A's controls") != std::string::npos);
  // an optimal study is left alone; one without a trajectory is not explained here
  StudyResult o;
  o.message = "optimal";
  CHECK(dpems::hev::detail::explain_suboptimal(o, st));
  CHECK(o.message == "optimal");
  o.status = dpems::Status::target_unreachable;
  CHECK_FALSE(dpems::hev::detail::explain_suboptimal(o, st));
}

TEST_CASE("a study whose fuel departs from its grid's cost-to-go at the start is warned about",
          "[study]") {
  // the reference grids: the fuel is within 3 % of the cost-to-go at x0, no warning
  const StudySettings ref;
  const StudyResult c = run_study_c(fx().hev, fx().cycle, ref);
  REQUIRE(c.status == dpems::Status::optimal);
  REQUIRE(std::isfinite(c.diagnostics.start_cost));
  CHECK(std::abs(c.diagnostics.start_cost - c.fuel_kg) < 0.03 * c.fuel_kg);
  CHECK(dpems::hev::detail::grid_gap_warning(c, ref).empty());
  // a one-cell SOC target: the level set diffuses, the fuel lands 5 % from the grid's estimate
  // (and 3 % above the 151-point optimum); the warning names the grid that widens the target
  StudySettings coarse;
  coarse.soc_lo = 0.3, coarse.soc_hi = 0.8, coarse.soc_points = 51;
  const StudyResult cc = run_study_c(fx().hev, fx().cycle, coarse);
  REQUIRE(cc.status == dpems::Status::optimal);
  CHECK(cc.diagnostics.start_cost > 1.03 * cc.fuel_kg);
  const std::string w = dpems::hev::detail::grid_gap_warning(cc, coarse);
  INFO(w);
  CHECK(w.find("study C: its fuel") != std::string::npos);
  CHECK(w.find("the SOC target is 1 cell of the SOC grid wide") != std::string::npos);
  CHECK(w.find("refine the grid: --soc-points 151 (") != std::string::npos);
  coarse.soc_points = 151;
  const StudyResult cf = run_study_c(fx().hev, fx().cycle, coarse);
  REQUIRE(cf.status == dpems::Status::optimal);
  CHECK(dpems::hev::detail::grid_gap_warning(cf, coarse).empty());
  CHECK(cc.fuel_kg > 1.02 * cf.fuel_kg);
  // no trajectory, no warning
  StudyResult none = cc;
  none.status = dpems::Status::target_missed;
  CHECK(dpems::hev::detail::grid_gap_warning(none, coarse).empty());
  // a cell of x0 with a corner that cannot reach the target (2 SOC points): no start cost,
  // where it would mix in the infeasible cost (it read 5e9 kg)
  StudySettings two;
  two.soc_points = 2;
  const StudyResult a2 = run_study_a(fx().hev, fx().cycle, two);
  CHECK_FALSE(std::isfinite(a2.diagnostics.start_cost));
  CHECK(dpems::hev::detail::grid_gap_warning(a2, two).empty());
}

TEST_CASE("a study the grid is too coarse for gets the grid that fixes it", "[study]") {
  // 11 SOC points: study C loses the target although every stage can be followed
  StudySettings st;
  st.soc_points = 11;
  const StudyResult c = run_study_c(fx().hev, fx().cycle, st);
  REQUIRE(c.status == dpems::Status::target_unreachable);
  INFO(c.message);
  CHECK(c.message.find("a grid this coarse can lose a target") != std::string::npos);
  CHECK(c.message.find("refine the grid: --soc-points 91 (") != std::string::npos);
  st.soc_points = 91;
  CHECK(run_study_c(fx().hev, fx().cycle, st).status == dpems::Status::optimal);
  // 5 temperature points: suboptimal; the hint names both axes, and following it works
  st.soc_points = 61;
  st.temp_points = 5;
  const StudyResult t = run_study_c(fx().hev, fx().cycle, st);
  REQUIRE(t.status == dpems::Status::suboptimal);
  CHECK(t.message.find("--soc-points 91 --temp-points 41") != std::string::npos);
  st.soc_points = 91;
  st.temp_points = 41;
  CHECK(run_study_c(fx().hev, fx().cycle, st).status == dpems::Status::optimal);
  // a point target: no "--soc-points 0"
  StudySettings pt;
  pt.soc_final_lo = pt.soc_final_hi = 0.555;
  CHECK(dpems::hev::detail::target_widths(pt, false) ==
        "the SOC target is a point (solved as the cell around it)");
  CHECK(dpems::hev::detail::finer_grid(pt, true).empty());
  // a target three cells wide up to rounding is three cells wide: a trial's [0.55, 0.565] at 61
  // points was told "--soc-points 62" (60.0000000000004 cells, rounded up), beside the
  // temperature axis that was the coarse one
  StudySettings three;
  three.soc_final_lo = 0.55;
  three.soc_final_hi = 0.565;
  three.soc_points = 61;
  three.temp_points = 11;
  CHECK(dpems::hev::detail::finer_grid(three, true) == "--temp-points 41");
}

TEST_CASE("the engine gives no torque above its map's highest speed and the study says so",
          "[study]") {
  const auto& f = fx();
  ParallelHev hev = f.hev;
  const Engine& e = f.hev.engine;
  REQUIRE(e.max_speed_rad_s() == 503.0);
  CHECK(e.feasible(50, 500));
  CHECK_FALSE(e.feasible(50, 504));  // T_max and eta would be extrapolated guesses there
  CHECK(e.feasible(0, 504));         // zero torque: always
  CHECK(e.feasible(-5, 504));
  // JN-1015 in its gears stays below 503 rad/s: no stage over speed, study A as before
  CHECK(detail::engine_over_speed(f.cycle, hev).stages == 0);
  // the same map cut at 250 rad/s (its last row 224 rad/s): the fast stages are counted, the
  // fastest named, and the engine no longer helps there, so the fuel is not the extrapolated map's
  std::vector<double> w, eta, tmax, drag;
  for (double x : e.efficiency.axis().points())
    if (x <= 250)
      w.push_back(x), eta.push_back(e.efficiency(x)), tmax.push_back(e.max_torque_Nm(x)),
          drag.push_back(e.drag_Nm(x));
  REQUIRE(w.size() >= 2);
  hev.engine.efficiency = Table1D(w, eta, "eta");
  hev.engine.max_torque_Nm = Table1D(w, tmax, "T_max");
  hev.engine.drag_Nm = Table1D(w, drag, "T_drag");
  const detail::OverSpeed o = detail::engine_over_speed(f.cycle, hev);
  CHECK(o.stages > 0);
  CHECK(o.w_rad_s == Approx(318.388623392).epsilon(1e-9));  // stage 410 (gear 5 at 70 km/h)
  CHECK(o.stage == 140);                                    // the first stage at that speed
  // here the motor alone cannot follow stage 510 (gear 3, 251 rad/s) within the pack's current
  const StudyResult a = run_study_a(hev, f.cycle, f.st);
  INFO(a.message);
  CHECK(a.status == dpems::Status::target_unreachable);
  CHECK_THAT(a.message,
             Catch::Contains("cannot follow at any SOC: stage 510") &&
                 Catch::Contains("the engine gives no torque here: ") &&
                 Catch::Contains("rad/s is above its map's highest speed, 224 rad/s") &&
                 Catch::Contains("Hint: add engine map rows up to the engine's maximum speed"));
}

// A trial's boundary-line error in phev_study said "use FinalStateMethod::level_set", with no
// prefix; in a sweep it did not name the case.
TEST_CASE("library messages in phev_study's words", "[study][session19]") {
  CHECK(detail::cli_text("use FinalStateMethod::level_set or FinalStateMethod::penalty") ==
        "use --final-state level-set or --final-state penalty");
  CHECK(detail::cli_text("ForwardMode::value; try FinalStateMethod::penalty with a large "
                         "infeasible_cost") ==
        "--forward value; try --final-state penalty with a large --infeasible-cost");
  CHECK(detail::cli_text("no names here") == "no names here");
  const auto rethrown = [](auto e) {
    try {
      try {
        throw e;
      } catch (...) {
        detail::rethrow_in_cli_words("phev_study: study A: ");
      }
    } catch (const std::exception& x) {
      return std::string(x.what());
    }
    return std::string();
  };
  CHECK(rethrown(dpems::InvalidInput("boundary line: use FinalStateMethod::level_set")) ==
        "phev_study: study A: boundary line: use --final-state level-set");
  CHECK(rethrown(dpems::RuntimeFailure("NaN")) == "phev_study: study A: NaN");
  CHECK_THROWS_AS(
      [] {
        try {
          throw std::logic_error("other");
        } catch (...) {
          detail::rethrow_in_cli_words("x");
        }
      }(),
      std::logic_error);
}
