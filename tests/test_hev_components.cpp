// The HEV domain layer against hand calculations (values worked out in the comments).

#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <dpems/hev/components.hpp>
#include <dpems/hev/csv.hpp>
#include <dpems/hev/cycle.hpp>
#include <dpems/hev/parallel_hev.hpp>
#include <dpems/hev/table.hpp>

using namespace dpems::hev;
using Catch::Matchers::Contains;

namespace {
const std::string data = DPEMS_DATA_DIR;
const ParallelHev& hev() {
  static const ParallelHev h = ParallelHev::load(data);
  return h;
}
}  // namespace

TEST_CASE("csv: strict parsing with file and line in every message", "[csv]") {
  const auto t = parse_csv("a,b\n1,2\n\n3.5,-4e-1\n", "mem.csv");
  CHECK(t.rows.size() == 2);
  CHECK(t.line[1] == 4);
  CHECK(t.values("b")[1] == Approx(-0.4));
  CHECK_THROWS_WITH(parse_csv("a,b\n1,2\n3\n", "f.csv"),
                    Contains("f.csv:3") && Contains("expected 2 comma-separated values, got 1"));
  CHECK_THROWS_WITH(parse_csv("a,b\n1,x\n", "f.csv"),
                    Contains("f.csv:2") && Contains("a number in column 'b'") && Contains("'x'"));
  CHECK_THROWS_WITH(parse_csv("a,b\n1,nan\n", "f.csv"), Contains("finite number"));
  CHECK_THROWS_WITH(parse_csv("", "f.csv"), Contains("an empty file"));
  CHECK_THROWS_WITH(parse_csv("a,b\n", "f.csv"), Contains("at least one data row"));
  CHECK_THROWS_WITH(parse_csv("a,,b\n1,2,3\n", "f.csv"), Contains("an empty name in column 2"));
  CHECK_THROWS_WITH(t.column("c"), Contains("a column named 'c'") && Contains("columns a, b"));
  CHECK_THROWS_WITH(read_csv("/nonexistent/file.csv"), Contains("expected a readable file"));
}

TEST_CASE("tables: linear with extrapolation, clamped, bilinear", "[table]") {
  const Table1D t({0.0, 0.2, 0.4}, {230, 240, 245});
  CHECK(t(0.2) == Approx(240));
  CHECK(t(0.3) == Approx(242.5));
  CHECK(t(0.5) == Approx(247.5));  // extrapolated from the last segment
  CHECK(t.clamped(0.5) == Approx(245));
  CHECK_THROWS_WITH(Table1D({0.0, 1.0}, {1.0}), Contains("2 values (one per breakpoint)"));
  CHECK_THROWS_WITH(Table1D({0.0, 0.0}, {1.0, 2.0}), Contains("strictly increasing"));
  const Table2D m({0, 10}, {0, 1, 2}, {0, 1, 2, 10, 11, 12});
  CHECK(m(5, 0.5) == Approx(5.5));
  CHECK(m.contains(10, 2));
  CHECK_FALSE(m.contains(10.1, 2));
  CHECK(m.clamped(20, 5) == Approx(12));
  CHECK_THROWS_WITH(Table2D({0, 1}, {0, 1}, {1, 2, 3}), Contains("4 values"));
}

TEST_CASE("vehicle and transmission (eq. 1)", "[hev]") {
  const Vehicle v;
  // F = 144 + 0.48 * 10^2 + 1800 * 1 = 1992 N; T_w = 1992 * 0.3 = 597.6 N m
  CHECK(v.traction_force_N(10, 1) == Approx(1992));
  CHECK(v.wheel_torque_Nm(10, 1) == Approx(597.6));
  CHECK(v.wheel_speed_rad_s(10) == Approx(33.333333));
  const Transmission tr;
  CHECK(tr.crank_torque_Nm(597.6, 2) == Approx(597.6 / 9.6 / 0.95));
  CHECK(tr.crank_torque_Nm(-300, 2) == Approx(-300 / 9.6 * 0.95));
  CHECK(tr.crank_torque_Nm(100, 0) == 0.0);
  CHECK(tr.ratio(7) == 0.0);
}

TEST_CASE("engine maps at and between table points, fuel flow", "[hev]") {
  const Engine& e = hev().engine;
  CHECK(e.efficiency(112) == Approx(0.423));
  CHECK(e.max_torque_Nm(112) == Approx(129));
  CHECK(e.efficiency(140) == Approx(0.4215));
  CHECK(e.max_torque_Nm(140) == Approx(146));
  // beyond the table: extrapolated from the last segment
  CHECK(e.efficiency(600) == Approx(0.423 - 97.0 / 56.0 * 0.017));
  // drag: clamped to the speed range, plus inertia torque
  CHECK(e.drag_torque_Nm(50, 0) == Approx(22.24));
  CHECK(e.drag_torque_Nm(600, 10) == Approx(29.77 + 1.4));
  // 50 N m at 140 rad/s: 7000 W / (0.4215 * 42.5e6 J/kg)
  CHECK(e.fuel_rate_kg_s(50, 140) == Approx(7000.0 / (0.4215 * 42.5e6)));
  CHECK(e.fuel_rate_kg_s(-5, 140) == 0.0);
  CHECK(e.feasible(129, 112));
  CHECK_FALSE(e.feasible(130, 112));
  CHECK_FALSE(e.feasible(10, 90));  // below idle
  CHECK(e.feasible(0, 50));
  // delivering nothing is always possible, whatever T_max extrapolates to
  Engine weak = e;
  weak.max_torque_Nm = Table1D({60.0, 100.0}, {-5.0, 50.0}, "T_max");
  CHECK(weak.feasible(0, 0));
  CHECK(weak.feasible(-3, 50));
  CHECK_FALSE(weak.feasible(1, 50));  // below idle
  CHECK_FALSE(weak.feasible(std::nan(""), 150));
}

TEST_CASE("motor map, limits and electric power", "[hev]") {
  const Motor& m = hev().motor;
  CHECK(m.efficiency(100, 30) == Approx(0.81));
  CHECK(m.efficiency(125, 35) == Approx(0.83));  // (0.81 + 0.81 + 0.85 + 0.85) / 4
  CHECK(m.electric_power_W(30, 100) == Approx(3000 / 0.81));
  CHECK(m.electric_power_W(-30, 100) == Approx(-3000 * 0.81));
  CHECK(m.electric_power_W(30, 0) == 0.0);
  CHECK(m.feasible(79, 300));
  CHECK_FALSE(m.feasible(81, 300));  // limit 80 N m at 300 rad/s
  CHECK_FALSE(m.feasible(10, 601));  // outside the map
  CHECK_FALSE(m.feasible(-161, 50));
  CHECK(m.max_torque_Nm(125) == Approx(120));
}

