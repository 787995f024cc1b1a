// Vehicle files (JSON), MATLAB files (libmatio) and the series hybrid (issue 14).
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <dpems/hev/mat.hpp>
#include <dpems/hev/series_hev.hpp>
#include <dpems/hev/vehicle_file.hpp>
#include <dpems/solve.hpp>
#include <phev_study/studies.hpp>

using namespace dpems;
using namespace dpems::hev;

namespace {
const std::string data = DPEMS_DATA_DIR;
const std::string ref_file = data + "/vehicles/reference-parallel-hev.json";
const std::string series_file = data + "/vehicles/series-hybrid.json";

std::string tmp_dir() {
  const auto d = std::filesystem::temp_directory_path() / "dpems_test_vehicle_files";
  std::filesystem::create_directories(d);
  return d.string();
}
std::string slurp(const std::string& p) {
  std::ifstream f(p);
  return std::string(std::istreambuf_iterator<char>(f), {});
}
/// The reference file with one textual replacement (must occur), parsed as if it were at
/// data/vehicles/ (so that its relative map paths resolve).
std::string message_of(const std::string& from, const std::string& to,
                       const std::string& file = ref_file) {
  std::string t = slurp(file);
  const auto pos = t.find(from);
  REQUIRE(pos != std::string::npos);
  t.replace(pos, from.size(), to);
  try {
    (void)parse_vehicle_file(t, file);
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST_CASE("the reference vehicle file gives the built-in reference vehicle exactly") {
  const VehicleFile v = load_vehicle_file(ref_file);
  const ParallelHev d = ParallelHev::load(data);
  CHECK(v.architecture == "parallel");
  CHECK(v.parallel.vehicle.rolling_force_N() == 144.0);  // c_r (m g), exactly
  CHECK(d.vehicle.rolling_force_N() == 144.0);
  CHECK(v.parallel.vehicle.aero_coeff_Ns2pm2 == d.vehicle.aero_coeff_Ns2pm2);
  CHECK(v.parallel.transmission.ratios == d.transmission.ratios);
  CHECK(v.parallel.battery.capacity_As == d.battery.capacity_As);
  CHECK(v.parallel.thermal.channel_area_m2 == d.thermal.channel_area_m2);
  CHECK(v.parallel.thermal.alpha1_W_per_K() == d.thermal.alpha1_W_per_K());
  CHECK(v.temperature_dependent_pack.has_value());
  CHECK(v.temperature_dependent_pack->capacity_As == 15.0 * 3600.0);
  // the powertrain at every stage and a few controls is bit-identical
  const DriveCycle c = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  for (const auto& w : c.stages)
    for (double u : {-1.0, -0.3, 0.0, 0.5, 1.0}) {
      const Powertrain a = v.parallel.powertrain(u, w.gear, w), b = d.powertrain(u, w.gear, w);
      REQUIRE(a.feasible == b.feasible);
      REQUIRE(a.fuel_rate_kg_s == b.fuel_rate_kg_s);
      REQUIRE(a.motor_power_W == b.motor_power_W);
    }
}

// A trial's pack of two strings: the temperature-dependent pack had no cells_in_parallel, so
// its resistance was twice the real one, silently (C-coupled +4 %).
TEST_CASE("the temperature-dependent pack takes strings in parallel: R / p, capacity x p") {
  std::string t = slurp(ref_file);
  const std::string from = "\"cells_in_series\": 70,";
  const auto pos = t.find(from);
  REQUIRE(pos != std::string::npos);
  t.replace(pos, from.size(), from + " \"cells_in_parallel\": 2,");
  const VehicleFile two = parse_vehicle_file(t, ref_file), one = load_vehicle_file(ref_file);
  REQUIRE(two.temperature_dependent_pack.has_value());
  const BatteryElectricByTemp &b2 = *two.temperature_dependent_pack,
                              &b1 = *one.temperature_dependent_pack;
  CHECK(b2.capacity_As == 2 * b1.capacity_As);
  for (double theta : {10.0, 25.0, 40.0})
    for (double soc : {0.2, 0.55, 0.8}) {
      CHECK(b2.open_circuit_V(theta, soc) == b1.open_circuit_V(theta, soc));
      CHECK(b2.r_discharge_ohm(theta, soc) == Approx(b1.r_discharge_ohm(theta, soc) / 2));
      CHECK(b2.r_charge_ohm(theta, soc) == Approx(b1.r_charge_ohm(theta, soc) / 2));
    }
  CHECK_THAT(
      message_of("\"cells_in_series\": 70,", "\"cells_in_series\": 70, \"cells_in_parallel\": 0,"),
      Catch::Contains("/battery_temperature_dependent/cells_in_parallel: expected a whole "
                      "number from 1 to 10000, got 0"));
}

TEST_CASE("the shift rule: the file's own, or made from the ratios, wrong counts refused") {
  const VehicleFile ref = load_vehicle_file(ref_file);
  const ShiftRule d{};
  CHECK(ref.shift_rule.upshift_mps == d.upshift_mps);  // the built-in reference rule, exactly
  CHECK(ref.shift_rule.downshift_factor == d.downshift_factor);
  CHECK(ref.shift_rule.max_gear == d.max_gear);
  const std::string rule =
      "\"shift_rule\": {\"upshift_mps\": [5.0, 9.72, 13.9, 18.9, 25.0], \"downshift_factor\": "
      "0.8},";
  std::string t = slurp(ref_file);
  REQUIRE(t.find(rule) != std::string::npos);
  // an 8-speed without a rule: one upshift speed per gear change, from its ratios
  t.replace(t.find(rule), rule.size(), "");
  const std::string six = "[17.0, 9.6, 6.3, 4.6, 3.7, 3.5]";
  t.replace(t.find(six), six.size(), "[20, 14, 10.5, 8, 6.4, 5.2, 4.3, 3.6]");
  const VehicleFile eight = parse_vehicle_file(t, ref_file);
  CHECK(eight.shift_rule.max_gear == 8);
  CHECK(eight.shift_rule.upshift_mps ==
        ShiftRule::from_ratios(eight.parallel.transmission.ratios, 0.3).upshift_mps);
  // the reference's six-speed rule with eight gears is a clear error
  CHECK_THAT(message_of("[17.0, 9.6, 6.3, 4.6, 3.7, 3.5]", "[20, 14, 10.5, 8, 6.4, 5.2, 4.3, 3.6]"),
             Catch::Contains("/transmission/shift_rule/upshift_mps: expected 7 upshift speeds "
                             "(one per upshift of the 8 gears), got 5") &&
                 Catch::Contains("remove shift_rule to derive it from the ratios"));
  CHECK_THAT(message_of("[5.0, 9.72, 13.9, 18.9, 25.0]", "[5.0, 9.72, 9.0, 18.9, 25.0]"),
             Catch::Contains("/transmission/shift_rule/upshift_mps/2: expected speeds > 0 that "
                             "increase"));
  CHECK_THAT(message_of("\"downshift_factor\": 0.8}", "\"upshift_engine_rad_s\": 300}"),
             Catch::Contains("/transmission/shift_rule: expected either upshift_mps or "
                             "upshift_engine_rad_s, got both"));
  t = slurp(ref_file);
  t.replace(t.find(rule), rule.size(), "\"shift_rule\": {\"upshift_engine_rad_s\": 250},");
  CHECK(parse_vehicle_file(t, ref_file).shift_rule.upshift_mps[0] == Approx(250 * 0.3 / 17.0));
}

TEST_CASE("a heavier vehicle file has a larger rolling resistance") {
  std::string t = slurp(ref_file);
  t.replace(t.find("\"mass_kg\": 1800"), 15, "\"mass_kg\": 2000");
  const VehicleFile v = parse_vehicle_file(t, ref_file);
  CHECK(v.parallel.vehicle.rolling_force_N() ==
        Approx(0.00815494393476045 * 2000 * 9.81).epsilon(1e-15));
}

TEST_CASE("vehicle file errors name the file and the JSON path") {
  CHECK_THAT(message_of("\"capacity_Ah\": 6", "\"capacity_Ah\": -6"),
             Catch::Contains(ref_file +
                             ": /battery/capacity_Ah: expected a number in (0, 10000] Ah, got -6"));
  CHECK_THAT(
      message_of("\"capacity_Ah\": 6", "\"capacity_Ah\": \"6\""),
      Catch::Contains("/battery/capacity_Ah: expected a number") && Catch::Contains("got \"6\""));
  CHECK_THAT(message_of("\"mass_kg\": 1800", "\"mas_kg\": 1800"),
             Catch::Contains("/vehicle/mas_kg: expected a known key") &&
                 Catch::Contains("Hint: check the spelling"));
  CHECK_THAT(message_of("\"charge_efficiency\": 0.9,\n    \"max_discharge_A\": 100,\n    "
                        "\"max_charge_A\": 125,\n    \"tables\"",
                        "\"charge_efficiency\": 90,\n    \"max_discharge_A\": 100,\n    "
                        "\"max_charge_A\": 125,\n    \"tables\""),
             Catch::Contains("/battery/charge_efficiency: expected a number in (0, 1]") &&
                 Catch::Contains("not a percentage"));
  CHECK_THAT(message_of("../parallel_hev/engine.csv", "../parallel_hev/no_such_engine.csv"),
             Catch::Contains(
                 "/engine/map: expected an existing file (relative to the vehicle file's folder") &&
                 Catch::Contains("no_such_engine.csv") &&
                 Catch::Contains("copy the maps beside it, or give absolute paths"));
  CHECK_THAT(
      message_of("\"lower_heating_value_J_per_kg\": 42.5e6",
                 "\"lower_heating_value_J_per_kg\": 42.5"),
      Catch::Contains("/engine/lower_heating_value_J_per_kg") && Catch::Contains("not MJ/kg"));
  CHECK_THAT(message_of("\"architecture\": \"parallel\"", "\"architecture\": \"paralel\""),
             Catch::Contains("/architecture: expected \"parallel\" or \"series\""));
  CHECK_THAT(message_of("\"inertia_kgm2\": 0.14,", ""),
             Catch::Contains("/engine/inertia_kgm2: expected a value (the key is required)"));
  CHECK_THAT(message_of("\"points\": 61", "\"points\": 1.5"),
             Catch::Contains("/grids/soc/points: expected a whole number from 2"));
  CHECK_THAT(message_of("\"soc\": [0.55, 0.56]", "\"soc\": [0.56, 0.55]"),
             Catch::Contains("/targets/soc: expected lo <= hi"));
  CHECK_THAT(message_of("{\n  \"format\"", "{\n  \"format\" ,"),
             Catch::Contains("expected a JSON document"));
  CHECK_THAT(message_of("\"mass_kg\": 1800", "\"mass_kg\": 1.8"),
             Catch::Contains("/vehicle/mass_kg: expected a number in [50, 100000] kg, got 1.8") &&
                 Catch::Contains("not tonnes"));
  // the pack's own table multiplied by a cell count: tens of kV
  CHECK_THAT(message_of("\"cells_in_series\": 1,", "\"cells_in_series\": 96,"),
             Catch::Contains("/battery/tables: expected a pack open-circuit voltage of at most "
                             "2000 V") &&
                 Catch::Contains("give the table per cell with cells_in_series, or per pack"));
  CHECK_THROWS_WITH(parse_vehicle_file("[1, 2]", "list.json"),
                    Catch::Contains("list.json: /: expected a JSON object (the vehicle's keys), "
                                    "got an array"));
  CHECK_THAT(message_of("../parallel_hev/battery_pack.csv", "../cycles/jn1015.csv"),
             Catch::Contains("jn1015.csv: expected a column named 'soc'"));
  CHECK_THAT(message_of("\"max_torque\": \"../parallel_hev/motor_max_torque.csv\"",
                        "\"max_torque\": {\"w_rad_s\": [0, 100], \"T_max_Nm\": [130]}"),
             Catch::Contains("/motor/max_torque/T_max_Nm: expected an array of at least 2"));
  CHECK_THAT(message_of("\"max_torque\": \"../parallel_hev/motor_max_torque.csv\"",
                        "\"max_torque\": {\"file\": \"m.mat\"}"),
             Catch::Contains("/motor/max_torque/file: expected a reader for MATLAB files"));
}

TEST_CASE("sign and unit slips in a vehicle file are refused with the row or key") {
  const std::string engine = "\"map\": \"../parallel_hev/engine.csv\"";
  const auto engine_map = [&](const std::string& drag, const std::string& tmax) {
    return "\"map\": {\"w_rad_s\": [100, 300, 500], \"T_drag_Nm\": " + drag +
           ", \"eta_internal\": [0.3, 0.4, 0.38], \"T_max_Nm\": " + tmax + "}";
  };
  // a negative drag would give torque for free; a negative full-load torque is a sign slip
  CHECK_THAT(message_of(engine, engine_map("[-5, 10, 20]", "[100, 150, 140]")),
             Catch::Contains("/engine/map, row 1 T_drag_Nm: expected drag torques >= 0 N m") &&
                 Catch::Contains("got -5"));
  CHECK_THAT(message_of(engine, engine_map("[5, 10, 20]", "[100, -150, 140]")),
             Catch::Contains("row 2 T_max_Nm: expected full-load torques >= 0 N m, got -150"));
  CHECK_THAT(message_of("\"max_torque\": \"../parallel_hev/motor_max_torque.csv\"",
                        "\"max_torque\": {\"w_rad_s\": [0, 600], \"T_max_Nm\": [0, 0]}"),
             Catch::Contains("expected a torque limit > 0 N m at some speed"));
  // swapped drag and full-load columns; speeds in rpm; a torque limit in rpm beside a map in
  // rad/s (each gave an `optimal` result or blamed the battery before)
  CHECK_THAT(message_of(engine, engine_map("[100, 150, 140]", "[5, 10, 20]")),
             Catch::Contains("/engine/map, row 2 column T_drag_Nm: expected drag torques below "
                             "the full-load torques (the largest T_max_Nm is 20 N m") &&
                 Catch::Contains("got 150 N m") && Catch::Contains("check the column order"));
  CHECK_THAT(message_of(engine,
                        "\"map\": {\"w_rad_s\": [1000, 3000, 5000], \"T_drag_Nm\": "
                        "[5, 10, 20], \"eta_internal\": [0.3, 0.4, 0.38], \"T_max_Nm\": "
                        "[100, 150, 140]}"),
             Catch::Contains("/engine/map, row 2 column w_rad_s: expected speeds in rad/s of at "
                             "most 2000") &&
                 Catch::Contains("5000 rpm is 523.6 rad/s"));
  CHECK_THAT(
      message_of("\"max_torque\": \"../parallel_hev/motor_max_torque.csv\"",
                 "\"max_torque\": {\"w_rad_s\": [0, 3000], \"T_max_Nm\": [130, 40]}"),
      Catch::Contains("/motor/max_torque w_rad_s: expected a torque limit over about the "
                      "speeds of the efficiency map") &&
          Catch::Contains("(up to 600 rad/s), got speeds up to 3000 rad/s, 5 times higher") &&
          Catch::Contains("rpm times pi/30"));
  // a cell capacity in mAh: a pack far heavier than the vehicle
  CHECK_THAT(message_of("\"capacity_Ah\": 6", "\"capacity_Ah\": 6000"),
             Catch::Contains("/battery/capacity_Ah: expected a pack lighter than the vehicle: "
                             "at most 450 kWh for its 1800 kg") &&
                 Catch::Contains("not mAh"));
  CHECK(message_of("\"capacity_Ah\": 6", "\"capacity_Ah\": 60") == "no error");
  // the same for the temperature-dependent pack (70 cells of 15 Ah)
  CHECK_THAT(message_of("\"capacity_Ah\": 15", "\"capacity_Ah\": 5000"),
             Catch::Contains("/battery_temperature_dependent/capacity_Ah: expected a pack "
                             "lighter than the vehicle") &&
                 Catch::Contains("not mAh"));
  // a number beyond a double, a number in quotes
  CHECK_THAT(message_of("\"mass_kg\": 1800", "\"mass_kg\": 1e999"),
             Catch::Contains("expected a JSON document, got number overflow parsing '1e999'") &&
                 Catch::Contains("every number must fit a double") &&
                 !Catch::Contains("line and column"));
  CHECK_THAT(message_of("\"mass_kg\": 1800", "\"mass_kg\": \"1800\""),
             Catch::Contains("got \"1800\". Hint: write the number without quotes"));
  // a number with its unit, in quotes: the unit goes too (dropping the quotes alone fails again)
  CHECK_THAT(message_of("\"mass_kg\": 1800", "\"mass_kg\": \"1800 kg\""),
             Catch::Contains("Hint: write the number alone, without quotes and without its unit"));
  // a NaN in quotes: no hint to drop the quotes, which would be invalid JSON
  CHECK_THAT(message_of("\"mass_kg\": 1800", "\"mass_kg\": \"NaN\""),
             Catch::Contains("got \"NaN\". Hint: JSON has no NaN or infinity") &&
                 !Catch::Contains("without quotes"));
  // the reference vehicle with its pack table replaced by `rows`, under the usual header
  const auto with_pack_table = [](const std::string& name, const std::string& rows) {
    const std::string path = tmp_dir() + "/" + name;
    std::ofstream(path) << "soc,voc_V,r_dis_ohm,r_chg_ohm\n" << rows;
    return message_of("\"tables\": \"../parallel_hev/battery_pack.csv\"",
                      "\"tables\": \"" + path + "\"");
  };
  // a CSV value is named by its file and line, as written (before the scaling to the pack)
  CHECK_THAT(with_pack_table("negative_r.csv",
                             "0,3.6,0.002,0.002\n0.5,3.7,-0.0025,0.002\n1,4.1,0.002,0.002\n"),
             Catch::Contains("negative_r.csv:3 r_dis_ohm: expected positive resistances, got "
                             "-0.0025"));
  // the reference pack with its voltage and resistance columns swapped, or R in milliohm
  CHECK_THAT(with_pack_table("swapped.csv", "0,1.75,230,0.35\n0.6,0.30,250,1.00\n1,0.3,260,1\n"),
             Catch::Contains("/battery/tables: expected a pack that can deliver at least 1 kW") &&
                 Catch::Contains("swapped.csv:") && Catch::Contains("check the column order"));
  CHECK_THAT(with_pack_table("milliohm.csv", "0,230,1750,350\n0.6,250,300,1000\n1,260,300,1000\n"),
             Catch::Contains("56.3 W at most, at") && Catch::Contains("milliohm.csv:4") &&
                 Catch::Contains("not milliohm"));
  CHECK(with_pack_table("ohm.csv", "0,230,1.75,0.35\n0.6,250,0.3,1.0\n1,260,0.3,1.0\n") ==
        "no error");
  // a SOC column in percent, a cell table in kelvin, a battery mass in g
  CHECK_THAT(with_pack_table("soc_percent.csv",
                             "0,3.6,0.002,0.002\n50,3.7,0.002,0.002\n100,4.1,0.002,0.002\n"),
             Catch::Contains("soc_percent.csv:3 soc: expected SOC values as fractions") &&
                 Catch::Contains("got 50. Hint: the SOC is a fraction, not a percentage"));
  const std::string kelvin = tmp_dir() + "/cell_kelvin.csv";
  {
    std::ofstream f(kelvin);
    f << "temp_C,soc,voc_V,r_dis_15Ah_ohm,r_chg_15Ah_ohm\n";
    for (const char* t : {"273.15", "313.15"})
      for (const char* q : {"0", "1"}) f << t << "," << q << ",3.7,0.002,0.002\n";
  }
  CHECK_THAT(message_of("\"cell_table\": \"../parallel_hev/li_ion_cell_by_temperature.csv\"",
                        "\"cell_table\": \"" + kelvin + "\""),
             Catch::Contains("cell_kelvin.csv:2 temp_C: expected cell temperatures in deg C") &&
                 Catch::Contains("not K"));
  CHECK_THAT(message_of("\"mass_kg\": 3.84", "\"mass_kg\": 3840"),
             Catch::Contains("/thermal/mass_kg: expected a battery lighter than the vehicle's "
                             "1800 kg, got 3840 kg. Hint: the mass is in kg, not g"));
  // a thermal mass below 10 g a cell (a trial's 84s2p pack of 0.018 kg reached 171 degC)
  CHECK_THAT(message_of("\"mass_kg\": 3.84", "\"mass_kg\": 0.005"),
             Catch::Contains("/thermal/mass_kg: expected a thermal mass of at least 10 g per "
                             "cell (1 cell in /battery: 0.01 kg), got 0.005 kg") &&
                 Catch::Contains("the pack's, in kg"));
  // gears listed from the top down: named at the ratio, as written
  CHECK_THAT(message_of("\"ratios\": [17.0, 9.6, 6.3, 4.6, 3.7, 3.5],\n    \"shift_rule\": "
                        "{\"upshift_mps\": [5.0, 9.72, 13.9, 18.9, 25.0], \"downshift_factor\": "
                        "0.8},",
                        "\"ratios\": [3.5, 3.7, 4.6, 6.3, 9.6, 17.0],"),
             Catch::Contains("/transmission/ratios/1: expected ratios that decrease from gear 1 "
                             "up (gear 2 below gear 1's 3.5), got 3.7"));
  // a SOC in percent where a fraction is asked (the key's name has no unit to check)
  for (const auto& [from, to, where] :
       {std::array<std::string, 3>{"\"soc\": [0.55, 0.56]", "\"soc\": [55, 56]", "/targets/soc/0"},
        {"\"initial\": { \"soc\": 0.55", "\"initial\": { \"soc\": 55", "/initial/soc"}})
    CHECK_THAT(message_of(from, to),
               Catch::Contains(where + ": expected a number in [0, 1], got 55. Hint: the SOC is "
                                       "a fraction (0.55), not a percentage"));
  // ratios written wheel turns per engine turn (1 / 17 ...): named before the gear order
  CHECK_THAT(message_of("\"ratios\": [17.0, 9.6, 6.3, 4.6, 3.7, 3.5],",
                        "\"ratios\": [0.0588, 0.104, 0.159, 0.217, 0.27, 0.286],"),
             Catch::Contains("/transmission/ratios: expected ratios as engine speed / wheel "
                             "speed, above 1 in the lowest gear") &&
                 Catch::Contains("at most 0.286") && Catch::Contains("1 / 0.286 = 3.497"));
  CHECK_THAT(message_of("9.72, 13.9", "9.72, 9.0"),
             Catch::Contains("/upshift_mps/2: expected speeds > 0 that increase") &&
                 Catch::Contains("Hint: the n-th speed is where gear n shifts up"));
  CHECK_THAT(message_of("\"points\": 61", "\"points\": 61.5"),
             Catch::Contains("got 61.5. Hint: a count has no fraction"));
  // series: a genset fuel table in kW, an auxiliary load in kW
  const std::string sv = slurp(series_file);
  const auto g0 = sv.find("\"genset\": {"), g1 = sv.find("\"auxiliary_power_W\"");
  REQUIRE(g0 < g1);
  CHECK_THAT(message_of(sv.substr(g0, g1 - g0),
                        "\"genset\": {\"fuel_table\": {\"power_W\": [5, 50], "
                        "\"fuel_rate_kg_s\": [4e-4, 3e-3]}},\n  ",
                        series_file),
             Catch::Contains("/genset/fuel_table: expected a genset that delivers at least 1000 W "
                             "at its largest power_W, got 50 W. Hint: power_W is in W, not kW"));
  CHECK_THAT(message_of(sv.substr(g0, g1 - g0),
                        "\"genset\": {\"fuel_table\": {\"power_W\": [4e-4, 3e-3], "
                        "\"fuel_rate_kg_s\": [5000, 50000]}},\n  ",
                        series_file),
             Catch::Contains("got 0.003 W. Hint: these look like fuel rates: check the column "
                             "order"));
  CHECK_THAT(message_of("\"min_power_W\": 1000", "\"min_power_W\": 2", series_file),
             Catch::Contains("/genset/operating_line/min_power_W: expected a number in [100, "
                             "10000000] W, got 2. Hint: min_power_W is in W, not kW"));
  CHECK(message_of("\"min_power_W\": 1000", "\"min_power_W\": 100", series_file) == "no error");
  // a fuel table beside the operating line: one of them (it said "expected a known key")
  CHECK_THAT(message_of("\"genset\": {",
                        "\"genset\": {\"fuel_table\": {\"power_W\": [5000, 50000], "
                        "\"fuel_rate_kg_s\": [4e-4, 3e-3]},",
                        series_file),
             Catch::Contains("/genset/operating_line: expected one of fuel_table or "
                             "operating_line, not both") &&
                 Catch::Contains("remove one of them"));
  // a genset fuel table in g/s, or falling with the power: refused at the row
  const auto table = [&](const std::string& fuel) {
    return message_of(sv.substr(g0, g1 - g0),
                      "\"genset\": {\"fuel_table\": {\"power_W\": [1000, 10000, 50000], "
                      "\"fuel_rate_kg_s\": " +
                          fuel + "}},\n  ",
                      series_file);
  };
  CHECK_THAT(table("[0.3, 0.8, 3.3]"),
             Catch::Contains("expected a genset at least 2 % efficient at its largest power") &&
                 Catch::Contains("got 0.036 % with gasoline's 42.5 MJ/kg") &&
                 Catch::Contains("not g/s"));
  CHECK_THAT(table("[0.0033, 0.0014, 0.0003]"),
             Catch::Contains("expected fuel rates that do not fall as the power rises") &&
                 Catch::Contains("got 0.0014 kg/s at 10000 W"));
  CHECK_THAT(table("[3e-4, 3e-4, 4e-4]"),
             Catch::Contains("expected a fuel rate of at least power / 50 MJ/kg") &&
                 Catch::Contains("got 0.0004 kg/s at 50000 W"));
  CHECK(table("[3e-4, 9e-4, 3.3e-3]") == "no error");
  // a specific heat in kJ/(kg K), an idle speed in rpm, a null
  CHECK_THAT(message_of("\"specific_heat_J_per_kgK\": 800", "\"specific_heat_J_per_kgK\": 0.8"),
             Catch::Contains("/thermal/specific_heat_J_per_kgK: expected a number in [100, "
                             "100000] J/(kg K), got 0.8. Hint: the specific heat is in J/(kg K), "
                             "not kJ/(kg K)"));
  CHECK_THAT(message_of("\"idle_speed_rad_s\": 100", "\"idle_speed_rad_s\": 800"),
             Catch::Contains("/engine/idle_speed_rad_s: expected an idle speed below the engine "
                             "map's highest speed, 503 rad/s, got 800 rad/s") &&
                 Catch::Contains("not rpm"));
  CHECK_THAT(message_of("\"mass_kg\": 1800", "\"mass_kg\": null"),
             Catch::Contains("got null. Hint: write a number"));
  CHECK_THAT(message_of("\"auxiliary_power_W\": 0", "\"auxiliary_power_W\": 0.6", series_file),
             Catch::Contains("/auxiliary_power_W: expected 0 W (none) or an auxiliary load of at "
                             "least 10 W, got 0.6 W. Hint: the power is in W, not kW"));
}

TEST_CASE("a key given twice in one object is an error, with its JSON pointer") {
  CHECK_THAT(message_of("\"mass_kg\": 1800", "\"mass_kg\": 1800, \"mass_kg\": 1200"),
             Catch::Contains(ref_file + ": /vehicle: expected each key once in an object, got "
                                        "\"mass_kg\" twice"));
  CHECK_THAT(message_of("{\n  \"format\"", "{\n  \"name\": \"a\", \"name\": \"b\", \"format\""),
             Catch::Contains(": /: expected each key once") && Catch::Contains("\"name\" twice"));
  // inside arrays the pointer counts the elements; the same key in two objects is fine
  using J = nlohmann::json;
  const std::string ok = R"({"a": [{"x": 1}, {"x": 2}], "b": {"x": 3}})";
  CHECK(dpems::hev::detail::parse_json_unique_keys<J>(ok, "f.json")["a"][1]["x"] == 2);
  CHECK_THROWS_WITH(
      dpems::hev::detail::parse_json_unique_keys<J>(R"({"a": [7, [1], {"x": 1, "x": 2}]})",
                                                    "f.json"),
      Catch::Contains("f.json: /a/2: expected each key once in an object, got \"x\" twice"));
  CHECK_THROWS_WITH(dpems::hev::detail::parse_json_unique_keys<nlohmann::ordered_json>(
                        R"({"a": {"b": {"c": 1, "c": 1}}})", "g.json"),
                    Catch::Contains("g.json: /a/b: expected each key once"));
  CHECK_THROWS_AS(dpems::hev::detail::parse_json_unique_keys<J>("{\"a\": }", "f.json"),
                  J::parse_error);
}

TEST_CASE("inline maps equal the CSV files they copy") {
  std::string t = slurp(ref_file);
  const std::string from = "\"max_torque\": \"../parallel_hev/motor_max_torque.csv\"";
  t.replace(t.find(from), from.size(),
            "\"max_torque\": {\"w_rad_s\": [0,50,100,150,200,250,300,350,400,450,500,550,600], "
            "\"T_max_Nm\": [130,130,130,110,105,95,80,70,59,50,40,32,28]}");
  const VehicleFile v = parse_vehicle_file(t, ref_file);
  const ParallelHev d = ParallelHev::load(data);
  for (double w = 0; w <= 600; w += 7.3)
    CHECK(v.parallel.motor.max_torque_Nm(w) == d.motor.max_torque_Nm(w));
}

// ---- MATLAB files --------------------------------------------------------------------------

namespace {
NumericArray column(const std::vector<double>& v) { return {v.size(), 1, v}; }
bool v73_supported() {
  const std::string p = tmp_dir() + "/probe73.mat";
  return write_mat(p, {{"x", column({1.0})}}, MAT_FT_MAT73);
}
}  // namespace

TEST_CASE("a .mat cycle (DPM's names, v5 and v7.3) gives the same results as the CSV cycle") {
  const DriveCycle csv = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  std::vector<double> v, a, g;
  for (const auto& s : csv.stages) {
    v.push_back(s.speed_mps);
    a.push_back(s.accel_mps2);
    g.push_back(s.gear);
  }
  std::vector<mat_ft> versions{MAT_FT_MAT5};
  if (v73_supported())
    versions.push_back(MAT_FT_MAT73);
  else
    WARN("this libmatio cannot write MATLAB v7.3 (HDF5) files: the v7.3 case is skipped");
  for (const mat_ft ver : versions) {
    const std::string p = tmp_dir() + (ver == MAT_FT_MAT5 ? "/jn1015_v5.mat" : "/jn1015_v73.mat");
    // DPM stores row vectors
    REQUIRE(write_mat(p,
                      {{"speed_vector", {1, v.size(), v}},
                       {"acceleration_vector", {1, a.size(), a}},
                       {"gearnumber_vector", {1, g.size(), g}}},
                      ver));
    const DriveCycle m = load_mat_cycle(p);
    REQUIRE(m.size() == csv.size());
    CHECK(m.has_gears);
    for (std::size_t k = 0; k < m.size(); ++k) {
      REQUIRE(m.stages[k].speed_mps == csv.stages[k].speed_mps);
      REQUIRE(m.stages[k].accel_mps2 == csv.stages[k].accel_mps2);
      REQUIRE(m.stages[k].gear == csv.stages[k].gear);
    }
    StudySettings st;
    st.soc_points = 31;
    st.control_points = 11;
    const ParallelHev hev = ParallelHev::load(data);
    const StudyResult ra = run_study_a(hev, csv, st), rb = run_study_a(hev, m, st);
    REQUIRE(ra.status == Status::optimal);
    CHECK(ra.fuel_kg == rb.fuel_kg);
    REQUIRE(ra.columns.size() == rb.columns.size());
    for (std::size_t j = 0; j < ra.columns.size(); ++j)
      for (std::size_t k = 0; k < ra.columns[j].values.size(); ++k) {
        const double x = ra.columns[j].values[k], y = rb.columns[j].values[k];
        REQUIRE(((std::isnan(x) && std::isnan(y)) || x == y));
      }
  }
}

TEST_CASE("a .mat time/speed trace equals the CSV trace, names are selectable") {
  const CsvTable t = read_csv(data + "/cycles/jn1015.csv");
  const std::string p = tmp_dir() + "/trace.mat";
  REQUIRE(write_mat(
      p, {{"t_cycle", column(t.values("time_s"))}, {"v_cycle", column(t.values("speed_mps"))}}));
  CHECK_THROWS_WITH(load_mat_cycle(p),
                    Catch::Contains("expected a speed variable") && Catch::Contains("v_cycle"));
  MatCycleNames n;
  n.time = "t_cycle";
  n.speed = "v_cycle";
  const DriveCycle m = load_mat_cycle(p, n), c = load_cycle(data + "/cycles/jn1015.csv");
  REQUIRE(m.size() == c.size());
  for (std::size_t k = 0; k < m.size(); ++k) {
    REQUIRE(m.stages[k].speed_mps == c.stages[k].speed_mps);
    REQUIRE(m.stages[k].accel_mps2 == c.stages[k].accel_mps2);
  }
  CHECK_FALSE(m.has_gears);
  n.speed = "nope";
  CHECK_THROWS_WITH(load_mat_cycle(p, n), Catch::Contains("expected a variable named 'nope'") &&
                                              Catch::Contains("t_cycle, v_cycle"));
  CHECK_THROWS_WITH(load_mat_cycle(tmp_dir() + "/missing.mat"),
                    Catch::Contains("expected a readable MATLAB file"));
  const std::string junk = tmp_dir() + "/junk.mat";
  std::ofstream(junk) << "not a mat file\n";
  CHECK_THROWS_WITH(load_mat_cycle(junk), Catch::Contains("expected a MATLAB file"));
  CHECK_THROWS_WITH(load_mat_cycle("/dev/null"), Catch::Contains("expected a regular file"));
}

// A trial's MATLAB workspaces: two cycles in one file (t, v and time_s, speed_mps; one ran
// without a word), a road grade beside the cycle (run flat without a word; a CSV column is
// refused), and a stage duration given for a time trace (ignored without a word).
TEST_CASE("a .mat file with two cycles, a road grade, or a stage duration for a trace is refused",
          "[session19]") {
  const CsvTable t = read_csv(data + "/cycles/jn1015.csv");
  const auto time = column(t.values("time_s")), speed = column(t.values("speed_mps"));
  const std::string two = tmp_dir() + "/two.mat";
  REQUIRE(write_mat(two, {{"t", time}, {"v", speed}, {"time_s", time}, {"speed_mps", speed}}));
  CHECK_THROWS_WITH(load_mat_cycle(two), Catch::Contains("expected one speed variable") &&
                                             Catch::Contains("'speed_mps' and 'v'") &&
                                             Catch::Contains("--mat-speed"));
  MatCycleNames n;
  n.speed = "v";
  CHECK_THROWS_WITH(load_mat_cycle(two, n),
                    Catch::Contains("expected one time variable") && Catch::Contains("--mat-time"));
  n.time = "t";
  CHECK(load_mat_cycle(two, n).size() == t.rows.size());
  n.dt_s = 2;
  CHECK_THROWS_WITH(load_mat_cycle(two, n),
                    Catch::Contains("expected a per-stage cycle for a stage duration") &&
                        Catch::Contains("leave out --mat-dt"));
  std::vector<double> g(t.rows.size(), 0.0);
  const std::string flat = tmp_dir() + "/flat.mat";
  REQUIRE(write_mat(flat, {{"time_s", time}, {"speed_mps", speed}, {"grade_pct", column(g)}}));
  CHECK(load_mat_cycle(flat).size() == t.rows.size());  // a grade of 0 everywhere is flat
  g[100] = 2.5;
  const std::string hill = tmp_dir() + "/hill.mat";
  REQUIRE(write_mat(hill, {{"time_s", time}, {"speed_mps", speed}, {"grade_pct", column(g)}}));
  CHECK_THROWS_WITH(load_mat_cycle(hill), Catch::Contains("variable 'grade_pct': expected a cycle "
                                                          "on a flat road") &&
                                              Catch::Contains("no road grade"));
  std::vector<double> alt(t.rows.size(), 250.0);
  const std::string level = tmp_dir() + "/level.mat";
  REQUIRE(write_mat(level, {{"time_s", time}, {"speed_mps", speed}, {"altitude_m", column(alt)}}));
  CHECK(load_mat_cycle(level).size() == t.rows.size());  // a constant altitude is flat
  alt.back() = 300;
  REQUIRE(write_mat(level, {{"time_s", time}, {"speed_mps", speed}, {"altitude_m", column(alt)}}));
  CHECK_THROWS_WITH(load_mat_cycle(level), Catch::Contains("variable 'altitude_m'"));
}

TEST_CASE("a vehicle file reads its maps from a .mat file") {
  const CsvTable l = read_csv(data + "/parallel_hev/motor_max_torque.csv");
  const CsvTable e = read_csv(data + "/parallel_hev/motor_efficiency.csv");
  std::vector<double> w, T, eta;
  for (const auto& r : e.rows) {
    w.push_back(r[0]);
    eta.insert(eta.end(), r.begin() + 1, r.end());
  }
  for (std::size_t i = 1; i < e.header.size(); ++i) T.push_back(std::stod(e.header[i]));
  const std::string dir = tmp_dir();
  REQUIRE(write_mat(dir + "/motor.mat", {{"lim_w", column(l.values("w_rad_s"))},
                                         {"lim_T", column(l.values("T_max_Nm"))},
                                         {"w", column(w)},
                                         {"T", {1, T.size(), T}},
                                         {"eta", {w.size(), T.size(), eta}}}));
  std::string t = slurp(ref_file);
  const auto rep = [&](const std::string& from, const std::string& to) {
    const auto pos = t.find(from);
    REQUIRE(pos != std::string::npos);
    t.replace(pos, from.size(), to);
  };
  rep("\"efficiency_map\": \"../parallel_hev/motor_efficiency.csv\"",
      "\"efficiency_map\": {\"file\": \"" + dir +
          "/motor.mat\", \"variables\": {\"speed_rad_s\": \"w\", \"torque_Nm\": \"T\", "
          "\"efficiency\": \"eta\"}}");
  rep("\"max_torque\": \"../parallel_hev/motor_max_torque.csv\"",
      "\"max_torque\": {\"file\": \"" + dir +
          "/motor.mat\", \"variables\": {\"w_rad_s\": \"lim_w\", \"T_max_Nm\": \"lim_T\"}}");
  const VehicleFile v = parse_vehicle_file(t, ref_file, mat_array_reader());
  const ParallelHev d = ParallelHev::load(data);
  for (double s = 0; s <= 600; s += 37.0)
    for (double q = 0; q <= 160; q += 11.0) {
      CHECK(v.parallel.motor.efficiency(s, q) == d.motor.efficiency(s, q));
      CHECK(v.parallel.motor.max_torque_Nm(s) == d.motor.max_torque_Nm(s));
    }
}

// ---- the series hybrid ---------------------------------------------------------------------

namespace {
/// A small series hybrid with hand-checkable numbers: constant motor efficiency 0.9 over the
/// map, a linear genset table, the reference pack tables.
SeriesHev hand_series() {
  SeriesHev h;
  h.vehicle = Vehicle{};
  h.final_drive_ratio = 5.0;
  h.final_drive_efficiency = 0.95;
  h.motor.efficiency = Table2D({0, 1000}, {0, 500}, {0.9, 0.9, 0.9, 0.9});
  h.motor.max_torque_Nm = Table1D({0, 1000}, {300, 300});
  h.motor.inertia_kgm2 = 0.05;
  h.genset = GenSet::from_table({1000, 21000}, {1e-4, 1.3e-3});
  h.battery = BatteryElectric::from_csv(data + "/parallel_hev/battery_pack.csv");
  return h;
}
}  // namespace

TEST_CASE("series hybrid: one stage by hand") {
  const SeriesSocModel m{hand_series()};
  const CycleStage w{10.0, 0.5, 1};
  const Stage s{0, 1, 1.0};
  // wheel: F = 144 + 0.48*100 + 1800*0.5 = 1092 N, T_w = 327.6 N m, w_w = 33.33 rad/s
  const double Tw = 1092.0 * 0.3;
  const double wm = 5.0 * 10.0 / 0.3, dwm = 5.0 * 0.5 / 0.3;
  const double Tm = Tw / 5.0 / 0.95 + 0.05 * dwm;
  const double Pm = wm * Tm / 0.9;
  const double Pg = 6000.0;
  const double fuel = 1e-4 + (6000.0 - 1000.0) / 20000.0 * 1.2e-3;
  const double Pb = Pm - Pg;
  const double soc = 0.55;
  const double voc = m.hev.battery.open_circuit_V(soc), R = m.hev.battery.r_discharge_ohm(soc);
  const double I = (voc - std::sqrt(voc * voc - 4 * R * Pb)) / (2 * R);
  const StepResult<1> r = m.step({soc}, {Pg}, w, s);
  REQUIRE(r.feasible);
  CHECK(r.cost == Approx(fuel).epsilon(1e-12));
  CHECK(r.next[0] == Approx(soc - I / (6.0 * 3600.0)).epsilon(1e-12));
  const auto sig = m.signals({soc}, {Pg}, w, s);
  CHECK(sig[2] == Approx(Tm).epsilon(1e-12));
  CHECK(sig[4] == Approx(Pm).epsilon(1e-12));
  CHECK(sig[6] == Approx(Pb).epsilon(1e-12));
  // braking harder than the motor's limit: the friction brake takes the rest
  const CycleStage brake{10.0, -4.0, 1};
  const auto sb = m.signals({soc}, {0.0}, brake, s);
  CHECK(sb[2] == -300.0);
  CHECK(sb[3] > 0);
  // charging: the coulombic efficiency applies
  const StepResult<1> rc = m.step({soc}, {20000.0}, CycleStage{0, 0, 1}, s);
  REQUIRE(rc.feasible);
  const double Rc = m.hev.battery.r_charge_ohm(soc);
  const double Ic = (voc - std::sqrt(voc * voc + 4 * Rc * 20000.0)) / (2 * Rc);
  CHECK(rc.next[0] == Approx(soc - 0.9 * Ic / 21600.0).epsilon(1e-12));
  // a genset power between off and its smallest power, or above its largest, is vetoed
  CHECK_FALSE(m.prepare({500.0}, w, s).feasible);
  CHECK_FALSE(m.prepare({25000.0}, w, s).feasible);
  CHECK(m.step({soc}, {0.0}, CycleStage{0, 0, 1}, s).cost == 0.0);
}

TEST_CASE("series hybrid: the operating line is the least-fuel point of a scan") {
  const VehicleFile v = load_vehicle_file(series_file);
  const GenSet& g = v.series.genset;
  const Engine e = Engine::from_csv(data + "/parallel_hev/engine.csv");
  const Motor gen = Motor::from_csv(data + "/parallel_hev/motor_efficiency.csv",
                                    data + "/parallel_hev/motor_max_torque.csv");
  const auto& P = g.fuel_rate_kg_s.axis().points();
  for (std::size_t j = 0; j < P.size(); j += 7) {
    // the stored point delivers P_j and burns the stored fuel ...
    const double w = g.speed_rad_s[j], T = g.torque_Nm[j];
    CHECK(gen.efficiency(w, T) * w * T == Approx(P[j]).epsilon(1e-9));
    const double f = (T + e.drag_Nm.clamped(w)) * w / (e.efficiency(w) * 42.5e6);
    CHECK(g.fuel_rate_kg_s.values()[j] == Approx(f).epsilon(1e-12));
    // ... and no coarse grid point that delivers at least P_j burns less
    for (double ws = 112; ws <= 503; ws += 17)
      for (double Ts = 1; Ts < 160; Ts += 3) {
        if (Ts + e.drag_Nm.clamped(ws) > e.max_torque_Nm(ws) || Ts > gen.max_torque_Nm(ws))
          continue;
        if (gen.efficiency(ws, Ts) * ws * Ts < P[j]) continue;
        const double fs = (Ts + e.drag_Nm.clamped(ws)) * ws / (e.efficiency(ws) * 42.5e6);
        REQUIRE(fs >= f * (1 - 2e-3));
      }
  }
  // an engine map that starts above idle with a steep first segment: the efficiency it
  // extrapolates down to idle is negative, and the line is refused instead of burning < 0
  Engine steep = e;
  steep.efficiency = Table1D({150.0, 160.0, 503.0}, {0.05, 0.40, 0.40}, "eta");
  CHECK_THROWS_WITH(GenSet::operating_line(steep, gen, 11, 50, 1000.0, "my genset"),
                    Catch::Contains("my genset: expected an engine efficiency in (0, 1] at every "
                                    "speed of the operating range") &&
                        Catch::Contains("beyond the engine map's speeds [150, 503]"));
}

TEST_CASE("series hybrid: split and point-split forms equal the plain step bit for bit") {
  const VehicleFile v = load_vehicle_file(series_file);
  const DriveCycle c = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  auto solve_with = [&](bool split) {
    const SeriesSocModel m{v.series};
    StudySettings st;
    st.soc_points = 41;
    st.control_points = 21;
    auto p = hev::detail::series_problem(m, c, st);
    Options o;
    o.use_split = split;
    o.kernel = Kernel::portable;
    o.threads = 1;
    return solve(p, {0.55}, o);
  };
  const auto a = solve_with(true), b = solve_with(false);
  REQUIRE(a.status == Status::optimal);
  CHECK(a.total_cost == b.total_cost);
  REQUIRE(a.states.size() == b.states.size());
  for (std::size_t k = 0; k < a.states.size(); ++k) REQUIRE(a.states[k] == b.states[k]);
  // and the three forms agree point by point
  const SeriesSocTempModel m{v.series};
  for (std::size_t k = 0; k < c.size(); k += 13)
    for (double soc : {0.41, 0.55, 0.69})
      for (double th : {12.0, 25.0})
        for (double Pg : {0.0, 3000.0, 15000.0}) {
          const Stage s{k, c.size(), 1.0};
          const auto r1 = m.step({soc, th}, {Pg}, c.stages[k], s);
          const auto pr = m.prepare({Pg}, c.stages[k], s);
          const auto r2 = m.step_point({soc, th}, m.point_data({soc, th}), pr, s);
          REQUIRE(r1.feasible == r2.feasible);
          if (r1.feasible) {
            REQUIRE(r1.next == r2.next);
            REQUIRE(r1.cost == r2.cost);
          }
        }
}

TEST_CASE("series hybrid: a traction motor too weak for the cycle is named with its limit") {
  VehicleFile v = load_vehicle_file(series_file);
  v.series.motor.max_torque_Nm = Table1D({0.0, 2000.0}, {5.0, 5.0}, "T_max");
  const DriveCycle c = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  StudySettings st;
  st.soc_points = 21;
  st.control_points = 5;
  const StudyResult r = run_series_a(v.series, c, st);
  CHECK(r.status != Status::optimal);
  CHECK_THAT(r.message,
             Catch::Contains("; the first stage the vehicle cannot follow at any SOC: stage ") &&
                 Catch::Contains("the traction motor cannot follow the cycle") &&
                 Catch::Contains("gives at most 5 N m there"));
  // the bundled series vehicle follows every stage
  const VehicleFile ok = load_vehicle_file(series_file);
  for (std::size_t k = 0; k < c.size(); ++k)
    REQUIRE(dpems::hev::detail::series_stage_infeasibility(ok.series, c, k, 0.4, 0.7).empty());
  // an auxiliary load in kW that the genset and the battery cannot carry together
  VehicleFile aux = load_vehicle_file(series_file);
  aux.series.auxiliary_power_W = 500e3;
  const StudyResult ra = run_series_a(aux.series, c, st);
  CHECK(ra.status != Status::optimal);
  CHECK_THAT(ra.message, Catch::Contains("stage 0 (v = 0 km/h): the electric bus needs") &&
                             Catch::Contains("auxiliary load 5e+05 W") &&
                             Catch::Contains("check auxiliary_power_W (in W, not kW)"));
  // 25 kW: every stage on its own is within the genset and the battery, the cycle's energy is
  // not (no grid reaches the target, so no grid hint)
  aux.series.auxiliary_power_W = 25e3;
  const StudyResult re = run_series_a(aux.series, c, st);
  CHECK(re.status == Status::target_unreachable);
  CHECK_THAT(re.message, Catch::Contains("over the cycle the electric bus needs") &&
                             Catch::Contains("no control reaches the target on any grid"));
  CHECK(re.message.find("refine the grid") == std::string::npos);
}

TEST_CASE("series hybrid: energy balance along the optimum") {
  const VehicleFile v = load_vehicle_file(series_file);
  const DriveCycle c = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  StudySettings st;
  st.soc_points = 41;
  st.control_points = 21;
  const StudyResult r = run_series_a(v.series, c, st);
  REQUIRE(r.status == Status::optimal);
  const auto col = [&](const char* n) {
    const Column* x = r.column(n);
    REQUIRE(x != nullptr);
    return x->values;
  };
  const auto Pm = col("motor_power_W"), Pg = col("generator_power_W"), Pb = col("battery_power_W"),
             I = col("battery_current_A"), Is = col("battery_soc_current_A"),
             V = col("open_circuit_V"), heat = col("battery_heat_W"), fuel = col("fuel_rate_kg_s"),
             soc = col("soc");
  double total = 0;
  for (std::size_t k = 0; k < c.size(); ++k) {
    // the battery delivers what the motor takes minus what the generator gives
    CHECK(Pb[k] == Approx(Pm[k] - Pg[k]).margin(1e-9));
    // terminal power = V_oc I - R I^2 = P_b
    CHECK(V[k] * I[k] - heat[k] == Approx(Pb[k]).margin(1e-6 * (1 + std::abs(Pb[k]))));
    CHECK(soc[k + 1] - soc[k] == Approx(-Is[k] / v.series.battery.capacity_As).margin(1e-12));
    total += fuel[k] * c.dt_s;
    // the genset is off or on its line
    CHECK(v.series.genset.feasible(Pg[k]));
  }
  CHECK(total == Approx(r.fuel_kg).epsilon(1e-12));
}

using Catch::Matchers::Contains;

TEST_CASE("vehicle files: air flow in m^3/h and an inverted final drive are refused",
          "[vehicle][session14]") {
  CHECK_THAT(message_of("[0.01, 0.01]", "[36, 36]", series_file),
             Contains("/thermal/air_flow_m3_s/0: expected a number in [0, 10] m^3/s, got 36") &&
                 Contains("not m^3/h"));
  CHECK_THAT(message_of("\"ratio\": 4.5", "\"ratio\": 0.2", series_file),
             Contains("/final_drive/ratio: expected a ratio of motor speed to wheel speed, at "
                      "least 1, got 0.2") &&
                 Contains("1 / 0.2 = 5"));
  // a UTF-16 file and a cycle passed as the vehicle
  CHECK_THROWS_WITH(parse_vehicle_file(std::string("\xFF\xFE{\0", 4), "u.json"),
                    Contains("expected a JSON document in UTF-8 or ASCII"));
  CHECK_THROWS_WITH(parse_vehicle_file("time_s,speed_mps\n0,0\n", "c.json"),
                    Contains("reads as a CSV header: pass a cycle with --cycle"));
  // an empty file (an interrupted save) is said as such, not as a parser's message
  CHECK_THROWS_WITH(parse_vehicle_file("", "e.json"),
                    Contains("e.json: expected a JSON document (the vehicle's keys), got an empty "
                             "file"));
  CHECK_THROWS_WITH(parse_vehicle_file(" \n\t\n", "w.json"),
                    Contains("got a file of white space only"));
}

TEST_CASE("a vehicle file lists the files it names", "[vehicle][session15]") {
  const VehicleFile v = load_vehicle_file(ref_file);
  // the reference file's maps: engine, motor efficiency and torque limit, pack, cell table
  REQUIRE(v.files.size() >= 4);
  for (const auto& f : v.files) {
    INFO(f);
    CHECK(f.rfind(data + "/vehicles/", 0) == 0);  // resolved against the file's folder
    CHECK(std::ifstream(f).good());
  }
  CHECK(std::find(v.files.begin(), v.files.end(), ref_file) == v.files.end());
}

TEST_CASE("series hybrid: the friction brake takes recuperation beyond the charge limit",
          "[series][session14]") {
  VehicleFile v = load_vehicle_file(series_file);
  const DriveCycle c = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  // the hardest braking stage of the cycle, and what the motor recuperates there
  std::size_t kb = 0;
  for (std::size_t k = 0; k < c.size(); ++k)
    if (c.stages[k].accel_mps2 < c.stages[kb].accel_mps2) kb = k;
  const SeriesHev::Traction t = v.series.traction(c.stages[kb]);
  REQUIRE(t.motor_power_W < -5000);
  const Stage s{kb, c.size(), c.dt_s};
  const double soc = 0.6;
  auto next_soc = [&](const SeriesHev& h, double Pg) {
    const SeriesSocModel m{h};
    return m.step({soc}, {Pg}, c.stages[kb], s);
  };
  // a limit that does not bind: the arc as the pack's own current gives it
  const auto free = next_soc(v.series, 0.0);
  REQUIRE(free.feasible);
  const double I_free = (free.next[0] - soc) * v.series.battery.capacity_As / c.dt_s;  // > 0
  REQUIRE(I_free > 10);
  // a limit at half that current: the arc stays feasible, the pack charges at the limit
  SeriesHev lim = v.series;
  lim.battery.max_charge_A = 0.5 * I_free;
  const auto half = next_soc(lim, 0.0);
  REQUIRE(half.feasible);
  CHECK((half.next[0] - soc) * lim.battery.capacity_As / c.dt_s ==
        Approx(lim.battery.max_charge_A).epsilon(1e-9));
  CHECK(half.cost == free.cost);
  // the signals: the brake takes the rest (>= 0), the bus balances, the current is the limit
  const auto sig = hev::detail::signals(lim, soc, 0.0, c.stages[kb], lim.battery);
  CHECK(sig[3] > 0);                                                       // brake torque
  CHECK(sig[4] > t.motor_power_W);                                         // less recuperated
  CHECK(sig[6] == Approx(sig[4] + lim.auxiliary_power_W).epsilon(1e-12));  // bus
  CHECK(sig[8] == Approx(-lim.battery.max_charge_A).epsilon(1e-9));        // SOC current
  // the genset's power on top cannot be braked away: beyond the recuperation it is infeasible
  const auto genset_on = next_soc(lim, v.series.genset.max_power_W());
  const double I_genset = v.series.genset.max_power_W() / v.series.battery.open_circuit_V(soc);
  if (I_genset > lim.battery.max_charge_A) CHECK_FALSE(genset_on.feasible);
  // and the study follows the cycle at a limit it used to fail on
  StudySettings st;
  st.soc_points = 101;
  st.control_points = 21;
  SeriesHev tight = v.series;
  tight.battery.max_charge_A = 0.3 * I_free;
  const auto r = run_series_a(tight, c, st);
  REQUIRE(r.status == Status::optimal);
  for (const auto& col : r.columns)
    if (col.name == "battery_soc_current_A")
      for (const double x : col.values)
        if (std::isfinite(x)) CHECK(x >= -tight.battery.max_charge_A * (1 + 1e-9));
  for (const auto& col : r.columns)
    if (col.name == "brake_torque_Nm")
      for (const double x : col.values)
        if (std::isfinite(x)) CHECK(x >= 0);
}

// A .mat per-stage cycle in the end-speed convention is warned about and, with
// MatCycleNames::stage_speeds, read as the mean speeds of the CSV trace; a .mat trace is refused
// another convention.
TEST_CASE("a .mat per-stage cycle's speed convention is checked and selectable", "[session20]") {
  const std::vector<double> v = read_csv(data + "/cycles/jn1015.csv").values("speed_mps");
  const DriveCycle csv = load_cycle(data + "/cycles/jn1015_with_gears.csv");
  std::vector<double> a(v.size(), 0.0), g;
  for (std::size_t k = 1; k < v.size(); ++k) a[k] = v[k] - v[k - 1];
  for (const auto& s : csv.stages) g.push_back(s.gear);
  const std::string p = tmp_dir() + "/end_speeds.mat";
  REQUIRE(write_mat(p, {{"speed_vector", {1, v.size(), v}},
                        {"acceleration_vector", {1, a.size(), a}},
                        {"gearnumber_vector", {1, g.size(), g}}}));
  const DriveCycle as_mean = load_mat_cycle(p);
  REQUIRE(as_mean.warnings.size() == 1);
  CHECK_THAT(as_mean.warnings[0], Catch::Contains("end_speeds.mat: its speeds fit end-of-stage") &&
                                      Catch::Contains("--stage-speeds end"));
  MatCycleNames n;
  n.stage_speeds = StageSpeed::end;
  const DriveCycle m = load_mat_cycle(p, n);
  CHECK(m.warnings.empty());
  REQUIRE(m.size() == csv.size());
  for (std::size_t k = 0; k < m.size(); ++k) {
    REQUIRE(m.stages[k].speed_mps == Approx(csv.stages[k].speed_mps).margin(1e-8));
    REQUIRE(m.stages[k].gear == csv.stages[k].gear);
  }
  const std::string tp = tmp_dir() + "/trace_end.mat";
  REQUIRE(write_mat(tp, {{"time_s", column(read_csv(data + "/cycles/jn1015.csv").values("time_s"))},
                         {"speed_mps", column(v)}}));
  CHECK_THROWS_WITH(load_mat_cycle(tp, n), Catch::Contains("got a speed trace"));
}