TEST_CASE("battery electrics (eqs. 2-5)", "[hev]") {
  const ParallelHev& h = hev();
  // SOC 0.5: V_oc = 247.5 V, R_dis = 0.35 ohm, R_chg = 0.925 ohm
  const BatteryPoint d = h.battery_point(0.5, 10000);
  CHECK(d.open_circuit_V == Approx(247.5));
  CHECK(d.resistance_ohm == Approx(0.35));
  // I = (247.5 - sqrt(247.5^2 - 4 * 0.35 * 1e4)) / 0.7 = 43.02 A, and V_oc I - R I^2 = P
  CHECK(d.current_A == Approx((247.5 - std::sqrt(247.5 * 247.5 - 14000.0)) / 0.7));
  CHECK(d.current_A == Approx(43.02).margin(0.01));
  CHECK(d.open_circuit_V * d.current_A - d.resistance_ohm * d.current_A * d.current_A ==
        Approx(10000));
  CHECK(d.soc_current_A == Approx(d.current_A));
  CHECK(d.heat_W == Approx(0.35 * d.current_A * d.current_A));
  CHECK(d.feasible);
  const BatteryPoint c = h.battery_point(0.5, -10000);
  CHECK(c.resistance_ohm == Approx(0.925));
  CHECK(c.current_A < 0);
  CHECK(c.soc_current_A == Approx(0.9 * c.current_A));  // coulombic efficiency when charging
  // more power than the circuit can deliver: V_oc^2 < 4 R P
  CHECK_FALSE(h.battery_point(0.5, 247.5 * 247.5 / (4 * 0.35) + 1).feasible);
  // current limit: 100 A discharge
  CHECK_FALSE(h.battery_point(0.5, 26000).feasible);
}

TEST_CASE("battery thermal model (eqs. 6-18)", "[hev]") {
  const BatteryThermal t;
  // R_ku = 1/(25 * 0.02755) = 1.45191 K/W, R_u = 1/(1.16 * 1007 * 0.002) = 0.428043 K/W
  const double g = 1.0 / (1.0 / (25 * 0.02755) + 1.0 / (1.16 * 1007 * 0.002));
  CHECK(g == Approx(0.531928).epsilon(1e-5));
  CHECK(t.alpha1_W_per_K() == Approx(2 * g));
  CHECK(t.alpha1_W_per_K() == Approx(1.06).margin(0.005));
  CHECK(t.alpha2_W_per_K() == Approx(-g));
  // at 30 C with 100 W generated: Q_d = 2g * 30 - 2g * 20 = 20 g
  CHECK(t.next_temp_C(30, 100, 1) == Approx(30 + (100 - 20 * g) / 3072));
  // without heat the pack relaxes towards the inlet temperature, never past it
  double th = 40;
  for (int k = 0; k < 100000; ++k) th = t.next_temp_C(th, 0, 1);
  CHECK(th == Approx(20).margin(1e-6));
}

TEST_CASE("temperature-dependent pack from cell data", "[hev]") {
  const auto p =
      BatteryElectricByTemp::from_csv(data + "/parallel_hev/li_ion_cell_by_temperature.csv");
  CHECK(p.open_circuit_V(25, 0.4) == Approx(70 * 3.518));
  CHECK(p.r_discharge_ohm(25, 0.4) == Approx(70 * 0.002312));
  CHECK(p.r_discharge_ohm(0, 0.4) > p.r_discharge_ohm(25, 0.4));  // cold pack: more loss
  CHECK(p.r_discharge_ohm(12.5, 0.4) == Approx(70 * (0.006566 + 0.002312) / 2));
  CHECK(p.r_charge_ohm.clamped(-20, 0.4) == Approx(p.r_charge_ohm(0, 0.4)));
}

TEST_CASE("drive cycles: discretisation, statistics, errors", "[cycle]") {
  const auto gears = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  const auto trace = load_cycle(data + "/cycles/jn1015.csv");
  REQUIRE(gears.size() == 661);
  REQUIRE(trace.size() == 661);
  CHECK(gears.has_gears);
  CHECK_FALSE(trace.has_gears);
  // the per-stage form of the trace equals the reference table to its 9 printed digits
  for (std::size_t k = 0; k < 661; ++k) {
    CHECK(trace.stages[k].speed_mps == Approx(gears.stages[k].speed_mps).margin(2e-6));
    CHECK(trace.stages[k].accel_mps2 == Approx(gears.stages[k].accel_mps2).margin(2e-6));
  }
  CHECK(gears.distance_m() == Approx(4163.6).margin(0.1));
  CHECK(gears.duration_s() == 661);
  CHECK(gears.max_speed_mps() * 3.6 == Approx(69.97).margin(0.5));
  CHECK(gears.stop_share() > 0.2);
  // the shift rule reproduces most of the prescribed schedule, and never a gear below 1
  const auto g = ShiftRule{}.gears(trace);
  std::size_t same = 0;
  for (std::size_t k = 0; k < g.size(); ++k) {
    same += g[k] == gears.stages[k].gear ? 1 : 0;
    CHECK(g[k] >= 1);
    if (trace.stages[k].speed_mps <= 0) CHECK(g[k] == 1);
  }
  CHECK(same > 600);
  // a rule made from the ratios: gear g shifts up at 300 rad/s of the engine in it
  const ShiftRule eight = ShiftRule::from_ratios({20, 14, 10.5, 8, 6.4, 5.2, 4.3, 3.6}, 0.36);
  REQUIRE(eight.max_gear == 8);
  REQUIRE(eight.upshift_mps.size() == 7);
  CHECK(eight.upshift_mps[0] == Approx(300 * 0.36 / 20));
  CHECK(eight.upshift_mps[6] == Approx(300 * 0.36 / 4.3));
  DriveCycle fast = trace;
  for (auto& w : fast.stages) w.speed_mps *= 2;  // up to 140 km/h: every gear is used
  const auto g8 = eight.gears(fast);
  CHECK(*std::max_element(g8.begin(), g8.end()) == 8);
  // ratios out of order make speeds that do not increase: refused when the rule is applied
  CHECK_THROWS_WITH(ShiftRule::from_ratios({9.6, 17, 6.3}, 0.3).gears(trace),
                    Catch::Contains("ShiftRule: upshift speed of gear 2: expected speeds > 0 that "
                                    "increase") &&
                        Catch::Contains("ratios that decrease from gear 1 up"));
  CHECK_THROWS_WITH(from_speed_trace({0, 1, 1}, {0, 1, 2}, "t"),
                    Contains("strictly increasing times") && Contains("sample 2"));
  CHECK_THROWS_WITH(from_speed_trace({0, 1, 3}, {0, 1, 2}, "t"), Contains("constant time step"));
  CHECK_THROWS_WITH(from_speed_trace({0, 1}, {0, -1}, "t"), Contains("speeds >= 0"));
  CHECK_THROWS_WITH(from_speed_trace({0}, {0}, "t"), Contains("at least 2 samples"));
}

TEST_CASE("powertrain operating point by hand (v = 10 m/s, a = 0.5, gear 3, u = 0.5)", "[hev]") {
  const ParallelHev& h = hev();
  const Powertrain p = h.powertrain(0.5, 3, {10.0, 0.5, 3});
  // T_w = (144 + 48 + 900) * 0.3 = 327.6 N m; w = 6.3 * 10 / 0.3 = 210 rad/s; dw = 10.5 rad/s^2
  CHECK(p.wheel_torque_Nm == Approx(327.6));
  CHECK(p.crank_speed_rad_s == Approx(210));
  const double Tc = 327.6 / 6.3 / 0.95;
  // T_e0 = 0.14 * 10.5 + T_drag(210) = 1.47 + 22.4125; T_m0 = 0.03 * 10.5
  const double Ttot = 1.47 + (22.24 + 42.0 / 56.0 * 0.23) + 0.315 + Tc;
  CHECK(p.total_torque_Nm == Approx(Ttot));
  CHECK(p.engine_torque_Nm == Approx(Ttot / 2));
  CHECK(p.motor_torque_Nm == Approx(Ttot / 2));
  CHECK(p.brake_torque_Nm == 0.0);
  CHECK(p.feasible);
  CHECK(p.fuel_rate_kg_s == Approx(Ttot / 2 * 210 / (h.engine.efficiency(210) * 42.5e6)));
  // pure electric: no engine drag
  const Powertrain e = h.powertrain(1.0, 3, {10.0, 0.5, 3});
  CHECK(e.total_torque_Nm == Approx(0.315 + Tc));
  CHECK(e.fuel_rate_kg_s == 0.0);
  // braking with u < 0 (engine charging) is infeasible; with u = 1 the brake takes nothing
  const Powertrain b = h.powertrain(-0.5, 3, {10.0, -1.5, 3});
  CHECK_FALSE(b.feasible);
  const Powertrain r = h.powertrain(1.0, 3, {10.0, -0.5, 3});  // -32 N m: the motor takes it
  CHECK(r.feasible);
  CHECK(r.motor_torque_Nm < 0);
  CHECK(r.motor_power_W < 0);
  const Powertrain f = h.powertrain(0.0, 3, {10.0, -1.5, 3});
  CHECK(f.brake_torque_Nm == Approx(-f.total_torque_Nm));
  // engine below idle speed cannot deliver torque
  CHECK_FALSE(h.powertrain(0.0, 1, {1.0, 0.5, 1}).feasible);
}

TEST_CASE("fuzz regressions: every input libFuzzer found is rejected with InvalidInput",
          "[csv][fuzz]") {
  // cycle-header-with-at-sample.csv: a header naming " at sample " made the loader parse its own
  // message and throw std::invalid_argument from std::stoul (found by fuzz_cycle)
  const std::string dir = std::string(DPEMS_SOURCE_DIR) + "/tests/fuzz/regressions/";
  for (const char* f : {"cycle-header-with-at-sample.csv"}) {
    INFO(f);
    bool rejected = false;
    try {
      (void)cycle_from_table(read_csv(dir + f));
    } catch (const dpems::InvalidInput&) {
      rejected = true;
    }
    CHECK(rejected);
  }
}

TEST_CASE("speed-trace errors name the file line", "[cycle]") {
  const auto t = parse_csv("time_s,speed_mps\n0,0\n1,2\n1,3\n", "trace.csv");
  CHECK_THROWS_WITH(speed_trace_from_table(t), Contains("at trace.csv:4"));
}

// ---- issue 13: endless and blocking inputs, weak answers of the readers ---------------------

namespace {
std::string scratch_dir() {
  const std::string d = std::string("/tmp/dpems-test-hev-") + std::to_string(::getpid());
  std::filesystem::create_directories(d);
  return d;
}
}  // namespace

TEST_CASE("read_csv rejects directories, devices and FIFOs without blocking, and bounds the size",
          "[csv][issue13]") {
  const std::string dir = scratch_dir();
  // a folder (directory) was "an empty file"
  CHECK_THROWS_WITH(read_csv(dir), Contains("expected a regular file, got a folder"));
  // /dev/zero read until std::bad_alloc
  CHECK_THROWS_WITH(read_csv("/dev/zero"),
                    Contains("expected a regular file, got a character device"));
  // a FIFO with no writer blocked forever (opened with O_NONBLOCK and rejected by type now)
  const std::string fifo = dir + "/fifo.csv";
  ::unlink(fifo.c_str());
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  CHECK_THROWS_WITH(read_csv(fifo), Contains("got a named pipe (FIFO)"));
  ::unlink(fifo.c_str());
  // a file above the limit is refused with the limit named
  const std::string big = dir + "/big.csv";
  {
    std::ofstream o(big);
    o << "a\n";
    for (int i = 0; i < 2000; ++i) o << "1\n";
  }
  CHECK_THROWS_WITH(read_csv(big, 1024), Contains("expected a file of at most 1024 bytes") &&
                                             Contains("got 4002 bytes"));
  CHECK(read_csv(big).rows.size() == 2000);
  CHECK_THROWS_WITH(read_csv(dir + "/missing.csv"),
                    Contains("expected a readable file") && Contains("No such file"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("csv weak answers: BOM, subnormals, hex floats, duplicate names, huge cells",
          "[csv][issue13]") {
  // a UTF-8 BOM before the header is skipped (it made the first column unfindable)
  const auto bom = parse_csv("\xEF\xBB\xBFtime_s,speed_mps\n0,1\n", "bom.csv");
  CHECK(bom.header[0] == "time_s");
  CHECK(bom.values("time_s").size() == 1);
  // a BOM anywhere else is shown, not invisible
  CHECK_THROWS_WITH(parse_csv("a\n\xEF\xBB\xBF"
                              "1\n",
                              "b.csv")
                        .values("a"),
                    Contains("'\\xEF\\xBB\\xBF1'"));
  // subnormals are numbers (they were "not finite"); underflow gives the nearest double
  const auto sub = parse_csv("a,b\n1e-310,1e-400\n", "s.csv");
  CHECK(sub.rows[0][0] == 1e-310);
  CHECK(sub.rows[0][1] == 0.0);
  CHECK_THROWS_WITH(parse_csv("a\n1e400\n", "o.csv"), Contains("beyond the double range"));
  // hex floats, inf and nan are not plain decimals
  for (const char* cell : {"0x1p3", "1e", ".", "+", "1.2.3", "0x10", "0X1P-2"}) {
    INFO(cell);
    CHECK_THROWS_WITH(parse_csv(std::string("a\n") + cell + "\n", "h.csv"),
                      Contains("expected a number in column 'a'"));
  }
  for (const char* cell : {"inf", "-nan", "Infinity"})
    CHECK_THROWS_WITH(parse_csv(std::string("a\n") + cell + "\n", "h.csv"),
                      Contains("expected a finite number in column 'a'"));
  CHECK(parse_csv("a\n-.5e+2\n", "ok.csv").rows[0][0] == -50.0);
  CHECK(parse_csv("a\n5.\n", "ok.csv").rows[0][0] == 5.0);
  // duplicate column names were resolved to the first silently
  CHECK_THROWS_WITH(
      parse_csv("time_s,speed_mps,time_s\n0,1,2\n", "d.csv"),
      Contains("d.csv:1: expected distinct column names, got 'time_s' in columns 1 and 3"));
  // a 10 MB cell is not echoed whole
  const std::string huge(10'000'000, 'x');
  try {
    (void)parse_csv("a\n" + huge + "\n", "huge.csv");
    FAIL("accepted");
  } catch (const dpems::InvalidInput& e) {
    const std::string m = e.what();
    CHECK(m.size() < 400);
    CHECK_THAT(m, Contains("(10000000 bytes)"));
  }
}

TEST_CASE("map axes name the file: unsorted or NaN breakpoints", "[table][issue13]") {
  CHECK_THROWS_WITH(
      Table2D({0, 2, 1}, {0, 1}, {1, 1, 1, 1, 1, 1}, "motor.csv"),
      Contains("dpems: motor.csv first-axis breakpoints: expected strictly increasing"));
  CHECK_THROWS_WITH(Table2D({0, 1}, {0, std::nan("")}, {1, 1, 1, 1}, "motor.csv"),
                    Contains("motor.csv second-axis breakpoints: expected finite breakpoints"));
  CHECK_THROWS_WITH(
      Table1D({1, 0}, {1, 1}, "engine.csv T_max_Nm"),
      Contains("dpems: engine.csv T_max_Nm breakpoints: expected strictly increasing"));
  const std::string cells = "temp_C,soc,voc_V,r_dis_15Ah_ohm,r_chg_15Ah_ohm\n";
  CHECK_THROWS_WITH(
      BatteryElectricByTemp::from_table(
          parse_csv(cells + "20,0.4,3.5,0.002,0.002\n20,0.8,3.7,0.002,0.002\n"
                            "10,0.4,3.5,0.002,0.002\n10,0.8,3.7,0.002,0.002\n",
                    "cell.csv")),
      Contains("cell.csv voc_V first-axis breakpoints: expected strictly increasing"));
  // an unsorted axis column of a 1-D map is named as that column, not the first value column
  // a full-load torque beyond any vehicle's engine (a trial's typo of 1e300: -1.9 % fuel)
  CHECK_THROWS_WITH(
      Engine::from_table(parse_csv("w_rad_s,T_drag_Nm,eta_internal,T_max_Nm\n100,10,0.3,100\n"
                                   "200,12,0.35,1e300\n300,14,0.33,120\n",
                                   "engine.csv")),
      Contains("engine.csv:3 T_max_Nm: expected full-load torques of at most 10000 N m") &&
          Contains("got 1e+300"));
  // a full-load torque at or below the drag (a trial's T_max_Nm in kW: 12 N m against 18 of
  // drag, blamed on the grid); 0 marks a speed where the engine gives nothing
  CHECK_THROWS_WITH(
      Engine::from_table(parse_csv("w_rad_s,T_drag_Nm,eta_internal,T_max_Nm\n80,18,0.3,12\n"
                                   "200,20,0.35,150\n300,22,0.33,140\n",
                                   "engine.csv")),
      Contains("engine.csv:2 column T_max_Nm: expected a full-load torque above the drag "
               "torque (18 N m in this row)") &&
          Contains("got 12 N m") && Contains("not kW"));
  CHECK_NOTHROW(
      Engine::from_table(parse_csv("w_rad_s,T_drag_Nm,eta_internal,T_max_Nm\n"
                                   "100,18,0.3,120\n200,20,0.35,150\n300,22,0.33,0\n",
                                   "engine.csv")));
  CHECK_THROWS_WITH(Engine::from_table(parse_csv("w_rad_s,T_drag_Nm,eta_internal,T_max_Nm\n"
                                                 "100,20,0.3,100\n200,20,0.4,150\n"
                                                 "150,20,0.4,140\n",
                                                 "engine.csv")),
                    Contains("dpems: engine.csv w_rad_s: expected strictly increasing"));
  CHECK_THROWS_WITH(
      BatteryElectric::from_table(parse_csv(
          "soc,voc_V,r_dis_ohm,r_chg_ohm\n0.2,200,0.3,0.3\n0.1,210,0.3,0.3\n", "pack.csv")),
      Contains("dpems: pack.csv soc: expected strictly increasing"));
}

TEST_CASE("the temperature-dependent cell table is validated (R > 0, V > 0)", "[hev][issue13]") {
  const std::string head = "temp_C,soc,voc_V,r_dis_15Ah_ohm,r_chg_15Ah_ohm\n";
  auto table = [&](const char* bad_row) {
    return parse_csv(head + "10,0.4,3.5,0.002,0.002\n10,0.8,3.7,0.002,0.002\n" +
                         "20,0.4,3.5,0.002,0.002\n" + bad_row + "\n",
                     "cell.csv");
  };
  CHECK_NOTHROW(BatteryElectricByTemp::from_table(table("20,0.8,3.7,0.002,0.002")));
  CHECK_THROWS_WITH(
      BatteryElectricByTemp::from_table(table("20,0.8,3.7,-0.002,0.002")),
      Contains("cell.csv:5: expected positive resistances") && Contains("got -0.002 and 0.002"));
  CHECK_THROWS_WITH(BatteryElectricByTemp::from_table(table("20,0.8,3.7,0.002,0")),
                    Contains("expected positive resistances"));
  CHECK_THROWS_WITH(
      BatteryElectricByTemp::from_table(table("20,0.8,-3.7,0.002,0.002")),
      Contains("cell.csv:5: expected a positive open-circuit voltage voc_V, got -3.7"));
}

TEST_CASE("cycles: implausible accelerations and speeds are rejected", "[cycle][issue13]") {
  // accel -1e300 was accepted and "optimal" with a 5.9e301 N m brake torque
  const std::string head = "stage,speed_mps,accel_mps2,gear\n";
  CHECK_THROWS_WITH(stage_table_from_table(parse_csv(head + "0,0,0,1\n1,5,-1e300,1\n", "g.csv")),
                    Contains("g.csv:3: expected an acceleration within +-20 m/s^2, got -1e+300"));
  CHECK_THROWS_WITH(stage_table_from_table(parse_csv(head + "0,1000,0,1\n", "g.csv")),
                    Contains("expected a speed <= 150 m/s, got 1000"));
  CHECK_THROWS_WITH(
      speed_trace_from_table(parse_csv("time_s,speed_mps\n0,0\n1,50\n", "t.csv")),
      Contains("expected accelerations within +-20 m/s^2, got 50 m/s^2") && Contains("t.csv:3"));
  CHECK_THROWS_WITH(speed_trace_from_table(parse_csv("time_s,speed_mps\n0,0\n1,200\n", "t.csv")),
                    Contains("expected speeds <= 150 m/s"));
  for (const char* f :
       {"ftp75", "hwfet", "jn1015", "nedc", "udds", "wltc3b", "jn1015_with_gears"}) {
    INFO(f);
    CHECK_NOTHROW(load_cycle(data + "/cycles/" + f + ".csv"));
  }
}

// A trial's slip: engine and motor maps whose speeds are in rpm were read as a machine ten
// times as fast, and gave an `optimal` fuel 9-23 % off. They are refused at their first row
// above the limit; a torque limit in rpm beside a map in rad/s too.
TEST_CASE("machine maps with speeds in rpm are refused, naming the row", "[hev][units]") {
  const auto in_rpm = [](CsvTable t) {
    for (auto& r : t.rows) r[0] *= 30.0 / 3.141592653589793;
    return t;
  };
  const CsvTable engine = read_csv(data + "/parallel_hev/engine.csv");
  const CsvTable map = read_csv(data + "/parallel_hev/motor_efficiency.csv");
  const CsvTable limit = read_csv(data + "/parallel_hev/motor_max_torque.csv");
  // the reference maps load (their top speeds: 503 and 600 rad/s)
  CHECK_NOTHROW(Engine::from_table(engine));
  CHECK_NOTHROW(Motor::from_tables(map, limit));
  // the engine's 503 rad/s is 4803 rpm: refused at the first row above 2000
  CHECK_THROWS_WITH(Engine::from_table(in_rpm(engine)),
                    Contains("engine.csv:") && Contains("column w_rad_s") &&
                        Contains("rad/s of at most 2000 (19099 rpm)") && Contains("not rpm") &&
                        Contains("4803 rpm is 503") && Contains("highest: 4803.3"));
  // the motor's 600 rad/s is 5730 rpm, in the map and in the limit
  CHECK_THROWS_WITH(Motor::from_tables(in_rpm(map), in_rpm(limit)),
                    Contains("motor_efficiency.csv:") && Contains("rad/s of at most 4000") &&
                        Contains("5730 rpm is 600"));
  CHECK_THROWS_WITH(Motor::from_tables(map, in_rpm(limit)),
                    Contains("motor_max_torque.csv:") && Contains("torque limit"));
  // within the limits, but one table in rpm and the other in rad/s: 9.55 times apart
  CsvTable slow = map, slow_limit = limit;
  for (auto* t : {&slow, &slow_limit})
    for (auto& r : t->rows) r[0] *= 0.5;  // top speed 300 rad/s
  CHECK_NOTHROW(Motor::from_tables(slow, slow_limit));
  CHECK_THROWS_WITH(Motor::from_tables(slow, in_rpm(slow_limit)),
                    Contains("motor_max_torque.csv w_rad_s") && Contains("up to 300 rad/s") &&
                        Contains("9.55 times higher") && Contains("other units"));
  CHECK_THROWS_WITH(Motor::from_tables(in_rpm(slow), slow_limit), Contains("9.55 times lower"));
  // an efficiency in percent is named by its speed row and its torque (the column "0" read
  // as "column 0" before)
  CsvTable percent = map;
  percent.rows[2][1] = 70;
  CHECK_THROWS_WITH(Motor::from_tables(percent, limit),
                    Contains("motor_efficiency.csv:4 at torque 0 N m: expected efficiencies in "
                             "(0, 1], got 70. Hint: efficiency is a ratio, not a percentage"));
  // a torque limit written as the power (30 kW as 30000): refused at its row
  CsvTable power = limit;
  for (auto& r : power.rows) r[1] = 30000;
  CHECK_THROWS_WITH(Motor::from_tables(map, power),
                    Contains("motor_max_torque.csv:2 column T_max_Nm: expected torque limits "
                             "within about the efficiency map's torques (up to 160 N m") &&
                        Contains("got 30000 N m") && Contains("not a power in W"));
}

TEST_CASE("csv from spreadsheets and other systems: quotes, CR lines, separators, UTF-16",
          "[csv][session14]") {
  // a quoted header and quoted cells (standard CSV) read as their text
  const auto q = parse_csv("\"time_s\",\"speed_mps\"\n\"0\",1\n1,2\n", "q.csv");
  CHECK(q.values("time_s") == std::vector<double>{0, 1});
  // classic Mac OS line ends (CR only) end lines, as LF and CRLF do
  const auto cr = parse_csv("time_s,speed_mps\r0,1\r1,2\r", "cr.csv");
  CHECK(cr.values("speed_mps") == std::vector<double>{1, 2});
  CHECK(cr.line == std::vector<std::size_t>{2, 3});
  // a German spreadsheet's ';' and decimal commas, and tabs, are named
  CHECK_THROWS_WITH(parse_csv("time_s;speed_mps\n0;1,5\n", "de.csv"),
                    Contains("de.csv:1: expected column names separated by commas, got names "
                             "separated by semicolons") &&
                        Contains("'.' as the decimal point"));
  CHECK_THROWS_WITH(parse_csv("time_s\tspeed_mps\n0\t1\n", "tab.csv"),
                    Contains("separated by tabs"));
  CHECK_THROWS_WITH(
      parse_csv("time_s,speed_mps\n0,13,9\n", "dc.csv"),
      Contains("expected 2 comma-separated values, got 3") && Contains("a decimal comma (13,9)"));
  // UTF-16 (Notepad's "Unicode") is refused as such, not as a missing column
  const std::string u16("\xFF\xFEt\0i\0m\0e\0", 10);
  CHECK_THROWS_WITH(parse_csv(u16, "u.csv"),
                    Contains("expected a text file in UTF-8 or ASCII, got a UTF-16 file"));
  CHECK_THROWS_WITH(parse_csv(std::string("a,b\n1,\0\n", 8), "n.csv"), Contains("NUL bytes"));
}

TEST_CASE("csv: a file cut off mid-number, JSON and map tables given as the cycle",
          "[csv][cycle][session15]") {
  // the last line without a line end, in a number that ends in its decimal point
  CHECK_THROWS_WITH(parse_csv("time_s,speed_mps\n0,0\n314,12.", "cut.csv"),
                    Contains("cut.csv:3: expected a last line that is complete, got '314,12.'") &&
                        Contains("looks cut off") && Contains("12.0"));
  // a short last line without a line end: the same cut, said as such
  CHECK_THROWS_WITH(
      parse_csv("time_s,speed_mps\n0,0\n314", "cut2.csv"),
      Contains("expected 2 comma-separated values, got 1") && Contains("the file looks cut off"));
  CHECK_THROWS_WITH(parse_csv("time_s,speed_mps\n0,0\n314\n", "short.csv"), !Contains("cut off"));
  // cut after a comma, or in an exponent (a trial's "168," got "use plain decimal numbers")
  CHECK_THROWS_WITH(parse_csv("time_s,speed_mps\n0,0\n168,", "cut3.csv"),
                    Contains("cut3.csv:3: expected a last line that is complete, got '168,', "
                             "without a line end and with its last value missing") &&
                        Contains("looks cut off") && Contains("complete the row"));
  CHECK_THROWS_WITH(parse_csv("time_s,speed_mps\n0,0\n168,1e", "cut4.csv"),
                    Contains("in a number that ends in 'e'") && Contains("looks cut off"));
  // an empty cell inside the file: asked to be filled in, not to be a plain decimal number
  CHECK_THROWS_WITH(parse_csv("time_s,speed_mps\n0,\n1,2\n", "hole.csv"),
                    Contains("hole.csv:2: expected a number in column 'speed_mps', got ''") &&
                        Contains("fill in the empty cell") && !Contains("cut off"));
  // the same number with its line end, and a last line without one, are fine
  CHECK(parse_csv("time_s,speed_mps\n0,0\n314,12.\n", "ok.csv").values("speed_mps")[1] == 12.0);
  CHECK(parse_csv("time_s,speed_mps\n0,0\n314,12.5", "ok.csv").values("speed_mps")[1] == 12.5);
  // a vehicle file given as a table
  CHECK_THROWS_WITH(parse_csv("{\n  \"format\": \"dpems-vehicle\",\n  \"a\": 1\n}\n", "v.json"),
                    Contains("v.json: expected a CSV table") &&
                        Contains("starts with '{', as JSON does") && Contains("--vehicle"));
  // a map given as the cycle: none of the cycle's columns
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("w_rad_s,T_Nm,fuel_g_s\n0,0,0\n", "engine.csv")),
                    Contains("expected a drive cycle: a speed trace (time_s, speed_mps) or a "
                             "per-stage table") &&
                        Contains("got a table with the columns w_rad_s, T_Nm, fuel_g_s and none "
                                 "of those"));
}

TEST_CASE("cycle files: unit and column slips are refused", "[cycle][session14]") {
  // times in milliseconds: a 1000 s step
  CHECK_THROWS_WITH(
      cycle_from_table(parse_csv("time_s,speed_mps\n0,0\n1000,1\n2000,2\n", "ms.csv")),
      Contains("expected a time step of at most 60 s, got 1000 s") &&
          Contains("divide them by 1000"));
  CHECK_NOTHROW(cycle_from_table(parse_csv("time_s,speed_mps\n0,0\n60,1\n", "slow.csv")));
  // a column the reader would ignore: a road grade the models do not have
  CHECK_THROWS_WITH(
      cycle_from_table(parse_csv("time_s,speed_mps,grade_pct\n0,0,6\n1,1,6\n", "g.csv")),
      Contains("expected only the columns time_s, speed_mps, got the column 'grade_pct'") &&
          Contains("no road grade"));
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("time_ms,speed_mps\n0,0\n1000,1\n", "t.csv")),
                    Contains("'time_ms'") && Contains("the time column is time_s, in seconds: "
                                                      "rename it"));
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("time_s,speed_kmh\n0,0\n1,1\n", "k.csv")),
                    Contains("the speed column is speed_mps, in m/s: rename it"));
  // a speed trace with a gear column (it read as a per-stage table, and time_s was "unknown")
  CHECK_THROWS_WITH(
      cycle_from_table(parse_csv("time_s,speed_mps,gear\n0,0,1\n1,1,1\n2,2,1\n", "tg.csv")),
      Contains("got a speed trace with a gear column") &&
          Contains("a speed trace cannot carry gears"));
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("time_s,speed_mps,note\n0,0,1\n1,1,1\n", "n.csv")),
                    Contains("'note'") && Contains("misnamed"));
  // two rows swapped: times that fall, not an uneven step
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("time_s,speed_mps\n0,0\n2,1\n1,1\n3,1\n", "sw.csv")),
                    Contains("expected strictly increasing times, got 2 then 1"));
  // a stage table whose accelerations do not match its speeds (left at 0, or in km/h/s)
  std::string st = "stage,speed_mps,accel_mps2,gear\n";
  std::string kmh = st, ok = st;
  for (int k = 0; k < 20; ++k) {
    const double v = k < 10 ? k : 20 - k, a = k == 0 ? 0 : (k < 10 ? 1 : -1);
    st += std::to_string(k) + "," + std::to_string(v) + ",0,1\n";
    kmh += std::to_string(k) + "," + std::to_string(v) + "," + std::to_string(3.6 * a) + ",1\n";
    ok += std::to_string(k) + "," + std::to_string(v) + "," + std::to_string(a) + ",1\n";
  }
  CHECK_THROWS_WITH(cycle_from_table(parse_csv(st, "z.csv")),
                    Contains("accelerations that match the changes of the speeds") &&
                        Contains("got 0 m/s") && Contains("fill the accel_mps2 column"));
  CHECK_THROWS_WITH(cycle_from_table(parse_csv(kmh, "k.csv")), Contains("unit (m/s^2)"));
  CHECK(cycle_from_table(parse_csv(ok, "ok.csv")).size() == 20);
}

TEST_CASE("motor tables: a transposed map and swapped limit values are named",
          "[motor][session14]") {
  const std::string map = "w_rad_s,0,100,250\n0,0.8,0.9,0.9\n500,0.8,0.9,0.9\n1100,0.8,0.9,0.9\n";
  const std::string lim = "w_rad_s,T_max_Nm\n0,250\n360,250\n1100,82\n";
  CHECK_NOTHROW(Motor::from_tables(parse_csv(map, "m.csv"), parse_csv(lim, "l.csv")));
  // the same map written with speeds in the header row and torques down the first column
  const std::string tr = "T_Nm,0,500,1100\n0,0.8,0.8,0.8\n100,0.9,0.9,0.9\n250,0.9,0.9,0.9\n";
  CHECK_THROWS_WITH(Motor::from_tables(parse_csv(tr, "m.csv"), parse_csv(lim, "l.csv")),
                    Contains("m.csv: expected an efficiency map with speeds down the first "
                             "column") &&
                        Contains("the map looks transposed"));
  // a transposed map whose speeds are within 4x of the limit's (a trial's: 200 against 800
  // rad/s, torques 800 against a limit of 180 N m; it was accepted, +34 % fuel)
  const std::string lim2 = "w_rad_s,T_max_Nm\n0,180\n250,180\n800,56\n";
  const std::string tr2 = "T_Nm,0,400,800\n0,0.8,0.8,0.8\n100,0.9,0.9,0.9\n200,0.9,0.9,0.9\n";
  CHECK_THROWS_WITH(Motor::from_tables(parse_csv(tr2, "m.csv"), parse_csv(lim2, "l.csv")),
                    Contains("the map looks transposed"));
  const std::string map2 = "w_rad_s,0,100,200\n0,0.8,0.9,0.9\n400,0.8,0.9,0.9\n800,0.8,0.9,0.9\n";
  CHECK_NOTHROW(Motor::from_tables(parse_csv(map2, "m.csv"), parse_csv(lim2, "l.csv")));
  // the reference motor's tables, and the same map transposed
  const std::string dir = std::string(DPEMS_DATA_DIR) + "/parallel_hev/";
  const auto lref = read_csv(dir + "motor_max_torque.csv");
  CHECK_NOTHROW(Motor::from_tables(read_csv(dir + "motor_efficiency.csv"), lref));
  std::vector<std::vector<std::string>> cells;
  {
    std::ifstream in(dir + "motor_efficiency.csv");
    for (std::string line; std::getline(in, line);) {
      if (line.empty()) continue;
      cells.emplace_back();
      std::stringstream ss(line);
      for (std::string c; std::getline(ss, c, ',');) cells.back().push_back(c);
    }
  }
  std::string tref;
  for (std::size_t j = 0; j < cells[0].size(); ++j) {
    for (std::size_t i = 0; i < cells.size(); ++i) {
      if (i != 0) tref.push_back(',');
      tref.append(i == 0 && j == 0 ? std::string("T_Nm") : cells[i][j]);
    }
    tref.push_back('\n');
  }
  CHECK_THROWS_WITH(Motor::from_tables(parse_csv(tref, "t.csv"), lref),
                    Contains("the map looks transposed"));
  // the limit's values swapped under its header
  const std::string sw = "w_rad_s,T_max_Nm\n250,0\n250,360\n82,1100\n";
  CHECK_THROWS_WITH(Motor::from_tables(parse_csv(map, "m.csv"), parse_csv(sw, "l.csv")),
                    Contains("l.csv w_rad_s: expected speeds that rise from row to row") &&
                        Contains("look swapped"));
  // an efficiency of 0 at zero torque (as some published maps have) and a loss map in W
  const std::string z = "w_rad_s,0,100,250\n0,0,0.9,0.9\n1100,0.8,0.9,0.9\n";
  CHECK_THROWS_WITH(Motor::from_tables(parse_csv(z, "z.csv"), parse_csv(lim, "l.csv")),
                    Contains("got 0") && Contains("give the value of the neighbouring point"));
  const std::string w = "w_rad_s,0,100,250\n0,300,400,900\n1100,300,900,1900\n";
  CHECK_THROWS_WITH(Motor::from_tables(parse_csv(w, "w.csv"), parse_csv(lim, "l.csv")),
                    Contains("a loss map in W needs converting"));
}

// A trial's battery table with depth of discharge as its soc column (V_oc falling as "SOC"
// rises) ran optimal with the level set and stopped the boundary line's search with an error
// about controls; a per-stage table exported at 2 s ran as 1 s stages (half the distance and
// fuel), its accelerations half of what 1 s stages have, inside the sums' 1/3..3 window.
TEST_CASE("a DoD battery column and a stage table of 2 s stages are refused", "[hev][session19]") {
  const std::string head = "soc,voc_V,r_dis_ohm,r_chg_ohm\n";
  CHECK_THROWS_WITH(BatteryElectric::from_table(parse_csv(
                        head + "0,214,0.3,0.9\n0.5,200,0.27,0.3\n1,180,0.3,0.3\n", "dod.csv")),
                    Contains("dod.csv voc_V: expected open-circuit voltages that rise with SOC") &&
                        Contains("got 214 V at SOC 0 and 180 V at SOC 1") &&
                        Contains("depth of discharge"));
  // a constant voltage (a simplified pack) is fine, and so is the reference table
  CHECK_NOTHROW(
      BatteryElectric::from_table(parse_csv(head + "0,200,0.3,0.3\n1,200,0.3,0.3\n", "flat.csv")));
  CHECK_NOTHROW(BatteryElectric::from_csv(data + "/parallel_hev/battery_pack.csv"));
  const std::string cell = "temp_C,soc,voc_V,r_dis_15Ah_ohm,r_chg_15Ah_ohm\n";
  CHECK_THROWS_WITH(BatteryElectricByTemp::from_table(
                        parse_csv(cell + "10,0.4,3.5,0.002,0.002\n10,0.8,3.7,0.002,0.002\n" +
                                      "20,0.4,3.7,0.002,0.002\n20,0.8,3.5,0.002,0.002\n",
                                  "cell.csv")),
                    Contains("cell.csv voc_V (temp_C 20): expected open-circuit voltages that "
                             "rise with SOC"));

  // JN-1015's stage table, and the same speeds with the accelerations of 2 s stages
  const DriveCycle ref = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  std::string one = "stage,speed_mps,accel_mps2,gear\n", two = one;
  for (std::size_t k = 0; k < ref.size(); ++k) {
    const auto& w = ref.stages[k];
    const std::string row = std::to_string(k) + "," + dpems::detail::num(w.speed_mps) + ",";
    one += row + dpems::detail::num(w.accel_mps2) + "," + std::to_string(w.gear) + "\n";
    two += row + dpems::detail::num(w.accel_mps2 / 2) + "," + std::to_string(w.gear) + "\n";
  }
  CHECK_NOTHROW(stage_table_from_table(parse_csv(one, "one.csv")));
  CHECK_THROWS_WITH(stage_table_from_table(parse_csv(two, "two.csv")),
                    Contains("two.csv accel_mps2: expected stages of 1 s") &&
                        Contains("a table of 2 s stages") && Contains("speed trace"));
  // read at its own stage duration, the 2 s table is fine
  CHECK_NOTHROW(stage_table_from_table(parse_csv(two, "two.csv"), 2.0));
}

// A trial's engine map with an extra bsfc_g_kWh column ran without a word (the column was
// ignored); cycle files refuse unknown columns, and so do the maps read by column name now.
TEST_CASE("map tables with a column the reader would ignore are refused", "[hev][session19]") {
  const auto refused = [](auto&& load, const std::string& what) {
    try {
      load();
    } catch (const dpems::InvalidInput& e) {
      const std::string m = e.what();
      return m.find("expected only the columns") != std::string::npos &&
             m.find("got the column '" + what + "'") != std::string::npos &&
             m.find("remove the column") != std::string::npos;
    }
    return false;
  };
  CHECK(refused(
      [] {
        return Engine::from_table(
            parse_csv("w_rad_s,T_drag_Nm,eta_internal,T_max_Nm,bsfc_g_kWh\n"
                      "100,20,0.3,100,250\n300,25,0.35,150,240\n",
                      "e.csv"));
      },
      "bsfc_g_kWh"));
  CHECK(refused(
      [] {
        return BatteryElectric::from_table(parse_csv(
            "soc,voc_V,r_dis_ohm,r_chg_ohm,temp_C\n0,200,0.3,0.3,25\n1,220,0.3,0.3,25\n", "b.csv"));
      },
      "temp_C"));
  CHECK(refused(
      [] {
        return Motor::from_tables(
            parse_csv("w_rad_s,0,100,250\n0,0.8,0.9,0.9\n1100,0.8,0.9,0.9\n", "m.csv"),
            parse_csv("w_rad_s,T_max_Nm,P_max_W\n0,250,0\n1100,250,0\n", "l.csv"));
      },
      "P_max_W"));
  CHECK_NOTHROW(Engine::from_csv(data + "/parallel_hev/engine.csv"));
}

// A trial's exports: a headerless file (MATLAB's writematrix) and a header with units got "is
// this the cycle? A map ...", trailing commas and a comment line the decimal-comma hint.
TEST_CASE("cycle exports: no header, units in the header, trailing commas, a comment line",
          "[cycle][session19]") {
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("0,0.0\n1,0.5\n2,1.0\n", "nohead.csv")),
                    Contains("nohead.csv:1: expected a header line of column names, got a first "
                             "line of numbers (0, 0.0): the file has no header line") &&
                        Contains("add the header line above the data (a cycle: time_s,speed_mps"));
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("0,0\n1,0.5\n", "zero.csv")),
                    Contains("the file has no header line"));
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("time [s],speed [km/h]\n0,0\n1,3.6\n", "units.csv")),
                    Contains("name the columns time_s and speed_mps") &&
                        Contains("these speeds are in km/h, divide them by 3.6"));
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("time_s,speed_mps\n0,0.0,\n1,0.5,\n", "trail.csv")),
                    Contains("trail.csv:2: expected 2 comma-separated values, got 3") &&
                        Contains("remove the trailing commas") && !Contains("decimal"));
  CHECK_THROWS_WITH(
      cycle_from_table(parse_csv("# exported from tool X\ntime_s,speed_mps\n0,0\n", "c.csv")),
      Contains("is read as the header: remove the comment lines") && !Contains("decimal"));
  // a decimal comma still gets its hint
  CHECK_THROWS_WITH(cycle_from_table(parse_csv("time_s,speed_mps\n0,0\n1,13,9\n", "dc.csv")),
                    Contains("decimal comma"));
}

// A trial's 1 s stage tables in other tools' conventions ran as mean speeds without a word:
// start speeds with forward differences (QSS style) at -7 % fuel, end speeds with backward
// differences at +7 % (JN-1015). They are legitimate: read so (StageSpeed), they are converted
// to the mean speeds; read in the wrong convention, the reader warns.
TEST_CASE("per-stage tables in the start or end speed convention: warned, and converted on request",
          "[cycle][session20]") {
  const std::vector<double> v = read_csv(data + "/cycles/jn1015.csv").values("speed_mps");
  const DriveCycle mean = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  REQUIRE(mean.size() == v.size());
  CHECK(mean.warnings.empty());
  // the same cycle in the three conventions, speeds at `digits` decimals
  const auto table = [&](StageSpeed s, int digits) {
    std::string out = "stage,speed_mps,accel_mps2,gear\n";
    const auto num = [&](double x) {
      std::ostringstream o;
      o.setf(std::ios::fixed);
      o.precision(digits);
      o << x;
      return o.str();
    };
    const std::size_t n = v.size();
    for (std::size_t k = 0; k < n; ++k) {
      double speed = 0, accel = 0;
      if (s == StageSpeed::mean)
        speed = k ? (v[k - 1] + v[k]) / 2 : v[0], accel = k ? v[k] - v[k - 1] : 0;
      else if (s == StageSpeed::end)
        speed = v[k], accel = k ? v[k] - v[k - 1] : 0;
      else
        speed = v[k], accel = k + 1 < n ? v[k + 1] - v[k] : 0;
      out += std::to_string(k) + "," + num(speed) + "," + num(accel) + ",1\n";
    }
    return parse_csv(out, std::string(to_string(s)) + ".csv");
  };
  for (const StageSpeed s : {StageSpeed::mean, StageSpeed::start, StageSpeed::end}) {
    INFO("table in the convention " << to_string(s));
    // read in its own convention: no warning, and the mean speeds
    const DriveCycle c = stage_table_from_table(table(s, 9), 1.0, s);
    CHECK(c.warnings.empty());
    // (a start table's stage k is the mean table's stage k + 1: it has no standstill stage 0)
    const std::size_t shift = s == StageSpeed::start ? 1 : 0;
    for (std::size_t k = 0; k + shift < c.size(); ++k) {
      CHECK(c.stages[k].speed_mps == Approx(mean.stages[k + shift].speed_mps).margin(1e-8));
      CHECK(c.stages[k].accel_mps2 == Approx(mean.stages[k + shift].accel_mps2).margin(1e-8));
    }
    // at one decimal, too coarse to tell the conventions apart by much, still no warning
    CHECK(stage_table_from_table(table(s, 1), 1.0, s).warnings.empty());
    // read in each other convention: one warning that names the right one
    for (const StageSpeed r : {StageSpeed::mean, StageSpeed::start, StageSpeed::end}) {
      if (r == s) continue;
      INFO("read as " << to_string(r));
      try {
        const DriveCycle w = stage_table_from_table(table(s, 2), 1.0, r);
        REQUIRE(w.warnings.size() == 1);
        CHECK_THAT(w.warnings[0], Contains(std::string(to_string(s)) + ".csv: its speeds fit") &&
                                      Contains(std::string("--stage-speeds ") + to_string(s)));
      } catch (const dpems::InvalidInput& e) {
        // a conversion that gives negative speeds is refused and names the right convention
        CHECK(r != StageSpeed::mean);
        CHECK_THAT(e.what(), Contains("expected a mean speed >= 0") &&
                                 Contains(std::string("fit '") + to_string(s) + "' best"));
      }
    }
  }
  // a trace has mean speeds by construction; another convention for it is a mistake
  CHECK_THROWS_WITH(load_cycle(data + "/cycles/jn1015.csv", StageSpeed::end),
                    Contains("expected a per-stage table") && Contains("got a speed trace") &&
                        Contains("leave out --stage-speeds"));
  // the shipped traces' stages, read as stage tables, fit the mean convention
  for (const char* f : {"udds", "hwfet", "nedc", "ftp75", "wltc3b"}) {
    INFO(f);
    const DriveCycle c = load_speed_trace(data + "/cycles/" + f + ".csv");
    std::string out = "stage,speed_mps,accel_mps2,gear\n";
    for (std::size_t k = 0; k < c.size(); ++k)
      out += std::to_string(k) + "," + dpems::detail::num(c.stages[k].speed_mps) + "," +
             dpems::detail::num(c.stages[k].accel_mps2) + ",1\n";
    CHECK(stage_table_from_table(parse_csv(out, "t.csv")).warnings.empty());
  }
}
